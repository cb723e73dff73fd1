"""Volumina's Blender properties: per volume object (study facts, classification) and per
scene (render settings, cardiac display, assessment slider). Enum items come from core's
vocabularies; update callbacks call services. Operators and services write them; panels
only read them."""
from __future__ import annotations

import bpy

from .core.cardiac.colormap import DEFAULT_RANGE, MAPPINGS, RANGES
from .core.cardiac.parameters import PARAMETERS
from .core.engines import ENGINES
from .core.enhance import POST_FILTERS
from .core.transfer import PRESETS
from .services import assessment, cardiac, channels, classification, looks
from .services.study import Study, is_study
from .shaders.looks import LOOKS
from .shaders.render_presets import QUALITY


def _update_preset(self, context):
    if is_study(self.id_data) and self.id_data.data.materials:
        classification.apply_preset(Study(self.id_data))


def _update_opacity(self, context):
    if is_study(self.id_data):
        classification.apply_opacity_scale(Study(self.id_data))


def _update_channels(self, context):
    obj = self.id_data
    if is_study(obj) and obj.volumina.channels_live:
        channels.apply_channels(Study(obj))


def _update_background(self, context):
    obj = self.id_data
    if is_study(obj) and obj.volumina.channels_live:
        channels.set_background(context, Study(obj), tuple(obj.volumina.background_color))


class VoluminaChannel(bpy.types.PropertyGroup):
    """One channel of a multichannel study as the Channels list shows and edits it (its facts,
    range and grid, are the study's: services/study.py)."""
    name: bpy.props.StringProperty(name="Name")
    visible: bpy.props.BoolProperty(name="Visible", default=True, update=_update_channels,
                                    description="Show this channel (hidden channels add nothing to the mixture)")
    color: bpy.props.FloatVectorProperty(name="Color", subtype="COLOR_GAMMA", size=3, min=0.0, max=1.0,
                                         default=(1.0, 1.0, 1.0), update=_update_channels,
                                         description="The color the channel glows and absorbs in")
    window: bpy.props.FloatVectorProperty(name="Window", size=2, update=_update_channels,
                                          description="The channel's values from transparent to its full opacity")
    opacity: bpy.props.FloatProperty(name="Opacity", min=0.0, max=1.0, default=0.1, precision=4,
                                     update=_update_channels,
                                     description="Opacity per mm at the top of the window")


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
    value_offset: bpy.props.FloatProperty(name="Value offset", default=0.0,
                                          description="What the 'value' grid's 0 means (core/vdb.py)")
    mm_to_units: bpy.props.FloatProperty(name="Units per mm", default=0.001)
    length_scale: bpy.props.FloatProperty(
        name="Shown enlarged", default=1.0, min=1.0,
        description="How many times the study's lengths are enlarged in the scene (studies under 1 mm across, "
                    "core/volume.py display_magnification); true lengths are its own divided by this")
    absolute_values: bpy.props.BoolProperty(
        name="Absolute values", default=True,
        description="The values mean the same in every study (CT, HU); otherwise presets written for "
                    "relative data fit the study's percentile window (core/value_scale.py)")
    window: bpy.props.FloatVectorProperty(name="Percentile window", size=2,
                                          description="The study's 0.5th and 99.5th percentiles")
    preset: bpy.props.EnumProperty(name="Transfer function", items=PRESETS.enum_items(), default="ct-bone",
                                   update=_update_preset)
    opacity_scale: bpy.props.FloatProperty(
        name="Opacity scale", default=1.0, min=0.0, soft_max=10.0,
        description="Multiplies the extinction of the transfer function",
        update=_update_opacity)
    surface_iso: bpy.props.FloatProperty(name="Iso-value", default=300.0,
                                         description="Where the iso-surface lies in the study's values (bone in a "
                                                     "CT: 300 HU)")
    channels: bpy.props.CollectionProperty(type=VoluminaChannel)
    background_color: bpy.props.FloatVectorProperty(
        name="Background", subtype="COLOR_GAMMA", size=3, min=0.0, max=1.0, default=(0.0, 0.0, 0.0),
        update=_update_background,
        description="A color study's background (the embedding medium): voxels near this color are transparent")
    channel_index: bpy.props.IntProperty(name="Channel", default=0)
    channels_live: bpy.props.BoolProperty(default=False, description="Channel edits rebuild the material")


