"""Rendering the study (services/render.py) and the render-quality presets."""
from __future__ import annotations

import bpy

from ..core.engines import ENGINES, VOLUMINA_ENGINES
from ..services.render import render_study
from ..shaders.render_presets import QUALITY, apply_quality
from .common import NeedsStudy, VoluminaOperator


class VOLUMINA_OT_render_study(NeedsStudy, VoluminaOperator, bpy.types.Operator):
    """Render the study to an image file with a framed camera"""
    bl_idname = "volumina.render_study"
    bl_label = "Render Study"
    bl_options = {"REGISTER"}

    filepath: bpy.props.StringProperty(name="Output", subtype="FILE_PATH", default="//volumina.png")
    engine: bpy.props.EnumProperty(name="Engine", items=ENGINES.enum_items(), default="cycles")
    size: bpy.props.IntProperty(name="Size", default=512, min=8, max=8192)
    samples: bpy.props.IntProperty(name="Samples", default=0, min=0,
                                   description="0 keeps the quality preset's samples")
    quality: bpy.props.EnumProperty(name="Quality", items=QUALITY.enum_items(), default="preview")
    frame: bpy.props.BoolProperty(name="Frame camera", default=True)

    def run(self, context):
        path = render_study(context, bpy.path.abspath(self.filepath), self.engine, self.size, self.samples,
                            self.quality, self.frame)
        if self.engine in VOLUMINA_ENGINES:
            # Blender's render window does not show our engines' images: keep the result as
            # an image datablock to open in an Image Editor
            bpy.data.images.load(path, check_existing=True).reload()
        return f"rendered {path}"


class VOLUMINA_OT_apply_quality(VoluminaOperator, bpy.types.Operator):
    """Set Cycles and EEVEE volume quality from a preset"""
    bl_idname = "volumina.apply_quality"
    bl_label = "Apply Render Quality"
    bl_options = {"REGISTER", "UNDO"}

    quality: bpy.props.EnumProperty(name="Quality", items=QUALITY.enum_items(), default="preview")

    def run(self, context):
        apply_quality(context.scene, self.quality)
        context.scene.volumina_quality = self.quality


CLASSES = (VOLUMINA_OT_render_study, VOLUMINA_OT_apply_quality)
