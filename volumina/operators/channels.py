"""The Channels list's operator: one channel alone (solo), or every channel again. The
list's own fields (visible, color, window, opacity) edit the study's properties, whose
updates call services/channels.py."""
from __future__ import annotations

import bpy

from ..services import channels
from ..services.study import Study
from .common import NeedsStudy, VoluminaOperator


class VOLUMINA_OT_solo_channel(NeedsStudy, VoluminaOperator, bpy.types.Operator):
    """Show this channel alone (again: every channel)"""
    bl_idname = "volumina.solo_channel"
    bl_label = "Solo Channel"
    bl_options = {"REGISTER", "UNDO"}

    index: bpy.props.IntProperty(name="Channel", default=0, min=0)

    def run(self, context):
        return channels.solo(Study.require(context), self.index)


class VOLUMINA_OT_apply_channels(NeedsStudy, VoluminaOperator, bpy.types.Operator):
    """Show the study's channels in their colors again (after a preset or tree replaced them)"""
    bl_idname = "volumina.apply_channels"
    bl_label = "Show Channels"
    bl_options = {"REGISTER", "UNDO"}

    def run(self, context):
        study = Study.require(context)
        channels.apply_channels(study)
        return f"{study.name}: its channels in their colors"


CLASSES = (VOLUMINA_OT_solo_channel, VOLUMINA_OT_apply_channels)
