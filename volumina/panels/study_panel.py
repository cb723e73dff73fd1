"""The Volumina sidebar tab in the 3D view: the study, its classification, render quality."""
from __future__ import annotations

import bpy

from ..core.engines import BLENDER_ENGINES
from ..services.render import ui_output_path
from ..services.study import active_study


class VoluminaSidebar:
    """Where every Volumina panel lives: the 3D view's sidebar, tab 'Volumina'."""
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Volumina"


def analyze(layout, param: str, point: int = 0) -> None:
    """The small Analyze button next to a parameter (thesis 5.5: the graph slider shows in
    the Assess panel)."""
    op = layout.operator("volumina.analyze_parameter", text="", icon="GRAPH")
    op.param, op.point = param, point


class VOLUMINA_PT_study(VoluminaSidebar, bpy.types.Panel):
    bl_label = "Study"
    bl_idname = "VOLUMINA_PT_study"

    def draw(self, context):
        layout = self.layout
        row = layout.row(align=True)
        row.operator("volumina.import_volume", text="Import", icon="IMPORT")
        row.operator("volumina.load_sample", text="Sample", icon="VOLUME_DATA")
        obj = active_study(context)
        if obj is None:
            layout.label(text="No study in the scene", icon="INFO")
            return
        s = obj.volumina
        col = layout.column(align=True)
        col.label(text=obj.name, icon="OUTLINER_OB_VOLUME")
        col.label(text=f"{s.modality or 'unknown modality'} from {s.source or '?'}")
        col.label(text="Voxels {} x {} x {}".format(*s.dims)
                  + (f", {s.frames} frames" if s.frames > 1 else ""))
        col.label(text="Spacing {:.3g} x {:.3g} x {:.3g} mm".format(*s.spacing))
        col.label(text=f"Values {s.value_min:.6g} to {s.value_max:.6g} {s.unit}")
        box = layout.box()
        box.label(text="Classification", icon="NODE_MATERIAL")
        box.prop(s, "preset", text="")
        row = box.row(align=True)
        row.prop(s, "opacity_scale")
        analyze(row, "opacity_scale")


class VOLUMINA_PT_render(VoluminaSidebar, bpy.types.Panel):
    bl_label = "Render"
    bl_idname = "VOLUMINA_PT_render"

    def draw(self, context):
        layout = self.layout
        s = context.scene.volumina_render
        layout.prop(s, "renderer")
        layout.prop(s, "look")
        row = layout.row(align=True)
        row.prop(s, "background", text="")
        row.prop(s, "transparent", toggle=True)
        if s.renderer in BLENDER_ENGINES:
            layout.prop(context.scene, "volumina_quality", text="Quality")
        else:
            row = layout.row(align=True)
            row.prop(s, "step_voxels")
            analyze(row, "step_size")
            if s.renderer == "volumina-gpu":
                row = layout.row(align=True)
                row.prop(s, "slice_mode", text="")
                if s.slice_mode != "NONE":
                    row.prop(s, "slice_count", text="")
        box = layout.box()
        box.prop(s, "use_outline")
        if s.use_outline:
            col = box.column(align=True)
            row = col.row(align=True)
            row.prop(s, "outline_thickness")
            analyze(row, "outline")
            col.row(align=True).prop(s, "outline_mode", expand=True)
            col.prop(s, "outline_color")
        box = layout.box()
        box.prop(s, "post")
        if s.post == "HIGHPASS":
            box.prop(s, "post_m")
        col = layout.column(align=True)
        col.prop(s, "output_path", text="")
        col.label(text=f"-> {ui_output_path(context.scene)}")
        col.prop(s, "output_size")
        row = layout.row(align=True)
        row.operator("volumina.frame_study", icon="VIEW_CAMERA")
        op = row.operator("volumina.render_study", icon="RENDER_STILL")
        op.engine, op.quality, op.size = s.renderer, context.scene.volumina_quality, s.output_size
        row = layout.row(align=True)
        op = row.operator("volumina.render_study_figure", icon="IMAGE_DATA")
        op.engine, op.quality = s.renderer, context.scene.volumina_quality
        op = row.operator("volumina.render_turntable", icon="FILE_MOVIE")
        op.engine, op.quality = s.renderer, context.scene.volumina_quality


CLASSES = (VOLUMINA_PT_study, VOLUMINA_PT_render)
