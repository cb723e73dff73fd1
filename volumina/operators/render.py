"""Rendering the study (services/render.py) and the render-quality presets."""
from __future__ import annotations

import bpy

from ..core.anatomy import DEFAULT_VIEWS, VIEWS
from ..core.engines import BLENDER_ENGINES, ENGINES, VOLUMINA_ENGINES
from ..services.framing import frame_for_view, preview_in_view
from ..services.previews import show_image
from ..services.render import RenderJob, blender_render, render_study, render_turntable, ui_output_path
from ..services.study import Study
from ..services.study_figure import StudyFigureOptions, study_figure
from ..shaders.looks import LOOKS
from ..shaders.render_presets import QUALITY, apply_quality
from .common import NeedsStudy, VoluminaOperator


class VOLUMINA_OT_render_study(NeedsStudy, VoluminaOperator, bpy.types.Operator):
    """Render the study as the scene shows it (its camera, lights and world) to a PNG: the
    panel's output, size, engine and quality"""
    bl_idname = "volumina.render_study"
    bl_label = "Render Study"
    bl_options = {"REGISTER", "UNDO"}

    filepath: bpy.props.StringProperty(name="Output", subtype="FILE_PATH", default="",
                                       description="Empty: the Render panel's output")
    engine: bpy.props.EnumProperty(name="Engine", items=ENGINES.enum_items(), default="cycles")
    size: bpy.props.IntProperty(name="Size", default=512, min=8, max=8192)
    samples: bpy.props.IntProperty(name="Samples", default=0, min=0,
                                   description="0 keeps the quality preset's samples")
    quality: bpy.props.EnumProperty(name="Quality", items=QUALITY.enum_items(), default="preview")
    frame: bpy.props.BoolProperty(name="Frame study first", default=False,
                                  description="Aim the Volumina camera at the study and make it the scene's "
                                  "camera before rendering (Frame Study)")

    def run(self, context):
        s = context.scene.volumina_render
        given = self.properties.is_property_set
        engine = self.engine if given("engine") else s.renderer
        size = self.size if given("size") else s.output_size
        quality = self.quality if given("quality") else context.scene.volumina_quality
        path = bpy.path.abspath(self.filepath) if self.filepath else ui_output_path(context.scene)
        study = Study.require(context)
        if self.frame:
            frame_for_view(context, study.obj)
        if engine in BLENDER_ENGINES and not bpy.app.background and context.window is not None:
            RenderJob(blender_render(context, study, path, engine, size, self.samples, quality)).start()
            return f"rendering to {path} (the render window shows its progress; Esc stops it)"
        path = render_study(context, path, engine, size, self.samples, quality, frame=False, study=study,
                            stage=False)
        if engine in VOLUMINA_ENGINES:
            # Blender's render window does not show our engines' images: keep the result as
            # an image datablock, shown in an Image Editor when the screen has one
            show_image(context, bpy.data.images.load(path, check_existing=True))
        return f"rendered {path}"


class VOLUMINA_OT_frame_study(NeedsStudy, VoluminaOperator, bpy.types.Operator):
    """Aim the Volumina camera at the study and make it the scene's camera (your own cameras
    are not moved); the 3D view looks through it"""
    bl_idname = "volumina.frame_study"
    bl_label = "Frame Study"
    bl_options = {"REGISTER", "UNDO"}

    def run(self, context):
        cam = frame_for_view(context, Study.require(context).obj)
        space = getattr(context, "space_data", None)
        if space is not None and space.type == "VIEW_3D":
            space.region_3d.view_perspective = "CAMERA"
        return f"'{cam.name}' frames the study"


class VOLUMINA_OT_preview_study(NeedsStudy, VoluminaOperator, bpy.types.Operator):
    """Show the study rendered in this 3D view through the scene camera, in the panel's
    engine (EEVEE for Volumina's own, which render images only); press again for solid
    shading"""
    bl_idname = "volumina.preview_study"
    bl_label = "Preview"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        space = getattr(context, "space_data", None)
        if space is None or space.type != "VIEW_3D":
            cls.poll_message_set("Preview works in a 3D view")
            return False
        return super().poll(context)

    def run(self, context):
        return preview_in_view(context, context.space_data, Study.require(context).obj,
                               context.scene.volumina_render.renderer)


class VOLUMINA_OT_apply_quality(VoluminaOperator, bpy.types.Operator):
    """Set Cycles and EEVEE volume quality from a preset"""
    bl_idname = "volumina.apply_quality"
    bl_label = "Apply Render Quality"
    bl_options = {"REGISTER", "UNDO"}

    quality: bpy.props.EnumProperty(name="Quality", items=QUALITY.enum_items(), default="preview")

    def run(self, context):
        apply_quality(context.scene, self.quality)
        context.scene.volumina_quality = self.quality


