"""Volumina's Blender properties: per volume object (study facts, classification) and per
scene (render quality). Operators write them; panels only read them."""
from __future__ import annotations

import bpy

from .core.transfer import PRESETS as TF_PRESETS
from .shaders.render_presets import PRESETS as QUALITY_PRESETS

TF_ITEMS = [(k, v.name, f"Transfer function '{v.name}'") for k, v in TF_PRESETS.items()]
QUALITY_ITEMS = [(k, k.capitalize(), f"Render quality '{k}'") for k in QUALITY_PRESETS]


def _update_preset(self, context):
    from .operators.study_object import refresh_material
    refresh_material(self.id_data, preset_changed=True)


def _update_opacity(self, context):
    from .operators.study_object import refresh_material
    refresh_material(self.id_data)


class VoluminaStudy(bpy.types.PropertyGroup):
    is_study: bpy.props.BoolProperty(default=False)
    source: bpy.props.StringProperty(name="Source")
    modality: bpy.props.StringProperty(name="Modality")
    unit: bpy.props.StringProperty(name="Unit")
    dims: bpy.props.IntVectorProperty(name="Dimensions (x, y, z)", size=3)
    frames: bpy.props.IntProperty(name="Frames", default=1)
    spacing: bpy.props.FloatVectorProperty(name="Spacing (x, y, z) mm", size=3, precision=3)
    value_min: bpy.props.FloatProperty(name="Min")
    value_max: bpy.props.FloatProperty(name="Max")
    mm_to_units: bpy.props.FloatProperty(name="Units per mm", default=0.001)
    preset: bpy.props.EnumProperty(name="Transfer function", items=TF_ITEMS, default="ct-bone",
                                   update=_update_preset)
    opacity_scale: bpy.props.FloatProperty(
        name="Opacity scale", default=1.0, min=0.0, soft_max=10.0,
        description="Multiplies the extinction of the transfer function",
        update=_update_opacity)


RENDERER_ITEMS = [
    ("CYCLES", "Cycles", "Path-traced volumes (Blender)"),
    ("BLENDER_EEVEE", "EEVEE", "Rasterised froxel volumes (Blender)"),
    ("VOLUMINA_GPU", "Volumina GPU", "Volumina's GLSL ray caster, offscreen: fast, exact model"),
    ("VOLUMINA_REF", "Volumina reference", "Volumina's NumPy ray caster: the reference, slow"),
]
POST_ITEMS = [("NONE", "None", "No post-processing"),
              ("HIGHPASS", "High-pass + screen", "Detail enhancement of thesis 3.2.2 (parameter m)"),
              ("BLUR", "Blur", "3x3 blur"), ("SHARPEN", "Sharpen", "3x3 sharpen"),
              ("EMBOSS", "Emboss", "3x3 emboss")]


class VoluminaRenderSettings(bpy.types.PropertyGroup):
    """Scene settings of Volumina's renders: renderer, outlines (Eq. 3.12), post-processing."""
    renderer: bpy.props.EnumProperty(name="Renderer", items=RENDERER_ITEMS, default="CYCLES")
    step_voxels: bpy.props.FloatProperty(
        name="Step (voxels)", default=1.0, min=0.01, soft_max=4.0,
        description="Ray-casting step of Volumina's renderers, in voxels of the finest spacing")
    shaded: bpy.props.BoolProperty(
        name="Shaded", default=True,
        description="Light samples with gradient normals (Blinn-Phong) in Volumina's renderers")
    use_outline: bpy.props.BoolProperty(name="Outlines", default=False,
                                        description="Draw outlines where the view grazes surfaces")
    outline_thickness: bpy.props.FloatProperty(name="Thickness T (mm)", default=2.0, min=0.01,
                                               soft_max=20.0)
    outline_mode: bpy.props.EnumProperty(name="Mode", items=[
        ("SMOOTH", "Smooth", "Blend towards the outline color"),
        ("SHARP", "Sharp", "Replace by the outline color")], default="SMOOTH")
    outline_color: bpy.props.FloatVectorProperty(name="Color", subtype="COLOR", size=3,
                                                 default=(0.0, 0.0, 0.0), min=0.0, max=1.0)
    slice_mode: bpy.props.EnumProperty(name="Slices", items=[
        ("NONE", "Ray casting", "Image-order: one ray per pixel"),
        ("AXIS", "Axis-aligned slices", "Object-order: textured slices across the array axis most facing "
                 "the viewer (thesis Fig. 2.7)"),
        ("VIEW", "View-aligned slices", "Object-order: textured slices facing the camera (Fig. 2.8)")],
        default="NONE", description="Volumina GPU: ray casting, or the educational slice stacks")
    slice_count: bpy.props.IntProperty(name="Slice count", default=16, min=1, max=4096,
                                       description="Few slices show the slices; many approach ray casting")
    post: bpy.props.EnumProperty(name="Post-processing", items=POST_ITEMS, default="NONE")
    post_m: bpy.props.FloatProperty(name="m", default=0.5, soft_min=0.0, soft_max=4.0,
                                    description="High-pass kernel parameter m")


def register():
    bpy.utils.register_class(VoluminaStudy)
    bpy.utils.register_class(VoluminaRenderSettings)
    bpy.types.Scene.volumina_render = bpy.props.PointerProperty(type=VoluminaRenderSettings)
    bpy.types.Object.volumina = bpy.props.PointerProperty(type=VoluminaStudy)
    bpy.types.Scene.volumina_quality = bpy.props.EnumProperty(
        name="Render quality", items=QUALITY_ITEMS, default="preview")


def unregister():
    del bpy.types.Scene.volumina_render
    bpy.utils.unregister_class(VoluminaRenderSettings)
    del bpy.types.Scene.volumina_quality
    del bpy.types.Object.volumina
    bpy.utils.unregister_class(VoluminaStudy)
