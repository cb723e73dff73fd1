"""The Channels sub-panel of the Study panel: a multichannel study's channels, each with
its color swatch, visibility, window and opacity, the selected one's histogram; the face of
operators/channels.py."""
from __future__ import annotations

import bpy

from ..services import previews
from ..services.study import Study, active_study
from ..services.study_object import channel_histogram_name
from .common import VoluminaSidebar


class VOLUMINA_UL_channels(bpy.types.UIList):
    """One row a channel: visible, color, name, solo."""

    def draw_item(self, context, layout, data, item, icon, active_data, active_propname, index=0):
        row = layout.row(align=True)
        row.prop(item, "visible", text="", icon="HIDE_OFF" if item.visible else "HIDE_ON", emboss=False)
        row.prop(item, "color", text="")
        row.label(text=item.name)
        row.operator("volumina.solo_channel", text="", icon="SOLO_ON").index = index


class VOLUMINA_PT_channels(VoluminaSidebar, bpy.types.Panel):
    """The study's channels (fluorescence, or a color image's red, green and blue)."""
    bl_label = "Channels"
    bl_idname = "VOLUMINA_PT_channels"
    bl_parent_id = "VOLUMINA_PT_study"

    @classmethod
    def poll(cls, context):
        obj = active_study(context)
        return obj is not None and len(obj.volumina.channels) > 0

    def draw(self, context):
        obj = active_study(context)
        s = obj.volumina
        layout = self.layout
        if Study(obj).true_color:
            layout.label(text="A color image: shown in its own colors", icon="COLOR")
            layout.prop(s, "background_color")
        layout.operator("volumina.apply_channels", icon="COLOR")
        layout.template_list("VOLUMINA_UL_channels", "", s, "channels", s, "channel_index",
                             rows=min(4, len(s.channels)))
        if not 0 <= s.channel_index < len(s.channels):
            return
        item = s.channels[s.channel_index]
        col = layout.column(align=True)
        col.prop(item, "window", text="Window")
        col.prop(item, "opacity", slider=True)
        icon = previews.icon(channel_histogram_name(obj.name, s.channel_index))
        if icon is not None:
            layout.template_icon(icon_value=icon, scale=2.5)


CLASSES = (VOLUMINA_UL_channels, VOLUMINA_PT_channels)
