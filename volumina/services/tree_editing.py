"""Editing a study's transfer-function tree from the panel: the root's list of components
(add, remove, reorder) and one component's points and colors, edited with Blender's own
widgets (a Color Ramp in a hidden node group, a list of points) over a histogram of its
field. Every edit makes a new tree in core/transfer_tree.py and applies it through
classification.apply_tree, so a failure leaves the material as it was."""
from __future__ import annotations

import bpy
import numpy as np

from ..core import transfer_tree as tt
from ..core.assess.draw import histogram_picture
from ..core.classifier import label_mask
from ..core.derived import FieldOptions
from ..core.errors import VoluminaError
from ..core.transfer import TransferFunction1D
from ..shaders.node_builder import NodeBuilder
from . import previews
from .classification import apply_tree, attach_fields, current_tree
from .study import Study

EDITOR_GROUP = "Volumina TF editor"
HISTOGRAM_PREVIEW = "histogram"


def tree_or_preset(study: Study) -> dict:
    """The study's tree, or its 1D preset as a one-component tree to start from."""
    return current_tree(study) or tt.component("scalar", study.preset_tf())


def add_component(context, study: Study, field: str, join: str = "sum", weight: float = 1.0,
                  use_preset: bool = True, opacity: float = 0.5, color=(1.0, 0.8, 0.6)) -> dict:
    """Add a component on ``field`` to the root (joined with ``join``); a scalar component
    may start from the study's preset, others from a ramp over the field's range (the
    field is computed first when it is not attached)."""
    tree = tree_or_preset(study)
    if field == "scalar" and use_preset:
        node = tt.component("scalar", study.preset_tf())
    else:
        ranges = study.ranges()
        if field not in ranges:
            ranges = attach_fields(context, study, [field], FieldOptions())
        lo, hi = ranges[field]
        node = tt.ramp_component(field, lo, hi, opacity, color)
    new = tt.add_input(tree, node, join, weight)
    apply_tree(context, study, new)
    return new


def remove_component(context, study: Study, index: int) -> dict:
    return _edit_root(context, study, lambda tree: tt.remove_input(tree, index))


def move_component(context, study: Study, index: int, offset: int) -> dict:
    return _edit_root(context, study, lambda tree: tt.move_input(tree, index, offset))


def _edit_root(context, study, edit):
    tree = current_tree(study)
    if tree is None:
        raise VoluminaError("the study has no multidimensional transfer function")
    new = edit(tree)
    apply_tree(context, study, new)
    return new


# --- one component in the editor --------------------------------------------------------------

def ramp_node():
    """The Color Ramp the panel edits (a hidden node group, one per file)."""
    ng = bpy.data.node_groups.get(EDITOR_GROUP)
    if ng is None:
        ng = bpy.data.node_groups.new(EDITOR_GROUP, "ShaderNodeTree")
        ng.use_fake_user = True
    return ng.nodes.get("Color") or NodeBuilder(ng).node("ShaderNodeValToRGB", "Color")


def _component(study: Study, index: int):
    tree = current_tree(study)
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


def field_values(study: Study, field: str) -> np.ndarray:
    """The values of a field a component reads (the data, a label mask, a derived field)."""
    if field == "scalar":
        return study.volume().data
    if tt.is_label_field(field):
        return label_mask(study.volume(), field)
    return study.field_arrays([field])[field]


def edit_component(context, study: Study, index: int) -> None:
    """Load component ``index`` into the editor: its points into the scene's list, its
    colors into the Color Ramp, and a histogram of its field into the preview."""
    _, node = _component(study, index)
    tf = TransferFunction1D.from_dict(node["tf"])
    lo, hi = study.ranges().get(node["field"], (0.0, 1.0))
    xs = [x for x, _ in tf.opacity_points] + [x for x, _ in tf.color_stops]
    lo, hi = min(lo, min(xs)), max(hi, max(xs))
    previews.set_picture(HISTOGRAM_PREVIEW, histogram_picture(field_values(study, node["field"]), lo, hi))
    e = context.scene.volumina_component_edit
    e.index, e.field, e.lo, e.hi = index, node["field"], lo, hi
    e.points.clear()
    for x, a in tf.opacity_points:
        p = e.points.add()
        p.value, p.opacity = x, a
    ramp = ramp_node().color_ramp
    els = ramp.elements
    while len(els) > 1:
        els.remove(els[-1])
    span = hi - lo if hi > lo else 1.0
    for i, (x, rgb) in enumerate(tf.color_stops):
        el = els[0] if i == 0 else els.new(0.0)
        el.position = (x - lo) / span
        el.color = (*rgb, 1.0)
    ramp.interpolation = "LINEAR"


def apply_component(context, study: Study) -> dict:
    """Write the editor's points and colors into the tree and rebuild the material."""
    e = context.scene.volumina_component_edit
    if e.index < 0:
        raise VoluminaError("no component is being edited")
    tree, node = _component(study, e.index)
    span = e.hi - e.lo if e.hi > e.lo else 1.0
    points = sorted((p.value, p.opacity) for p in e.points)
    stops = sorted((e.lo + el.position * span, tuple(el.color[:3])) for el in ramp_node().color_ramp.elements)
    tf = TransferFunction1D(opacity_points=points, color_stops=stops,
                            name=TransferFunction1D.from_dict(node["tf"]).name)
    node["tf"] = tf.to_dict()
    apply_tree(context, study, tree)
    return tree


def edit_point(context, action: str) -> None:
    """Add an opacity point after the selected one ('ADD'), or remove the selected one."""
    e = context.scene.volumina_component_edit
    if action == "ADD":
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
        raise VoluminaError("a transfer function needs at least one opacity point")
