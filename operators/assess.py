"""Parameter assessment in Blender (thesis chapter 5): the GPU ray caster renders the
samples from the scene camera, core/assess compares them; results become the graph
slider / stability pictures of the Assess panel and a rescaled slider that drives the real
property.

Parameters: 'step_size' (voxels), 'opacity_scale', 'outline' (T, mm), 'tf_x:N' and
'tf_opacity:N' (control point N of the study's 1D function), 'threshold:N' (threshold N
of its tree), 'lens_radius' (the tree's threshold on distance).
"""
from __future__ import annotations

import json

import bpy
import numpy as np

from ..core import raycast as R
from ..core.assess import analysis, draw, slider
from ..core.assess.parameters import move_point, set_threshold
from ..core.assess.parameters import thresholds as _thresholds
from ..core.errors import ParameterError, VoluminaError

SIMPLE = {"step_size": (0.25, 4.0), "opacity_scale": (0.05, 4.0), "outline": (0.5, 10.0)}
PARAM_ITEMS = [("step_size", "Step size", "Ray-casting step (voxels)"),
               ("opacity_scale", "Opacity scale", "The study's opacity scale"),
               ("outline", "Outline thickness", "Outline thickness T (mm)"),
               ("tf_x", "Control point position", "A transfer-function control point's data value"),
               ("tf_opacity", "Control point opacity", "A transfer-function control point's opacity"),
               ("threshold", "Threshold", "The threshold of a thresholded transfer function"),
               ("lens_radius", "Lens radius", "The radius of the segmentation lens (mm)")]


def lens_threshold_index(tree) -> int:
    for i, n in enumerate(_thresholds(tree)):
        if n["field"] == "distance":
            return i
    raise ParameterError("the study's transfer function has no lens (a threshold on distance)")


class Target:
    """What one analysis renders: the caster, camera, base settings and the parameter."""

    def __init__(self, context, obj, param: str, point: int = 0, size: int = 128):
        from .study_read import study_grids, study_volume
        from .render import frame_study
        from .volumina_render import _background, classification_of, study_camera
        from ..shaders.gpu_raycast import GPURayCaster, View
        self.View = View
        if param not in {k for k, *_ in PARAM_ITEMS}:
            raise ParameterError(f"'{param}' is not a parameter Volumina can assess; choose "
                                 f"{', '.join(k for k, *_ in PARAM_ITEMS)}")
        scene = context.scene
        if scene.camera is None:
            context.view_layer.update()
            frame_study(scene, obj)
        context.view_layer.update()
        grids = study_grids(obj)
        volume = study_volume(obj, grids)
        self.tf, self.tree, fields, pre = classification_of(obj, volume, grids)
        if param in ("tf_x", "tf_opacity") and self.tf is None:
            raise ParameterError("control points belong to 1D transfer functions; this study uses a tree")
        if param in ("threshold", "lens_radius") and self.tree is None:
            raise ParameterError("thresholds belong to transfer-function trees; this study uses a 1D preset")
        s = scene.volumina_render
        self.outline = R.Outline(s.outline_thickness, s.outline_mode.lower()) if (s.use_outline or param == "outline") else None
        self.caster = GPURayCaster(volume, tf=self.tf, tree=self.tree, fields=fields,
                                   model="shaded" if s.shaded else "emission-absorption", outline=self.outline,
                                   preclassified=pre)
        self.camera = study_camera(scene, obj)
        self.size = int(size)
        self.base = dict(step_voxels=s.step_voxels, opacity_scale=obj.volumina.opacity_scale,
                         background=_background(scene))
        self.param, self.point = param, int(point)
        self.obj = obj
        if param in ("tf_x", "tf_opacity"):
            move_point(self.tf, self.point)                # checks the index
        if param == "threshold":
            set_threshold(self.tree, self.point, 0.0)
        if param == "lens_radius":
            self.point = lens_threshold_index(self.tree)

    def domain(self):
        if self.param in SIMPLE:
            return SIMPLE[self.param]
        if self.param == "tf_x":
            xs = [p[0] for p in self.tf.opacity_points]
            return (min(xs), max(xs))
        if self.param == "tf_opacity":
            return (0.0, 1.0)
        if self.param == "lens_radius":
            return (1.0, 150.0)
        ranges = json.loads(self.obj.get("volumina_fields", "{}"))
        th = _thresholds(self.tree)[self.point]
        lo, hi = ranges.get(th["field"], (self.obj.volumina.value_min, self.obj.volumina.value_max))
        return (float(lo), float(hi))

    def current(self) -> float:
        if self.param == "step_size":
            return self.base["step_voxels"]
        if self.param == "opacity_scale":
            return self.base["opacity_scale"]
        if self.param == "outline":
            return self.outline.thickness_mm
        if self.param == "tf_x":
            return self.tf.opacity_points[self.point][0]
        if self.param == "tf_opacity":
            return self.tf.opacity_points[self.point][1]
        return float(_thresholds(self.tree)[self.point]["threshold"])

    def view(self, value):
        kw = dict(self.base)
        p = self.param
        if p == "step_size":
            kw["step_voxels"] = float(value)
        elif p == "opacity_scale":
            kw["opacity_scale"] = float(value)
        elif p == "outline":
            kw["outline_thickness_mm"] = float(value)
        elif p == "tf_x":
            kw["tf"] = move_point(self.tf, self.point, x=value)
        elif p == "tf_opacity":
            kw["tf"] = move_point(self.tf, self.point, opacity=value)
        else:
            kw["tree"] = set_threshold(self.tree, self.point, value)
        return self.View(self.camera, **kw)

    def render_values(self, values):
        return self.caster.render_batch([self.view(v) for v in values], self.size, self.size)

    def render_tfs(self, tfs):
        return self.caster.render_batch([self.View(self.camera, tf=t, **self.base) for t in tfs],
                                        self.size, self.size)


