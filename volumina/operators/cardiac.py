"""Building the color-coded left ventricle from a cardiac study (services/cardiac.py)."""
from __future__ import annotations

import os

import bpy

from ..core.cardiac.colormap import DEFAULT_RANGE, MAPPINGS, RANGES
from ..core.cardiac.io_masks import CONVENTIONS
from ..core.cardiac.parameters import PARAMETERS
from ..core.engines import BLENDER_ENGINES, ENGINES
from ..services.cardiac import (
    SOURCES,
    CardiacSource,
    build_lv,
    current_lv,
    default_parameter,
    default_phase,
    study_parameters,
)
from ..services.cardiac_figure import FigureOptions, figure_of_scene, model_of_scene
from .common import ModalWork, VoluminaOperator


class VOLUMINA_OT_build_lv(ModalWork, bpy.types.Operator):
    """Build the color-coded left ventricle and its bull's-eye plot from segmented short-axis MRI"""
    bl_idname = "volumina.build_lv"
    bl_label = "Build Left Ventricle"
    bl_options = {"REGISTER", "UNDO"}

    source: bpy.props.EnumProperty(name="Source", items=SOURCES.enum_items(), default="phantom")
    path: bpy.props.StringProperty(name="Path", subtype="FILE_PATH",
                                   description="The Sunnybrook case folder, contour file or label map")
    convention: bpy.props.EnumProperty(name="Labels", items=CONVENTIONS.enum_items(), default="acdc")
    parameter: bpy.props.EnumProperty(name="Parameter", items=[("AUTO", "What the study gives",
                                                                 "Percent systolic thickening, else end-diastolic "
                                                                 "thickness")]
                                      + PARAMETERS.enum_items(), default="AUTO")
    mapping: bpy.props.EnumProperty(name="Mapping", items=MAPPINGS.enum_items(), default="linear")
    color_range: bpy.props.EnumProperty(name="Colors", items=RANGES.enum_items(), default=DEFAULT_RANGE)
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
    use_septum_angle: bpy.props.BoolProperty(name="Septum direction", default=False,
                                             description="Say where the septum lies (contours without an RV)")
    septum_angle: bpy.props.FloatProperty(name="Septum angle", default=180.0, min=-360.0, max=360.0,
                                          description="Degrees counter-clockwise from the image's +x as displayed "
                                                      "(180: the image's left)")

    def work(self, context):
        source = CardiacSource(self.source, bpy.path.abspath(self.path), self.convention, self.phases,
                               self.slices, self.levels, self.septum_angle if self.use_septum_angle else None)
        return _read_and_measure, (source, self.points)

    def finish(self, context, result):
        study, params = result
        phase = default_phase(study, params, self.points) if self.phase == 0 else self.phase - 1
        parameter, why = default_parameter(params) if self.parameter == "AUTO" else (self.parameter, None)
        build_lv(context, study, params, parameter, self.level - 1, phase, self.color_range, self.mapping,
                 self.steps, stress_bands=self.stress_bands,
                 lens_parameter=None if self.lens_parameter == "NONE" else self.lens_parameter)
        s = context.scene.volumina_cardiac      # the panel shows what was built
        s.parameter, s.mapping, s.color_range, s.steps = parameter, self.mapping, self.color_range, self.steps
        s.phase, s.level = phase + 1, self.level
        s.lens_parameter = self.lens_parameter
        for note in ([why] if why else []) + params.notes:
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
        if self.source != "labels":
            row = layout.row()
            row.prop(self, "use_septum_angle")
            sub = row.row()
            sub.enabled = self.use_septum_angle
            sub.prop(self, "septum_angle", text="")


class VOLUMINA_OT_render_cardiac_figure(VoluminaOperator, bpy.types.Operator):
    """Render a patient-education figure of the left ventricle as the Cardiac panel shows it"""
    bl_idname = "volumina.render_cardiac_figure"
    bl_label = "Render Figure"
    bl_options = {"REGISTER"}

    filepath: bpy.props.StringProperty(name="Output", subtype="FILE_PATH", default="//lv_figure.png")
    engine: bpy.props.EnumProperty(name="Engine", items=ENGINES.enum_items(BLENDER_ENGINES), default="cycles")
    size: bpy.props.IntProperty(name="Width", default=1200, min=64, max=8192, description="Pixels; height is half")
    dpi: bpy.props.IntProperty(name="DPI", default=150, min=30, max=2400)
    aha_grid: bpy.props.BoolProperty(name="AHA segments", default=True, description="17-segment lines and numbers")
    segments: bpy.props.BoolProperty(name="Segment values", default=True,
                                     description="One color and its value per AHA segment (else the values point "
                                                 "by point with the segments' numbers)")
    title: bpy.props.StringProperty(name="Study name", description="The study's name on the figure (default: its "
                                                                  "description; never the patient's)")
    animate: bpy.props.BoolProperty(name="Animate the cycle (MP4)", default=False)

    @classmethod
    def poll(cls, context):
        return bool(current_lv(context))

    def run(self, context):
        path = bpy.path.abspath(self.filepath)
        if self.animate and not path.lower().endswith(".mp4"):
            path = path.rsplit(".", 1)[0] + ".mp4"
        out = figure_of_scene(context, path, FigureOptions(
            engine=ENGINES.value(self.engine), size=self.size, dpi=self.dpi, aha_grid=self.aha_grid,
            segments=self.segments, title=self.title or None, animate=path if self.animate else None))
        if not self.animate:
            bpy.data.images.load(out, check_existing=True).reload()
        return f"figure {out}"

    def invoke(self, context, event):
        return context.window_manager.invoke_props_dialog(self)


class VOLUMINA_OT_export_lv_model(VoluminaOperator, bpy.types.Operator):
    """Write the left ventricle colored as the Cardiac panel shows it: glTF (.glb, beating when the study has
    phases) or PLY with its colors and a legend PNG beside it, STL or OBJ to print"""
    bl_idname = "volumina.export_lv_model"
    bl_label = "Export Model"
    bl_options = {"REGISTER"}

    filepath: bpy.props.StringProperty(name="Output", subtype="FILE_PATH", default="//lv_model.glb")
    filter_glob: bpy.props.StringProperty(default="*.glb;*.ply;*.stl;*.obj", options={"HIDDEN"})
    web_page: bpy.props.BoolProperty(name="Web page too", default=True,
                                     description="Also a self-contained .html beside the file that shows the colored "
                                                 "LV in a browser (no network needed)")

    @classmethod
    def poll(cls, context):
        return bool(current_lv(context))

    def run(self, context):
        path = bpy.path.abspath(self.filepath)
        written = model_of_scene(context, path, os.path.splitext(path)[0] + ".html" if self.web_page else None)
        return f"wrote {', '.join(os.path.basename(p) for p in written)}"

    def invoke(self, context, event):
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}


def _read_and_measure(source, points, progress=None):
    """The core half of Build LV (a worker thread may run it): the study read and its wall
    parameters computed."""
    if progress:
        progress(0.0, "reading the cardiac study")
    return study_parameters(source, points)


CLASSES = (VOLUMINA_OT_build_lv, VOLUMINA_OT_render_cardiac_figure, VOLUMINA_OT_export_lv_model)