POST_ITEMS = [("NONE", "None", "No post-processing")] + [(n.upper(), label, d) for n, label, d in
                                                           POST_FILTERS.enum_items()]


class VoluminaRenderSettings(bpy.types.PropertyGroup):
    """Scene settings of Volumina's renders: renderer, outlines (Eq. 3.12), post-processing."""
    renderer: bpy.props.EnumProperty(name="Renderer", items=ENGINES.enum_items(), default="cycles")
    developer: bpy.props.BoolProperty(
        name="Reference engine", default=False,
        description="Also offer Volumina's NumPy reference ray caster: the exact integral, slow, for checking "
                    "the other engines against")
    step_voxels: bpy.props.FloatProperty(
        name="Step (voxels)", default=1.0, min=0.01, soft_max=4.0,
        description="Ray-casting step of Volumina's renderers, in voxels of the finest spacing")
    look: bpy.props.EnumProperty(name="Look", items=LOOKS.enum_items(), default="standard", update=_update_look,
                                 description="How the study is lit and shaded, in every engine: choosing one "
                                 "sets the material, Volumina's lights, the world and the color management")
    background: bpy.props.FloatVectorProperty(name="Background", subtype="COLOR", size=3, min=0.0, max=1.0,
                                              default=(0.02, 0.02, 0.025), update=_update_look)
    transparent: bpy.props.BoolProperty(name="Transparent background", default=False, update=_update_look)
    output_path: bpy.props.StringProperty(
        name="Output", subtype="FILE_PATH", default="",
        description="Where Render Study writes its PNG; empty: next to the .blend file (in your home folder "
                    "while the file is unsaved)")
    output_size: bpy.props.IntProperty(name="Size", default=512, min=8, max=8192,
                                       description="Width and height of the rendered image, pixels")
    use_outline: bpy.props.BoolProperty(name="Outlines", default=False,
                                        description="Draw outlines where the view grazes surfaces")
    outline_thickness: bpy.props.FloatProperty(name="Thickness (mm)", default=2.0, min=0.01, soft_max=20.0,
                                               description="How far from a grazed surface the outline reaches "
                                               "(T in the thesis's Eq. 3.12)")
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
    post_m: bpy.props.FloatProperty(name="Strength", default=0.5, soft_min=0.0, soft_max=4.0,
                                    description="How much fine detail is enhanced (the high-pass kernel's "
                                    "parameter m, thesis 3.2.2)")


def _update_look(self, context):
    looks.apply_scene_look(context)


def _update_cardiac(self, context):
    cardiac.refresh_cardiac(context)


class VoluminaCardiac(bpy.types.PropertyGroup):
    """What the LV and bull's-eye show (thesis 4.3); edits the materials, recomputes nothing."""
    parameter: bpy.props.EnumProperty(name="Parameter", items=PARAMETERS.enum_items(), default="thickening",
                                      update=_update_cardiac)
    mapping: bpy.props.EnumProperty(name="Mapping", items=MAPPINGS.enum_items(), default="linear",
                                    update=_update_cardiac)
    color_range: bpy.props.EnumProperty(name="Colors", items=RANGES.enum_items(), default=DEFAULT_RANGE,
                                        update=_update_cardiac)
    steps: bpy.props.IntProperty(name="Colors", default=5, min=2, max=32, update=_update_cardiac)
    p_left: bpy.props.FloatProperty(name="p left", default=1.0, update=_update_cardiac)
    p_right: bpy.props.FloatProperty(name="p right", default=3.0, update=_update_cardiac)
    level: bpy.props.IntProperty(name="Stress level", default=1, min=1, update=_update_cardiac)
    phase: bpy.props.IntProperty(name="Phase", default=1, min=1, update=_update_cardiac,
                                 description="The phase shown, numbered from 1 (its frame on the timeline)")
    aha_segments: bpy.props.BoolProperty(name="AHA segments", default=False, update=_update_cardiac,
                                         description="The bull's-eye shows the 17 segment means")
    lens_parameter: bpy.props.EnumProperty(name="Lens", items=[("NONE", "None", "No second parameter")]
                                           + PARAMETERS.enum_items(), default="NONE", update=_update_cardiac)
    lens_range: bpy.props.EnumProperty(name="Lens colors", items=RANGES.enum_items(), default="dark-yellow",
                                       update=_update_cardiac)


