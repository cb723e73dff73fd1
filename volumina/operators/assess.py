"""Parameter assessment (services/assessment.py): a graph slider of one parameter, modal
with progress and Esc in the UI, synchronous in background mode; a control point's
stability map."""
from __future__ import annotations

import bpy

from ..core.assess.compare import METRICS
from ..core.assess.parameters import ASSESSABLE
from ..core.errors import VoluminaError
from ..services.assessment import SliderJob, stability
from ..services.study import Study
from .common import NeedsStudy, VoluminaOperator


class VOLUMINA_OT_analyze_parameter(NeedsStudy, bpy.types.Operator):
    """Render the parameter's range with the GPU ray caster and show how much the image
    changes along it (a graph slider); Esc cancels"""
    bl_idname = "volumina.analyze_parameter"
    bl_label = "Analyze"
    bl_options = {"REGISTER"}

    param: bpy.props.EnumProperty(name="Parameter", items=ASSESSABLE.enum_items(), default="step_size")
    point: bpy.props.IntProperty(name="Index", default=0, min=0,
                                 description="Control point, threshold or weight number (from 0)")
    samples: bpy.props.IntProperty(name="Samples", default=128, min=2, max=4096)
    batch: bpy.props.IntProperty(name="Batch", default=16, min=2, max=256)
    size: bpy.props.IntProperty(name="Image size", default=96, min=16, max=1024)
    metric: bpy.props.EnumProperty(name="Metric", items=METRICS.enum_items(), default="delta_e")

    def _start(self, context):
        self.job = SliderJob(context, Study.require(context), self.param, self.point, self.samples, self.batch,
                             self.size, self.metric)
        self.steps = self.job.steps()
        self.study_name = self.job.target.study.name
        context.window_manager.progress_begin(0.0, 1.0)

    def _finish(self, context):
        context.window_manager.progress_end()
        self.job.store()
        self.report({"INFO"}, f"Volumina: analysed {self.param} over {len(self.job.values)} samples")
        return {"FINISHED"}

    def execute(self, context):
        try:
            self._start(context)
            for fraction in self.steps:
                context.window_manager.progress_update(fraction)
            return self._finish(context)
        except VoluminaError as err:
            context.window_manager.progress_end()
            self.report({"ERROR"}, f"Volumina: {err}")
            return {"CANCELLED"}

    def invoke(self, context, event):
        if bpy.app.background:
            return self.execute(context)
        try:
            self._start(context)
        except VoluminaError as err:
            self.report({"ERROR"}, f"Volumina: {err}")
            return {"CANCELLED"}
        self.timer = context.window_manager.event_timer_add(0.01, window=context.window)
        context.window_manager.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        if event.type == "ESC":
            return self._stop(context, "cancelled; nothing was changed")
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        if bpy.data.objects.get(self.study_name) is None:
            return self._stop(context, "the study was deleted during the analysis")
        try:
            fraction = next(self.steps)
        except StopIteration:
            context.window_manager.event_timer_remove(self.timer)
            return self._finish(context)
        except VoluminaError as err:
            return self._stop(context, str(err))
        context.window_manager.progress_update(fraction)
        return {"RUNNING_MODAL"}

    def _stop(self, context, why):
        context.window_manager.event_timer_remove(self.timer)
        context.window_manager.progress_end()
        self.report({"WARNING"}, f"Volumina: analysis {why}")
        return {"CANCELLED"}


class VOLUMINA_OT_analyze_stability(NeedsStudy, VoluminaOperator, bpy.types.Operator):
    """Map how much the image changes when a transfer-function control point moves
    (stability map, arrows and shape)"""
    bl_idname = "volumina.analyze_stability"
    bl_label = "Stability Map"
    bl_options = {"REGISTER"}

    point: bpy.props.IntProperty(name="Control point", default=1, min=0)
    grid: bpy.props.IntProperty(name="Grid", default=12, min=2, max=64)
    arrows: bpy.props.IntProperty(name="Arrows", default=12, min=0, max=64)
    size: bpy.props.IntProperty(name="Image size", default=64, min=16, max=512)
    batch: bpy.props.IntProperty(name="Batch", default=16, min=2, max=256)
    metric: bpy.props.EnumProperty(name="Metric", items=METRICS.enum_items(), default="delta_e")

    def run(self, context):
        wm = context.window_manager
        wm.progress_begin(0.0, 1.0)
        try:
            stability(context, Study.require(context), self.point, (self.grid, self.grid), self.arrows, self.size,
                      self.batch, self.metric, progress=lambda f: wm.progress_update(0.8 * f))
        finally:
            wm.progress_end()
        return f"stability of control point {self.point}"


CLASSES = (VOLUMINA_OT_analyze_parameter, VOLUMINA_OT_analyze_stability)
