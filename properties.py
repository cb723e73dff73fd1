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


def register():
    bpy.utils.register_class(VoluminaStudy)
    bpy.types.Object.volumina = bpy.props.PointerProperty(type=VoluminaStudy)
    bpy.types.Scene.volumina_quality = bpy.props.EnumProperty(
        name="Render quality", items=QUALITY_ITEMS, default="preview")


def unregister():
    del bpy.types.Scene.volumina_quality
    del bpy.types.Object.volumina
    bpy.utils.unregister_class(VoluminaStudy)