def set_parameter(context, obj, param, point, value) -> bool:
    """Write an analysed parameter's value back to Blender (what the rescaled slider does).
    Control points of the 1D presets are not editable properties: for those the slider only
    shows the value to move the point to (returns False)."""
    scene = context.scene
    if param == "step_size":
        scene.volumina_render.step_voxels = float(value)
    elif param == "opacity_scale":
        obj.volumina.opacity_scale = float(value)
    elif param == "outline":
        scene.volumina_render.outline_thickness = float(value)
    elif param in ("threshold", "lens_radius"):
        mat = obj.data.materials[0]
        names = [str(k) for k in mat.get("volumina_tunables", []) if str(k).startswith("Threshold")]
        if not 0 <= point < len(names):
            raise VoluminaError(f"the material has no threshold {point}; rebuild its transfer function")
        mat.node_tree.nodes[names[point]].inputs[1].default_value = float(value)
    else:
        return False
    return True


def current_map(settings, result: analysis.SliderAnalysis) -> slider.SliderMap:
    lo, hi = float(result.values[0]), float(result.values[-1])
    if settings.scaling == "AUTOMATIC":
        return result.rescaled
    if settings.scaling == "CLAMPED":
        return slider.clamped(lo, hi, max(lo, settings.clamp_low), min(hi, settings.clamp_high))
    return slider.linear(lo, hi)


def analysis_picture(result: analysis.SliderAnalysis, rescaled: bool, current=None, width=256, height=48):
    m = result.rescaled if rescaled else slider.linear(result.values[0], result.values[-1])
    return draw.graph_slider(result.values, result.profile, m, width, height, cursor=current)


def analysis_key(scene) -> str:
    """What an analysis depends on: the study (its grids, transfer function, opacity), the
    camera and the render settings. A stored result whose key differs is stale."""
    from .study_object import active_study
    obj = active_study(bpy.context)
    cam = scene.camera
    parts = [obj.name if obj else "", obj.data.filepath if obj else "", obj.volumina.preset if obj else "",
             str(obj.get("volumina_tree", "")) if obj else "",
             str(np.round(np.array(cam.matrix_world), 6).tolist()) if cam else "",
             f"{cam.data.type}:{cam.data.angle:.6f}:{cam.data.ortho_scale:.6f}" if cam else "",
             str(scene.volumina_render.shaded), str(scene.volumina_render.use_outline)]
    import hashlib
    return hashlib.sha1("|".join(parts).encode()).hexdigest()


def store_result(scene, param, point, result: analysis.SliderAnalysis) -> None:
    scene["volumina_assess"] = json.dumps({
        "param": param, "point": point, "values": result.values.tolist(),
        "profile": result.profile.tolist(), "positions": result.rescaled.positions.tolist(),
        "knots": result.rescaled.values.tolist(), "metric": result.metric, "key": analysis_key(scene)})


def stored_result(scene):
    """The last graph-slider analysis, or None when there is none or the study, camera or
    transfer function changed since (a stale result is dropped)."""
    raw = scene.get("volumina_assess")
    if not raw:
        return None
    d = json.loads(raw)
    if d.get("key") != analysis_key(scene):
        del scene["volumina_assess"]
        return None
    res = analysis.SliderAnalysis(np.array(d["values"]), np.array(d["profile"]),
                                  slider.SliderMap(np.array(d["positions"]), np.array(d["knots"])), d["metric"])
    return d["param"], d["point"], res


_previews = None


def preview_icon(name: str, image: np.ndarray) -> int:
    """A generated picture as a preview icon id for ``layout.template_icon``."""
    global _previews
    import bpy.utils.previews
    if _previews is None:
        _previews = bpy.utils.previews.new()
    pv = _previews.get(name) or _previews.new(name)
    h, w = image.shape[:2]
    pv.image_size = (w, h)
    pv.image_pixels_float.foreach_set(np.ascontiguousarray(image[::-1], np.float32).ravel())
    return pv.icon_id


def free_previews():
    global _previews
    if _previews is not None:
        import bpy.utils.previews
        bpy.utils.previews.remove(_previews)
        _previews = None


