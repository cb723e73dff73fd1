"""The Lighting and Render panels (Outlines, Post-processing and Developer sub-panels): the
face of operators/render.py (frame, preview, render a still, a figure, a turntable)."""
from __future__ import annotations

import bpy

from ..core.engines import BLENDER_ENGINES, USER_ENGINES
from ..services.render import ui_output_path
from ..shaders.looks import LIGHT_NAMES
from .common import VoluminaSidebar, aligned, analyze


class VOLUMINA_PT_lighting(VoluminaSidebar, bpy.types.Panel):
    """Volumina's lights (placed by the look) and the background."""
    bl_label = "Lighting"
    bl_idname = "VOLUMINA_PT_lighting"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        layout = aligned(self.layout)
        s = context.scene.volumina_render
        layout.prop(s, "background")
        layout.prop(s, "transparent")
        lights = [context.scene.objects[n] for n in LIGHT_NAMES if n in context.scene.objects]
        for light in lights:
            layout.prop(light.data, "energy", text=light.name)
        if not lights:
            layout.label(text="The look places Volumina's lights", icon="INFO")


class VOLUMINA_PT_render(VoluminaSidebar, bpy.types.Panel):
    bl_label = "Render"
    bl_idname = "VOLUMINA_PT_render"

    def draw(self, context):
        layout = aligned(self.layout)
        s = context.scene.volumina_render
        row = layout.row(align=True)
        for engine in offered_engines(s):
            row.prop_enum(s, "renderer", engine)
        if s.renderer in BLENDER_ENGINES:
            layout.prop(context.scene, "volumina_quality", text="Quality")
        else:
            row = layout.row(align=True)
            row.prop(s, "step_voxels")
            analyze(row, "step_size")
            if s.renderer == "volumina-gpu":
                layout.prop(s, "slice_mode")
                if s.slice_mode != "NONE":
                    layout.prop(s, "slice_count")
        layout.prop(s, "output_path")
        layout.label(text=f"-> {ui_output_path(context.scene)}")
        layout.prop(s, "output_size")
        row = layout.row(align=True)
        row.operator("volumina.frame_study", icon="VIEW_CAMERA")
        space = getattr(context, "space_data", None)
        row.operator("volumina.preview_study", icon="SHADING_RENDERED",
                     depress=space is not None and space.type == "VIEW_3D" and space.shading.type == "RENDERED")
        op = row.operator("volumina.render_study", icon="RENDER_STILL")
        op.engine, op.quality, op.size = s.renderer, context.scene.volumina_quality, s.output_size
        row = layout.row(align=True)
        op = row.operator("volumina.render_study_figure", icon="IMAGE_DATA")
        op.engine, op.quality = s.renderer, context.scene.volumina_quality
        op = row.operator("volumina.render_turntable", icon="FILE_MOVIE")
        op.engine, op.quality = s.renderer, context.scene.volumina_quality


class VOLUMINA_PT_outlines(VoluminaSidebar, bpy.types.Panel):
    bl_label = "Outlines"
    bl_idname = "VOLUMINA_PT_outlines"
    bl_parent_id = "VOLUMINA_PT_render"
    bl_options = {"DEFAULT_CLOSED"}

    def draw_header(self, context):
        self.layout.prop(context.scene.volumina_render, "use_outline", text="")

    def draw(self, context):
        layout = aligned(self.layout)
        s = context.scene.volumina_render
        layout.active = s.use_outline
        row = layout.row(align=True)
        row.prop(s, "outline_thickness")
        analyze(row, "outline")
        layout.prop(s, "outline_mode", expand=True)
        layout.prop(s, "outline_color")


class VOLUMINA_PT_post(VoluminaSidebar, bpy.types.Panel):
    bl_label = "Post-processing"
    bl_idname = "VOLUMINA_PT_post"
    bl_parent_id = "VOLUMINA_PT_render"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        layout = aligned(self.layout)
        s = context.scene.volumina_render
        layout.prop(s, "post")
        if s.post == "HIGHPASS":
            layout.prop(s, "post_m")


def offered_engines(settings) -> tuple:
    """The engines the Render panel offers: Cycles, EEVEE and Volumina's preview; the
    reference engine only with the developer option (or while it is the one chosen)."""
    extra = ("volumina-ref",) if settings.developer or settings.renderer == "volumina-ref" else ()
    return USER_ENGINES + extra


class VOLUMINA_PT_developer(VoluminaSidebar, bpy.types.Panel):
    bl_label = "Developer"
    bl_idname = "VOLUMINA_PT_developer"
    bl_parent_id = "VOLUMINA_PT_render"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        self.layout.prop(context.scene.volumina_render, "developer")


CLASSES = (VOLUMINA_PT_lighting, VOLUMINA_PT_render, VOLUMINA_PT_outlines, VOLUMINA_PT_post, VOLUMINA_PT_developer)
