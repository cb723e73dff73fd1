"""Parameter assessment in Blender (thesis chapter 5): the GPU ray caster renders samples of a
parameter from the scene camera, core/assess compares them; the results become the graph
slider and stability pictures of the Analysis panel and a rescaled slider that drives the
real property. The operators and the command line run the same jobs.

Parameters (core/assess/parameters.ASSESSABLE): 'step_size' (voxels), 'opacity_scale',
'outline' (T, mm), 'tf_x' and 'tf_opacity' (control point ``point`` of the study's 1D
function), 'threshold' and 'weight' (tunable ``point`` of its tree, numbered by
core/transfer_tree.py), 'lens_radius' (the tree's threshold on distance).

Results are kept for the session, per scene, with the pictures in the preview collection;
a result whose study, camera or settings changed since is dropped (:func:`drop_stale`,
run from a depsgraph handler), never while a panel draws.
"""
from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np

from ..core import transfer_tree as tt
from ..core.assess import analysis, draw, sampler, slider, sweep
from ..core.assess.parameters import ASSESSABLE, move_point
from ..core.errors import ParameterError, VoluminaError
from ..shaders.gpu_raycast import View
from . import previews
from .framing import frame_study
from .study import Study, active_study
from .volumina_engines import caster_setup, gpu_caster

SLIDER_PREVIEW, STABILITY_PREVIEW = "graph_slider", "stability"
TREE_PARAMS = {"threshold": "threshold", "lens_radius": "threshold", "weight": "weight"}


def lens_threshold_index(tree) -> int:
    for t in tt.tunables(tree, "threshold"):
        if t.field == "distance":
            return t.number
    raise ParameterError("the study's transfer function has no lens (a threshold on distance)")


class Target:
    """What one analysis renders: the caster, camera, base settings and the parameter."""

    def __init__(self, context, study: Study, param: str, point: int = 0, size: int = 128):
        ASSESSABLE[param]                              # an unknown name lists the choices
        scene = context.scene
        if scene.camera is None:
            context.view_layer.update()
            frame_study(scene, study.obj)
        context.view_layer.update()
        setup = caster_setup(scene, study, outline_always=param == "outline")
        cls = setup.classification
        self.tf, self.tree = cls.tf, cls.tree
        if param in ("tf_x", "tf_opacity") and self.tf is None:
            raise ParameterError("control points belong to 1D transfer functions; this study uses a tree")
        if param in TREE_PARAMS and self.tree is None:
            raise ParameterError(f"{ASSESSABLE[param].label.lower()}s belong to transfer-function trees; "
                                 "this study uses a 1D preset")
        self.outline = setup.outline
        self.caster = gpu_caster(setup)
        self.camera = setup.camera
        self.size = int(size)
        self.base = dict(step_voxels=setup.step_voxels, opacity_scale=setup.opacity_scale,
                         background=setup.background)
        self.param, self.point = param, int(point)
        self.study = study
        self.field_ranges = study.ranges()
        if param in ("tf_x", "tf_opacity"):
            move_point(self.tf, self.point)                # checks the index
        if param == "lens_radius":
            self.point = lens_threshold_index(self.tree)
        if param in TREE_PARAMS:
            tt.set_tunable(self.tree, TREE_PARAMS[param], self.point, self.current())   # checks the number

    @property
    def kind(self) -> str | None:
        return TREE_PARAMS.get(self.param)

    def domain(self):
        fixed = ASSESSABLE.value(self.param)
        if fixed is not None:
            return fixed
        if self.param == "tf_x":
            xs = [p[0] for p in self.tf.opacity_points]
            return (min(xs), max(xs))
        th = tt.tunables(self.tree, "threshold")[self.point]
        lo, hi = self.field_ranges.get(th.field, self.study.domain)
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
        return float(tt.tunables(self.tree, self.kind)[self.point].value)

    def view(self, value) -> View:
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
            kw["tree"] = tt.set_tunable(self.tree, self.kind, self.point, float(value))
        return View(self.camera, **kw)

    def render_values(self, values):
        return self.caster.render_batch([self.view(v) for v in values], self.size, self.size)

    def render_tfs(self, tfs):
        return self.caster.render_batch([View(self.camera, tf=t, **self.base) for t in tfs], self.size, self.size)


