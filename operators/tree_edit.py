"""Editing a study's multidimensional transfer function from the panel: the root's list of
components (add, remove, reorder). Each edit builds the new tree in core/transfer_tree.py
and applies it with classify.apply_tree, so a failure leaves the material as it was."""
from __future__ import annotations

import json

import bpy

from ..core import transfer_tree as tt
from ..core.derived import FieldOptions
from ..core.errors import VoluminaError
from ..core.transfer import PRESETS, TransferFunction1D
from ..shaders.tree_material import tree_with_current_values
from .classify import apply_tree, attached_fields
from .study_object import active_study

OPERATOR_ITEMS = [("sum", "Sum", "Weighted sum, Eq. 3.10"), ("max", "Max", "The more opaque one"),
                  ("min", "Min", "The less opaque one"), ("product", "Product", "Modulation, Eq. 3.11")]


def current_tree(obj) -> dict | None:
    """The study's tree with the weights and thresholds as the panel set them, or None
    when it renders a 1D preset."""
    if "volumina_tree" not in obj:
        return None
    tree = json.loads(obj["volumina_tree"])
    mat = obj.data.materials[0] if obj.data.materials else None
    return tree_with_current_values(mat, tree) if mat is not None and "volumina_tunables" in mat else tree


def _field_items(self, context):
    obj = active_study(context)
    names = list(tt.FIELDS) + sorted(f for f in (attached_fields(obj) if obj else {}) if f.startswith("label:"))
    return [(n, n.replace("_", " ").capitalize(), f"A component on '{n}'") for n in names]


def ramp_component(field: str, lo: float, hi: float, opacity: float, color) -> dict:
    """A component whose opacity rises linearly from 0 at ``lo`` to ``opacity`` at ``hi``
    in one color: a starting point the user then tunes (or replaces by a saved JSON)."""
    if not hi > lo:
        hi = lo + 1.0
    return tt.component(field, TransferFunction1D([(lo, 0.0), (hi, float(opacity))],
                                                  [(lo, tuple(color)), (hi, tuple(color))]))


class VOLUMINA_OT_add_component(bpy.types.Operator):
    """Add a component (a 1D function on one field) to the study's transfer function"""
    bl_idname = "volumina.add_component"
    bl_label = "Add Component"
    bl_options = {"REGISTER", "UNDO"}

    field: bpy.props.EnumProperty(name="Field", items=_field_items)
    join: bpy.props.EnumProperty(name="Join with", items=OPERATOR_ITEMS, default="sum")
    weight: bpy.props.FloatProperty(name="Weight", default=1.0, min=0.0, soft_max=4.0)
    use_preset: bpy.props.BoolProperty(name="Scalar: the study's preset", default=True,
                                       description="For the scalar field, start from the study's 1D preset")
    opacity: bpy.props.FloatProperty(name="Opacity", default=0.5, min=0.0, max=1.0)
    color: bpy.props.FloatVectorProperty(name="Color", subtype="COLOR", size=3, min=0.0, max=1.0,
                                         default=(1.0, 0.8, 0.6))

    def execute(self, context):
        obj = active_study(context)
        try:
            if obj is None:
                raise VoluminaError("no study in the scene")
            tree = current_tree(obj)
            if tree is None:   # starting from the 1D preset: it becomes the first component
                tree = tt.component("scalar", PRESETS[obj.volumina.preset])
            if self.field == "scalar" and self.use_preset:
                node = tt.component("scalar", PRESETS[obj.volumina.preset])
            else:
                ranges = attached_fields(obj)
                if self.field not in ranges:   # compute it now (default options) to know its range
                    from .classify import attach_fields
                    ranges = attach_fields(context, obj, [self.field], FieldOptions())
                lo, hi = ranges[self.field]
                node = ramp_component(self.field, lo, hi, self.opacity, self.color)
            apply_tree(context, obj, tt.add_input(tree, node, self.join, self.weight))
        except VoluminaError as err:
            self.report({"ERROR"}, f"Volumina: {err}")
            return {"CANCELLED"}
        return {"FINISHED"}

    def invoke(self, context, event):
        return context.window_manager.invoke_props_dialog(self)


class _RootEdit:
    """Shared execute for list edits; each subclass defines ``edit(tree) -> tree``."""
    index: bpy.props.IntProperty(name="Component", min=0)

    def execute(self, context):
        obj = active_study(context)
        try:
            tree = current_tree(obj) if obj is not None else None
            if tree is None:
                raise VoluminaError("the study has no multidimensional transfer function")
            apply_tree(context, obj, self.edit(tree))
        except VoluminaError as err:
            self.report({"ERROR"}, f"Volumina: {err}")
            return {"CANCELLED"}
        return {"FINISHED"}


class VOLUMINA_OT_remove_component(_RootEdit, bpy.types.Operator):
    """Remove this component from the transfer function"""
    bl_idname = "volumina.remove_component"
    bl_label = "Remove Component"
    bl_options = {"REGISTER", "UNDO"}

    def edit(self, tree):
        return tt.remove_input(tree, self.index)


class VOLUMINA_OT_move_component(_RootEdit, bpy.types.Operator):
    """Move this component up or down the list (the order of min/max ties and of the weights)"""
    bl_idname = "volumina.move_component"
    bl_label = "Move Component"
    bl_options = {"REGISTER", "UNDO"}

    offset: bpy.props.IntProperty(name="Offset", default=-1)

    def edit(self, tree):
        return tt.move_input(tree, self.index, self.offset)


CLASSES = (VOLUMINA_OT_add_component, VOLUMINA_OT_remove_component, VOLUMINA_OT_move_component)
