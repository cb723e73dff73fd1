"""Editing one component of a study's multidimensional transfer function with Blender's own
widgets: its opacity control points as a list (value, opacity), its colors as a Color Ramp
(a node in a hidden node group, drawn with ``template_color_ramp``), over a histogram of
the component's field. *Apply* writes the edited function into the tree and rebuilds the
material through classify.apply_tree, so a bad edit leaves the material as it was."""
from __future__ import annotations

import bpy
import numpy as np

from ..core import transfer_tree as tt
from ..core.assess.draw import canvas
from ..core.errors import VoluminaError
from ..core.transfer import TransferFunction1D
from .classify import apply_tree, attached_fields
from .study_read import study_fields, study_volume
from .study_object import active_study
from .tree_edit import current_tree

EDITOR_GROUP = "Volumina TF editor"
_histograms = {}


def ramp_node():
    """The Color Ramp the panel edits (a hidden node group, one per file)."""
    ng = bpy.data.node_groups.get(EDITOR_GROUP)
    if ng is None:
        ng = bpy.data.node_groups.new(EDITOR_GROUP, "ShaderNodeTree")
        ng.use_fake_user = True
    node = ng.nodes.get("Color") or ng.nodes.new("ShaderNodeValToRGB")
    node.name = "Color"
    return node


def histogram_picture(values: np.ndarray, lo: float, hi: float, width=256, height=48, bins=128) -> np.ndarray:
    """Log-scaled bars of the field's histogram over [lo, hi] (the editor's x axis)."""
    v = np.asarray(values, float).ravel()
    v = v[np.isfinite(v)]
    counts, _ = np.histogram(v, bins=bins, range=(lo, hi if hi > lo else lo + 1.0))
    h = np.log1p(counts) / max(np.log1p(counts).max(), 1e-300)
    img = canvas(height, width)
    cols = (np.arange(width) * bins // width)
    for x, b in enumerate(cols):
        top = int(round((1 - h[b]) * (height - 1)))
        img[top:, x, :3] = (0.55, 0.62, 0.75)
    return img


def component_histogram(obj, field: str, lo: float, hi: float) -> np.ndarray:
    key = (obj.name, obj.data.filepath, field, round(lo, 6), round(hi, 6))
    if key not in _histograms:
        if field == "scalar":
            values = study_volume(obj).data
        elif field.startswith("label:"):
            values = study_volume(obj).labels[field[6:]]
        else:
            values = study_fields(obj, [field])[field]
        _histograms.clear()              # one at a time: they are cheap to redo
        _histograms[key] = histogram_picture(values, lo, hi)
    return _histograms[key]


def _component(obj, index):
    tree = current_tree(obj)
    if tree is None:
        raise VoluminaError("this study renders a 1D preset; add a component first")
    inputs = tt.root_inputs(tree)
    if not 0 <= index < len(inputs):
        raise VoluminaError(f"there is no component {index + 1}; the function has {len(inputs)}")
    node = inputs[index]
    if node.get("type") != "component":
        raise VoluminaError(f"component {index + 1} is a '{node.get('type')}' node; only 1D components "
                            "have points and colors to edit")
    return tree, node


class VOLUMINA_OT_edit_component(bpy.types.Operator):
    """Edit this component's opacity points and colors over its field's histogram"""
    bl_idname = "volumina.edit_component"
    bl_label = "Edit Component"
    bl_options = {"REGISTER"}

    index: bpy.props.IntProperty(min=0)

    def execute(self, context):
        obj = active_study(context)
        try:
            if obj is None:
                raise VoluminaError("there is no Volumina study in the scene")
            _, node = _component(obj, self.index)
            tf = TransferFunction1D.from_dict(node["tf"])
            lo, hi = attached_fields(obj).get(node["field"], (0.0, 1.0))
            xs = [x for x, _ in tf.opacity_points] + [x for x, _ in tf.color_stops]
            lo, hi = min(lo, min(xs)), max(hi, max(xs))
        except VoluminaError as err:
            self.report({"ERROR"}, f"Volumina: {err}")
            return {"CANCELLED"}
        e = context.scene.volumina_component_edit
        e.index, e.field, e.lo, e.hi = self.index, node["field"], lo, hi
        e.points.clear()
        for x, a in tf.opacity_points:
            p = e.points.add()
            p.value, p.opacity = x, a
        ramp = ramp_node().color_ramp
        els = ramp.elements
        while len(els) > 1:
            els.remove(els[-1])
        span = hi - lo if hi > lo else 1.0
        first = True
        for x, rgb in tf.color_stops:
            el = els[0] if first else els.new(0.0)
            el.position = (x - lo) / span
            el.color = (*rgb, 1.0)
            first = False
        ramp.interpolation = "LINEAR"
        return {"FINISHED"}


class VOLUMINA_OT_apply_component(bpy.types.Operator):
    """Write the edited points and colors into the transfer function and rebuild the material"""
    bl_idname = "volumina.apply_component"
    bl_label = "Apply"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        obj = active_study(context)
        e = context.scene.volumina_component_edit
        try:
            if obj is None or e.index < 0:
                raise VoluminaError("no component is being edited")
            tree, node = _component(obj, e.index)
            span = e.hi - e.lo if e.hi > e.lo else 1.0
            points = sorted((p.value, p.opacity) for p in e.points)
            stops = sorted((e.lo + el.position * span, tuple(el.color[:3])) for el in ramp_node().color_ramp.elements)
            tf = TransferFunction1D(opacity_points=points, color_stops=stops,
                                    name=TransferFunction1D.from_dict(node["tf"]).name)
            node["tf"] = tf.to_dict()
            apply_tree(context, obj, tree)
        except VoluminaError as err:
            self.report({"ERROR"}, f"Volumina: {err}")
            return {"CANCELLED"}
        return {"FINISHED"}


class VOLUMINA_OT_component_point(bpy.types.Operator):
    """Add an opacity point after the selected one, or remove the selected one"""
    bl_idname = "volumina.component_point"
    bl_label = "Opacity Point"
    bl_options = {"REGISTER"}

    action: bpy.props.EnumProperty(items=[("ADD", "Add", ""), ("REMOVE", "Remove", "")])

    def execute(self, context):
        e = context.scene.volumina_component_edit
        if self.action == "ADD":
            i = min(e.active, len(e.points) - 1)
            after = e.points[i] if len(e.points) else None
            nxt = e.points[i + 1] if 0 <= i + 1 < len(e.points) else None
            p = e.points.add()
            if after is not None:
                p.value = 0.5 * (after.value + nxt.value) if nxt else after.value + 0.05 * (e.hi - e.lo)
                p.opacity = after.opacity
            e.points.move(len(e.points) - 1, i + 1)
            e.active = i + 1
        elif len(e.points) > 1:
            e.points.remove(e.active)
            e.active = max(0, e.active - 1)
        else:
            self.report({"ERROR"}, "Volumina: a transfer function needs at least one opacity point")
            return {"CANCELLED"}
        return {"FINISHED"}


CLASSES = (VOLUMINA_OT_edit_component, VOLUMINA_OT_apply_component, VOLUMINA_OT_component_point)
