"""Editing a study's transfer-function tree from the panel: the root's components (add,
remove, reorder) and one component's points and colors (services/tree_editing.py)."""
from __future__ import annotations

import bpy

from ..core.transfer_tree import FIELDS, OPERATORS
from ..services import tree_editing
from ..services.study import Study
from .common import NeedsStudy, VoluminaOperator


def _field_items(self, context):
    study = Study.active(context)
    labels = sorted(f for f in (study.ranges() if study else {}) if f.startswith("label:"))
    return FIELDS.enum_items() + [(n, n[6:], f"The segmented structure '{n[6:]}'") for n in labels]


class VOLUMINA_OT_add_component(NeedsStudy, VoluminaOperator, bpy.types.Operator):
    """Add a component (a 1D function on one field) to the study's transfer function"""
    bl_idname = "volumina.add_component"
    bl_label = "Add Component"
    bl_options = {"REGISTER", "UNDO"}

    field: bpy.props.EnumProperty(name="Field", items=_field_items)
    join: bpy.props.EnumProperty(name="Join with", items=OPERATORS.enum_items(), default="sum")
    weight: bpy.props.FloatProperty(name="Weight", default=1.0, min=0.0, soft_max=4.0)
    use_preset: bpy.props.BoolProperty(name="Start from the preset", default=True,
                                       description="For the scalar field, start from the study's 1D preset")
    opacity: bpy.props.FloatProperty(name="Opacity", default=0.5, min=0.0, max=1.0)
    color: bpy.props.FloatVectorProperty(name="Color", subtype="COLOR", size=3, min=0.0, max=1.0,
                                         default=(1.0, 0.8, 0.6))

    def run(self, context):
        tree_editing.add_component(context, Study.require(context), self.field, self.join, self.weight, self.use_preset,
                        self.opacity, tuple(self.color))

    def invoke(self, context, event):
        return context.window_manager.invoke_props_dialog(self)


class VOLUMINA_OT_remove_component(NeedsStudy, VoluminaOperator, bpy.types.Operator):
    """Remove this component from the transfer function"""
    bl_idname = "volumina.remove_component"
    bl_label = "Remove Component"
    bl_options = {"REGISTER", "UNDO"}

    index: bpy.props.IntProperty(name="Component", min=0)

    def run(self, context):
        tree_editing.remove_component(context, Study.require(context), self.index)


class VOLUMINA_OT_move_component(NeedsStudy, VoluminaOperator, bpy.types.Operator):
    """Move this component up or down the list (the order of min/max ties and of the weights)"""
    bl_idname = "volumina.move_component"
    bl_label = "Move Component"
    bl_options = {"REGISTER", "UNDO"}

    index: bpy.props.IntProperty(name="Component", min=0)
    offset: bpy.props.IntProperty(name="Offset", default=-1)

    def run(self, context):
        tree_editing.move_component(context, Study.require(context), self.index, self.offset)


class VOLUMINA_OT_edit_component(NeedsStudy, VoluminaOperator, bpy.types.Operator):
    """Edit this component's opacity points and colors over its field's histogram"""
    bl_idname = "volumina.edit_component"
    bl_label = "Edit Component"
    bl_options = {"REGISTER", "UNDO"}

    index: bpy.props.IntProperty(min=0)

    def run(self, context):
        tree_editing.edit_component(context, Study.require(context), self.index)


class VOLUMINA_OT_apply_component(NeedsStudy, VoluminaOperator, bpy.types.Operator):
    """Write the edited points and colors into the transfer function and rebuild the material"""
    bl_idname = "volumina.apply_component"
    bl_label = "Apply"
    bl_options = {"REGISTER", "UNDO"}

    def run(self, context):
        tree_editing.apply_component(context, Study.require(context))


class VOLUMINA_OT_component_point(VoluminaOperator, bpy.types.Operator):
    """Add an opacity point after the selected one, or remove the selected one"""
    bl_idname = "volumina.component_point"
    bl_label = "Opacity Point"
    bl_options = {"REGISTER", "UNDO"}

    action: bpy.props.EnumProperty(items=[("ADD", "Add", "Add a point after the selected one"),
                                          ("REMOVE", "Remove", "Remove the selected point")])

    def run(self, context):
        tree_editing.edit_point(context, self.action)


CLASSES = (VOLUMINA_OT_add_component, VOLUMINA_OT_remove_component, VOLUMINA_OT_move_component,
           VOLUMINA_OT_edit_component, VOLUMINA_OT_apply_component, VOLUMINA_OT_component_point)
