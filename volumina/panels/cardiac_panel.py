"""The Cardiac sidebar panel: build the LV, then choose what it shows (draw only)."""
from __future__ import annotations

import bpy

from ..services.cardiac import current_lv
from ..services.study import is_study
from .common import VoluminaSidebar


class VOLUMINA_PT_cardiac(VoluminaSidebar, bpy.types.Panel):
    bl_label = "Cardiac"
    bl_idname = "VOLUMINA_PT_cardiac"

    @classmethod
    def poll(cls, context):
        """Shown with a left ventricle, or in a file that is not a CT session."""
        return bool(current_lv(context)) or not any(
            is_study(o) and o.volumina.modality == "CT" for o in context.scene.objects)

    def draw(self, context):
        layout = self.layout
        layout.operator("volumina.build_lv", icon="MESH_UVSPHERE")
        lv = current_lv(context)
        if not lv:
            layout.label(text="No left ventricle in the scene", icon="INFO")
            return
        layout.label(text=f"Showing {lv['epicardium'].name}", icon="MESH_UVSPHERE")
        s = context.scene.volumina_cardiac
        col = layout.column(align=True)
        col.prop(s, "parameter")
        col.prop(s, "mapping")
        if s.mapping == "discrete":
            col.prop(s, "steps")
        elif s.mapping == "smoothstep":
            row = col.row(align=True)
            row.prop(s, "p_left")
            row.prop(s, "p_right")
        col.prop(s, "color_range")
        row = layout.row(align=True)
        row.prop(s, "level")
        row.prop(s, "phase")
        layout.prop(s, "aha_segments")
        row = layout.row(align=True)
        row.operator("volumina.render_cardiac_figure", icon="RENDER_STILL")
        row.operator("volumina.export_lv_model", icon="EXPORT")
        box = layout.box()
        box.prop(s, "lens_parameter")
        if s.lens_parameter != "NONE":
            box.prop(s, "lens_range")
            if "lens" not in lv:
                box.label(text="Build with a lens to get the 'LV lens' Empty", icon="INFO")


CLASSES = (VOLUMINA_PT_cardiac,)
