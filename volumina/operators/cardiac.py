"""Building the color-coded left ventricle from a cardiac study (services/cardiac.py)."""
from __future__ import annotations

import bpy

from ..core.cardiac.colormap import MAPPINGS, RANGES
from ..core.cardiac.io_masks import CONVENTIONS
from ..core.cardiac.parameters import PARAMETERS
from ..services.cardiac import SOURCES, CardiacSource, build_lv, default_phase, study_parameters
from .common import VoluminaOperator


class VOLUMINA_OT_build_lv(VoluminaOperator, bpy.types.Operator):
    """Build the color-coded left ventricle and its bull's-eye plot from segmented short-axis MRI"""
    bl_idname = "volumina.build_lv"
    bl_label = "Build Left Ventricle"
    bl_options = {"REGISTER", "UNDO"}

    source: bpy.props.EnumProperty(name="Source", items=SOURCES.enum_items(), default="phantom")
    path: bpy.props.StringProperty(name="Path", subtype="FILE_PATH",
                                   description="The Sunnybrook case folder, contour file or label map")
    convention: bpy.props.EnumProperty(name="Labels", items=CONVENTIONS.enum_items(), default="acdc")
    parameter: bpy.props.EnumProperty(name="Parameter", items=PARAMETERS.enum_items(), default="thickening")
    mapping: bpy.props.EnumProperty(name="Mapping", items=MAPPINGS.enum_items(), default="linear")
    color_range: bpy.props.EnumProperty(name="Colors", items=RANGES.enum_items(), default="red-blue")
    steps: bpy.props.IntProperty(name="Colors (discrete)", default=5, min=2, max=32)
    phases: bpy.props.IntProperty(name="Phases (phantom)", default=20, min=2, max=200)
    slices: bpy.props.IntProperty(name="Slices (phantom)", default=10, min=2, max=64)
    levels: bpy.props.IntProperty(name="Stress levels (phantom)", default=1, min=1, max=8)
    level: bpy.props.IntProperty(name="Stress level", default=1, min=1)
    phase: bpy.props.IntProperty(name="Phase", default=0, min=0,
                                 description="Phase shown, from 1 (0: the first complete phase)")
    points: bpy.props.IntProperty(name="Points per contour", default=128, min=16, max=1024)
    stress_bands: bpy.props.BoolProperty(name="Stress bands", default=False,
                                         description="One sub-band per stress level on every slice band")
    lens_parameter: bpy.props.EnumProperty(name="Lens", items=[("NONE", "No lens", "No second parameter")]
                                           + PARAMETERS.enum_items(), default="NONE")

    def run(self, context):
        source = CardiacSource(self.source, bpy.path.abspath(self.path), self.convention, self.phases,
                               self.slices, self.levels)
        study, params = study_parameters(source, self.points)
        phase = default_phase(study, params, self.points) if self.phase == 0 else self.phase - 1
        build_lv(context, study, params, self.parameter, self.level - 1, phase, self.color_range, self.mapping,
                 self.steps, stress_bands=self.stress_bands,
                 lens_parameter=None if self.lens_parameter == "NONE" else self.lens_parameter)
        for note in params.notes:
            self.report({"WARNING"}, f"Volumina: {note}")
        return f"left ventricle of phase {phase + 1}"

    def invoke(self, context, event):
        return context.window_manager.invoke_props_dialog(self)

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.prop(self, "source")
        if self.source == "phantom":
            col = layout.column(align=True)
            for name in ("phases", "slices", "levels"):
                col.prop(self, name)
        else:
            layout.prop(self, "path")
            if self.source == "labels":
                layout.prop(self, "convention")
        for name in ("parameter", "mapping", "color_range"):
            layout.prop(self, name)
        if self.mapping == "discrete":
            layout.prop(self, "steps")
        for name in ("phase", "level", "stress_bands", "lens_parameter", "points"):
            layout.prop(self, name)


CLASSES = (VOLUMINA_OT_build_lv,)