class VOLUMINA_OT_analyze_parameter(bpy.types.Operator):
    """Render the parameter's range with the GPU ray caster and show how much the image
    changes along it (a graph slider); Esc cancels"""
    bl_idname = "volumina.analyze_parameter"
    bl_label = "Analyze"
    bl_options = {"REGISTER"}

    param: bpy.props.EnumProperty(name="Parameter", items=PARAM_ITEMS, default="step_size")
    point: bpy.props.IntProperty(name="Index", default=0, min=0,
                                 description="Control point or threshold number")
    samples: bpy.props.IntProperty(name="Samples", default=128, min=2, max=4096)
    batch: bpy.props.IntProperty(name="Batch", default=16, min=2, max=256)
    size: bpy.props.IntProperty(name="Image size", default=96, min=16, max=1024)

    def _start(self, context):
        from ..core.assess import sampler, sweep
        from .study_object import active_study
        obj = active_study(context)
        if obj is None:
            raise VoluminaError("there is no Volumina study in the scene; import one or load a sample first")
        self.target = Target(context, obj, self.param, self.point, self.size)
        self.values = sampler.line(*self.target.domain(), self.samples)
        self.steps = sweep.profile_steps(self.target.render_values, list(self.values), self.batch)
        self.obj_name = obj.name
        context.window_manager.progress_begin(0.0, 1.0)

    def _finish(self, context, changes):
        context.window_manager.progress_end()
        result = analysis.SliderAnalysis(self.values, changes, slider.automatic(self.values, changes), "delta_e")
        store_result(context.scene, self.param, self.target.point, result)
        s = context.scene.volumina_assess
        s.guard = True
        s.position = float(result.rescaled.position(self.target.current()))
        s.guard = False
        self.report({"INFO"}, f"Volumina: analysed {self.param} over {len(self.values)} samples")
        return {"FINISHED"}

    def execute(self, context):
        try:
            self._start(context)
            changes = None
            for fraction, changes in self.steps:
                context.window_manager.progress_update(fraction)
            return self._finish(context, changes)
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
        self.changes = None
        self.timer = context.window_manager.event_timer_add(0.01, window=context.window)
        context.window_manager.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        if event.type == "ESC":
            return self._stop(context, "cancelled; nothing was changed")
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        if bpy.data.objects.get(self.obj_name) is None:
            return self._stop(context, "the study was deleted during the analysis")
        try:
            fraction, self.changes = next(self.steps)
        except StopIteration:
            context.window_manager.event_timer_remove(self.timer)
            return self._finish(context, self.changes)
        except VoluminaError as err:
            return self._stop(context, str(err))
        context.window_manager.progress_update(fraction)
        return {"RUNNING_MODAL"}

    def _stop(self, context, why):
        context.window_manager.event_timer_remove(self.timer)
        context.window_manager.progress_end()
        self.report({"WARNING"}, f"Volumina: analysis {why}")
        return {"CANCELLED"}


def store_stability(scene, tf, point, st, tips) -> None:
    scene["volumina_stability"] = json.dumps({
        "tf": tf.to_dict(), "point": point, "grid": st.grid.tolist(), "change": st.change.tolist(),
        "tips": None if tips is None else np.asarray(tips).tolist(), "key": analysis_key(scene)})


def stored_stability(scene):
    raw = scene.get("volumina_stability")
    if not raw:
        return None
    d = json.loads(raw)
    if d.get("key") != analysis_key(scene):
        del scene["volumina_stability"]
        return None
    from ..core.transfer import TransferFunction1D
    return TransferFunction1D.from_dict(d["tf"]), d["point"], np.array(d["change"]), \
        (None if d["tips"] is None else np.array(d["tips"]))


def stability_picture(stored, width=256, height=160):
    tf, point, change, tips = stored
    xs = [p[0] for p in tf.opacity_points]
    return draw.tf_editor(tf, (min(xs), max(xs)), width, height, stability=change, point=point,
                          arrows=tips, shape=tips)


class VOLUMINA_OT_analyze_stability(bpy.types.Operator):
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

    def execute(self, context):
        from .study_object import active_study
        wm = context.window_manager
        wm.progress_begin(0.0, 1.0)
        try:
            obj = active_study(context)
            if obj is None:
                raise VoluminaError("there is no Volumina study in the scene; import one or load a sample first")
            target = Target(context, obj, "tf_x", self.point, self.size)
            tf = target.tf
            xs = [p[0] for p in tf.opacity_points]
            st = analysis.stability_map(target.render_tfs, tf, self.point, (min(xs), max(xs)), self.grid,
                                        self.grid, k=self.batch, progress=lambda f: wm.progress_update(0.8 * f))
            tips = None
            if self.arrows:
                tips, _ = analysis.arrows(target.render_tfs, tf, self.point, ((max(xs) - min(xs)) * 0.08, 0.15),
                                          self.arrows, k=min(self.batch, self.arrows + 1))
            store_stability(context.scene, tf, self.point, st, tips)
        except VoluminaError as err:
            self.report({"ERROR"}, f"Volumina: {err}")
            return {"CANCELLED"}
        finally:
            wm.progress_end()
        return {"FINISHED"}


CLASSES = (VOLUMINA_OT_analyze_parameter, VOLUMINA_OT_analyze_stability)