class VOLUMINA_OT_render_study_figure(NeedsStudy, VoluminaOperator, bpy.types.Operator):
    """Render a figure of the study for teaching and print: views at one scale with
    orientation letters, a scale bar, the color bar, a title and a caption"""
    bl_idname = "volumina.render_study_figure"
    bl_label = "Render Figure"
    bl_options = {"REGISTER"}

    filepath: bpy.props.StringProperty(name="Output", subtype="FILE_PATH",
                                       description="Empty: beside the Render panel's output")
    views: bpy.props.EnumProperty(name="Views", items=VIEWS.enum_items(), options={"ENUM_FLAG"},
                                  default=set(DEFAULT_VIEWS))
    engine: bpy.props.EnumProperty(name="Engine", items=ENGINES.enum_items(), default="cycles")
    quality: bpy.props.EnumProperty(name="Quality", items=QUALITY.enum_items(), default="preview")
    look: bpy.props.EnumProperty(name="Look", items=[("AUTO", "Automatic", "Cinematic for final quality, else "
                                                      "the study's look")] + LOOKS.enum_items(), default="AUTO")
    size: bpy.props.IntProperty(name="View size", default=384, min=32, max=4096, description="Pixels per view")
    dpi: bpy.props.IntProperty(name="DPI", default=300, min=30, max=2400)
    title: bpy.props.StringProperty(name="Title", description="Empty: the study's name")
    caption: bpy.props.StringProperty(name="Caption", description="Empty: what was rendered, how")
    color_bar: bpy.props.BoolProperty(name="Color bar", default=True)
    scale_bar: bpy.props.BoolProperty(name="Scale bar", default=True)
    letters: bpy.props.BoolProperty(name="Orientation letters", default=True)
    background: bpy.props.FloatVectorProperty(name="Paper", subtype="COLOR", size=3, min=0.0, max=1.0,
                                              default=(1.0, 1.0, 1.0))
    transparent: bpy.props.BoolProperty(name="Transparent", default=False)

    def run(self, context):
        views = tuple(v for v in VIEWS if v in self.views)
        path = bpy.path.abspath(self.filepath) if self.filepath else ui_output_path(context.scene, "figure.png")
        fig = study_figure(context, path, StudyFigureOptions(
            views=views, engine=self.engine, quality=self.quality, look=None if self.look == "AUTO" else self.look,
            size=self.size, dpi=self.dpi, title=self.title or None, caption=self.caption or None,
            background=tuple(self.background), transparent=self.transparent, color_bar=self.color_bar,
            scale_bar=self.scale_bar, letters=self.letters))
        show_image(context, bpy.data.images.load(fig.path, check_existing=True))
        return f"figure {fig.path}"

    def invoke(self, context, event):
        if not self.filepath:              # the dialog shows where it goes
            self.filepath = ui_output_path(context.scene, "figure.png")
        return context.window_manager.invoke_props_dialog(self)


class VOLUMINA_OT_render_turntable(NeedsStudy, VoluminaOperator, bpy.types.Operator):
    """Render frames orbiting the study once about its superior axis, as an MP4 or a folder of PNGs"""
    bl_idname = "volumina.render_turntable"
    bl_label = "Render Turntable"
    bl_options = {"REGISTER"}

    filepath: bpy.props.StringProperty(name="Output", subtype="FILE_PATH",
                                       description="An .mp4 file, or a folder for PNG frames; empty: "
                                                   "beside the Render panel's output")
    frames: bpy.props.IntProperty(name="Frames", default=72, min=2, max=3600)
    engine: bpy.props.EnumProperty(name="Engine", items=ENGINES.enum_items(), default="eevee")
    quality: bpy.props.EnumProperty(name="Quality", items=QUALITY.enum_items(), default="preview")
    size: bpy.props.IntProperty(name="Size", default=512, min=8, max=8192)

    def run(self, context):
        out = bpy.path.abspath(self.filepath) if self.filepath else ui_output_path(context.scene, "turntable.mp4")
        path = render_turntable(context, out, self.frames, self.engine, self.size, 0, self.quality, stage=False)
        return f"turntable {path}"

    def invoke(self, context, event):
        if not self.filepath:
            self.filepath = ui_output_path(context.scene, "turntable.mp4")
        return context.window_manager.invoke_props_dialog(self)


CLASSES = (VOLUMINA_OT_render_study, VOLUMINA_OT_frame_study, VOLUMINA_OT_preview_study, VOLUMINA_OT_apply_quality,
           VOLUMINA_OT_render_study_figure, VOLUMINA_OT_render_turntable)