def set_parameter(context, study: Study, param: str, point: int, value: float) -> bool:
    """Write an analysed parameter's value back to Blender (what the rescaled slider does).
    Control points of the 1D presets are not editable properties: for those the slider only
    shows the value to move the point to (returns False)."""
    scene = context.scene
    if param == "step_size":
        scene.volumina_render.step_voxels = float(value)
    elif param == "opacity_scale":
        study.settings.opacity_scale = float(value)
    elif param == "outline":
        scene.volumina_render.outline_thickness = float(value)
    elif param in TREE_PARAMS:
        label = tt.Tunable(TREE_PARAMS[param], point, (), 0, 0.0).label
        mat = study.material
        if mat is None or label not in mat.node_tree.nodes:
            raise VoluminaError(f"the material has no {label.lower()}; rebuild its transfer function")
        mat.node_tree.nodes[label].inputs[1].default_value = float(value)
    else:
        return False
    return True


# --- results kept for the panel ---------------------------------------------------------------

@dataclass
class SliderResult:
    param: str
    point: int
    analysis: analysis.SliderAnalysis
    key: str
    value: float = 0.0          # the parameter value under the slider's cursor


@dataclass
class StabilityResult:
    tf: object
    point: int
    change: np.ndarray
    tips: np.ndarray | None
    key: str


_results: dict = {}       # scene name -> {"slider": SliderResult, "stability": StabilityResult}


def analysis_key(context) -> str:
    """What an analysis depends on: the study (its grids, transfer function, opacity), the
    camera and the render settings. A stored result whose key differs is stale."""
    scene = context.scene
    obj = active_study(context)
    cam = scene.camera
    parts = [obj.name if obj else "", obj.data.filepath if obj else "", obj.volumina.preset if obj else "",
             str(obj.get("volumina_tree", "")) if obj else "",
             str(np.round(np.array(cam.matrix_world), 6).tolist()) if cam else "",
             f"{cam.data.type}:{cam.data.angle:.6f}:{cam.data.ortho_scale:.6f}" if cam else "",
             scene.volumina_render.look, str(scene.volumina_render.use_outline)]
    return hashlib.sha1("|".join(parts).encode()).hexdigest()


def slider_result(scene) -> SliderResult | None:
    return _results.get(scene.name, {}).get("slider")


def stability_result(scene) -> StabilityResult | None:
    return _results.get(scene.name, {}).get("stability")


def drop_stale(context) -> None:
    """Forget results whose study, camera or settings changed (a depsgraph handler)."""
    kept = _results.get(context.scene.name)
    if not kept:
        return
    key = analysis_key(context)
    for name, preview in (("slider", SLIDER_PREVIEW), ("stability", STABILITY_PREVIEW)):
        if name in kept and kept[name].key != key:
            del kept[name]
            previews.drop(preview)


def clear_results() -> None:
    _results.clear()


def current_map(settings, result: analysis.SliderAnalysis) -> slider.SliderMap:
    """The slider's mapping: automatic rescaling, a clamped sub-range or linear."""
    lo, hi = float(result.values[0]), float(result.values[-1])
    if settings.scaling == "AUTOMATIC":
        return result.rescaled
    if settings.scaling == "CLAMPED":
        return slider.clamped(lo, hi, max(lo, settings.clamp_low), min(hi, settings.clamp_high),
                              settings.clamp_share)
    return slider.linear(lo, hi)


def analysis_picture(result: analysis.SliderAnalysis, rescaled: bool, current=None, width=256, height=48):
    m = result.rescaled if rescaled else slider.linear(result.values[0], result.values[-1])
    return draw.graph_slider(result.values, result.profile, m, width, height, cursor=current)


def _refresh_slider_picture(scene) -> None:
    res = slider_result(scene)
    if res is None:
        return
    s = scene.volumina_assess
    try:
        res.value = float(current_map(s, res.analysis).value(s.position))
    except VoluminaError:
        res.value = float("nan")
    previews.set_picture(SLIDER_PREVIEW, analysis_picture(res.analysis, s.scaling == "AUTOMATIC",
                                                          None if np.isnan(res.value) else res.value))