def _update_assess_slider(self, context):
    if not self.guard:
        assessment.slider_moved(context)


def _update_assess_scaling(self, context):
    if not self.guard:
        assessment.scaling_changed(context)


class VoluminaAssess(bpy.types.PropertyGroup):
    """The graph slider of the last analysis (thesis 5.5): dragging ``position`` sets the
    analysed parameter through the chosen scaling."""
    position: bpy.props.FloatProperty(name="Slider", min=0.0, max=1.0, default=0.5, subtype="FACTOR",
                                      update=_update_assess_slider)
    scaling: bpy.props.EnumProperty(name="Scaling", items=[
        ("LINEAR", "Linear", "The parameter's own scale"),
        ("CLAMPED", "Clamped", "The clamps' sub-range stretched over the slider (Fig. 5.6)"),
        ("AUTOMATIC", "Automatic", "Sub-regions sized by the change inside them (Fig. 5.7)")],
        default="AUTOMATIC", update=_update_assess_scaling)
    clamp_low: bpy.props.FloatProperty(name="Clamp low", default=0.0)
    clamp_high: bpy.props.FloatProperty(name="Clamp high", default=1.0)
    clamp_share: bpy.props.FloatProperty(
        name="Share", default=1.0, min=0.01, max=1.0, subtype="FACTOR",
        description="How much of the slider the clamped range takes; the rest maps the values outside it")
    guard: bpy.props.BoolProperty(default=False, options={"HIDDEN", "SKIP_SAVE"})


class VoluminaTFPoint(bpy.types.PropertyGroup):
    value: bpy.props.FloatProperty(name="Value", description="Where on the field's axis")
    opacity: bpy.props.FloatProperty(name="Opacity", min=0.0, max=1.0, subtype="FACTOR")


class VoluminaComponentEdit(bpy.types.PropertyGroup):
    """The component being edited in the Classification panel (operators/component_edit.py)."""
    index: bpy.props.IntProperty(default=-1)
    field: bpy.props.StringProperty()
    lo: bpy.props.FloatProperty()
    hi: bpy.props.FloatProperty()
    points: bpy.props.CollectionProperty(type=VoluminaTFPoint)
    active: bpy.props.IntProperty(default=0)


def register():
    bpy.utils.register_class(VoluminaTFPoint)
    bpy.utils.register_class(VoluminaComponentEdit)
    bpy.types.Scene.volumina_component_edit = bpy.props.PointerProperty(type=VoluminaComponentEdit)
    bpy.utils.register_class(VoluminaChannel)
    bpy.utils.register_class(VoluminaStudy)
    bpy.utils.register_class(VoluminaAssess)
    bpy.types.Scene.volumina_assess = bpy.props.PointerProperty(type=VoluminaAssess)
    bpy.utils.register_class(VoluminaCardiac)
    bpy.types.Scene.volumina_cardiac = bpy.props.PointerProperty(type=VoluminaCardiac)
    bpy.utils.register_class(VoluminaRenderSettings)
    bpy.types.Scene.volumina_render = bpy.props.PointerProperty(type=VoluminaRenderSettings)
    bpy.types.Object.volumina = bpy.props.PointerProperty(type=VoluminaStudy)
    bpy.types.Scene.volumina_quality = bpy.props.EnumProperty(
        name="Render quality", items=QUALITY.enum_items(), default="final",
        description="Cycles and EEVEE volume quality for renders from the panel (preview: quick, final: clean)")


def unregister():
    del bpy.types.Scene.volumina_component_edit
    bpy.utils.unregister_class(VoluminaComponentEdit)
    bpy.utils.unregister_class(VoluminaTFPoint)
    del bpy.types.Scene.volumina_assess
    bpy.utils.unregister_class(VoluminaAssess)
    del bpy.types.Scene.volumina_cardiac
    bpy.utils.unregister_class(VoluminaCardiac)
    del bpy.types.Scene.volumina_render
    bpy.utils.unregister_class(VoluminaRenderSettings)
    del bpy.types.Scene.volumina_quality
    del bpy.types.Object.volumina
    bpy.utils.unregister_class(VoluminaStudy)
    bpy.utils.unregister_class(VoluminaChannel)
