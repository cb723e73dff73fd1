"""Adding and removing cutters (services/cutters.py) from the Appearance panel."""
from __future__ import annotations

import bpy

from ..services.cutters import CUTTER_KINDS, add_cutter, remove_cutters
from ..services.study import Study
from .common import NeedsStudy, VoluminaOperator


class VOLUMINA_OT_add_cutter(NeedsStudy, VoluminaOperator, bpy.types.Operator):
    """Cut the study with an Empty: a plane keeps its arrow's side, a sphere or a box clears
    its inside (scale a box's Empty to shape it); move, rotate or keyframe the Empty to move
    the cut (every engine, nothing recomputed)"""
    bl_idname = "volumina.add_cutter"
    bl_label = "Add Cutter"
    bl_options = {"REGISTER", "UNDO"}

    kind: bpy.props.EnumProperty(name="Cutter", items=[(k, k.title(), "") for k in CUTTER_KINDS], default="plane")

    def run(self, context):
        empty = add_cutter(context, Study.require(context), self.kind)
        return f"'{empty.name}' cuts the study"


class VOLUMINA_OT_remove_cutters(NeedsStudy, VoluminaOperator, bpy.types.Operator):
    """Remove the study's cutters and their Empties; the study looks as before the first"""
    bl_idname = "volumina.remove_cutters"
    bl_label = "Remove Cutters"
    bl_options = {"REGISTER", "UNDO"}

    def run(self, context):
        return f"removed {remove_cutters(context, Study.require(context))} cutter(s)"


CLASSES = (VOLUMINA_OT_add_cutter, VOLUMINA_OT_remove_cutters)