def store_slider(context, param, point, result: analysis.SliderAnalysis, current: float) -> SliderResult:
    """Keep an analysis for the panel, put the slider's cursor on the current value."""
    scene = context.scene
    res = SliderResult(param, point, result, analysis_key(context))
    _results.setdefault(scene.name, {})["slider"] = res
    s = scene.volumina_assess
    s.guard = True
    try:
        s.position = float(result.rescaled.position(current))
        s.scaling = "AUTOMATIC"
    finally:
        s.guard = False
    _refresh_slider_picture(scene)
    return res


def slider_moved(context) -> None:
    """The panel's slider (or its scaling) moved: set the parameter, redraw the picture."""
    scene = context.scene
    res = slider_result(scene)
    study = Study.active(context)
    if res is None or study is None or scene.volumina_assess.guard:
        return
    _refresh_slider_picture(scene)
    if np.isfinite(res.value):
        set_parameter(context, study, res.param, res.point, res.value)
        res.key = analysis_key(context)        # our own change does not make it stale


def scaling_changed(context) -> None:
    """The slider's scaling changed: the parameter keeps its value, the cursor moves."""
    scene = context.scene
    res = slider_result(scene)
    if res is None:
        return
    s = scene.volumina_assess
    if np.isfinite(res.value):
        s.guard = True
        try:
            s.position = float(np.clip(current_map(s, res.analysis).position(res.value), 0.0, 1.0))
        except VoluminaError:
            pass        # clamps that exclude the value: the cursor stays
        finally:
            s.guard = False
    _refresh_slider_picture(scene)


def stability_picture(res: StabilityResult, width=256, height=160):
    xs = [p[0] for p in res.tf.opacity_points]
    return draw.tf_editor(res.tf, (min(xs), max(xs)), width, height, stability=res.change, point=res.point,
                          arrows=res.tips, shape=res.tips)


# --- the jobs ------------------------------------------------------------------------------------

class SliderJob:
    """A graph-slider analysis (thesis 5.5.1): ``steps()`` yields the fraction done after
    each batch (a modal operator steps it between events); ``run()`` does it all."""

    def __init__(self, context, study: Study, param: str, point: int = 0, samples: int = 128, batch: int = 16,
                 size: int = 96, metric: str = "delta_e", sub=None):
        self.context, self.metric = context, metric
        self.target = Target(context, study, param, point, size)
        self.values = sampler.line(*self.target.domain(), samples, sub)
        self._steps = sweep.profile_steps(self.target.render_values, list(self.values), batch, metric)
        self.result = None

    def steps(self):
        changes = None
        for fraction, changes_so_far in self._steps:
            changes = changes_so_far
            yield fraction
        self.result = analysis.SliderAnalysis(self.values, changes, slider.automatic(self.values, changes),
                                              self.metric)

    def run(self, progress=None) -> analysis.SliderAnalysis:
        for fraction in self.steps():
            if progress is not None:
                progress(fraction)
        return self.result

    def store(self) -> SliderResult:
        t = self.target
        return store_slider(self.context, t.param, t.point, self.result, t.current())


def stability(context, study: Study, point: int = 1, grid=(12, 12), arrows: int = 12, size: int = 64,
              batch: int = 16, metric: str = "delta_e", sub_x=None, sub_y=None, radius=None, progress=None):
    """A 1D control point's stability map, arrows and shape (thesis 5.5.3). Returns
    (target, StabilityAnalysis, tips or None, arrow changes) and keeps the result for the
    panel."""
    target = Target(context, study, "tf_x", point, size)
    tf = target.tf
    xs = [p[0] for p in tf.opacity_points]
    x_dom = (min(xs), max(xs))
    st = analysis.stability_map(target.render_tfs, tf, point, x_dom, grid[0], grid[1], sub_x, sub_y, batch,
                                metric, progress=progress)
    tips, changes = None, np.zeros(0)
    if arrows:
        radius = radius or ((x_dom[1] - x_dom[0]) * 0.08, 0.15)
        tips, changes = analysis.arrows(target.render_tfs, tf, point, radius, arrows, min(batch, arrows + 1),
                                        metric)
    res = StabilityResult(tf, point, st.change, tips, analysis_key(context))
    _results.setdefault(context.scene.name, {})["stability"] = res
    previews.set_picture(STABILITY_PREVIEW, stability_picture(res))
    return target, st, tips, changes
