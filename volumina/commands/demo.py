"""``volumina demo``: the sample CT head with two presets in Cycles, EEVEE and Volumina's GPU
ray caster, a gallery of outlines, post-processing and slices, the cinematic look, a figure,
a turntable, the cardiac phantom's figure and the assessment's graph sliders and stability
map, all into one folder."""
from __future__ import annotations

import argparse
import os
import time

import bpy
import numpy as np

from ..core.assess import draw, slider
from ..core.errors import VoluminaError
from ..core.io.png import read_png, write_png
from ..core.resample import DOWNSAMPLE_FILTERS
from ..services import assessment
from ..services.figure_board import PanelAxes, render_board
from ..services.ingest import MIN_BUDGET
from ..services.render import render_turntable
from ..services.study import Study
from ..services.study_figure import StudyFigureOptions, study_figure, value_axis
from .cardiac_figure import add_arguments as add_cardiac_figure_arguments
from .cardiac_figure import run as run_cardiac_figure
from .common import Outcome, Parser, add_render_args, apply_render_settings, load, render_image, whole

HELP = ("render the sample CT head with two presets in Cycles, EEVEE and Volumina's GPU ray caster, and a gallery "
        "of outlines, post-processing and slices")
DEMO_PRESETS = ("ct-bone", "ct-skin-bone")
DEMO_ENGINES = ("cycles", "eevee", "volumina-gpu")
GALLERY = (("ray-cast", {}), ("outlines", {"outline": 2.0}), ("post-processed", {"post": ["highpass:m=1"]}),
           ("12-slices", {"slices": 12}))


def add_arguments(p):
    p.add_argument("--out", default="out/demo", help="output folder (default out/demo)")
    p.add_argument("--phantom-size", type=whole(8, 512), default=128)
    p.add_argument("--max-voxels", type=whole(MIN_BUDGET, 4096 ** 3), default=None)
    p.add_argument("--filter", default="tent", choices=DOWNSAMPLE_FILTERS.names())
    add_render_args(p, 256, 0)


def run(args) -> Outcome:
    args.sample, args.input = "ct-head", None
    # the demo's own folder of pictures, made as a frames folder is (commands make no other)
    try:
        os.makedirs(os.path.abspath(args.out), exist_ok=True)
    except OSError as err:
        raise VoluminaError(f"cannot make the demo's folder '{args.out}': {err.strerror}") from err
    study = load(args, DEMO_PRESETS[0])
    print(f"volumina: demo study is the {study.sample or 'sample'}", flush=True)
    paths = []
    for preset in DEMO_PRESETS:
        study.settings.preset = preset
        for engine in DEMO_ENGINES:
            paths.append(render_image(engine, os.path.join(args.out, f"{preset}_{engine}.png"), args))
    study.settings.preset = DEMO_PRESETS[0]
    paths += _gallery(args)
    paths += _demo_pictures(args, study)
    paths.append(_demo_cardiac(args))
    paths += _demo_assess(args, study)
    paths += _demo_cells(args)
    for p in paths:
        print(p)
    return Outcome(paths)


def _gallery(args):
    """The GPU ray caster's image next to outlines, post-processing and a slice stack with
    few slices (thesis Fig. 2.8, 3.17, 3.19), side by side in one PNG; its path, then the
    panels' (kept: each is a picture of its own)."""
    images, panels = [], []
    for name, overrides in GALLERY:
        a = argparse.Namespace(**{**vars(args), **overrides})
        panels.append(render_image("volumina-gpu", os.path.join(args.out, f"gallery_{name}.png"), a))
        images.append(read_png(panels[-1]))
    out = os.path.join(args.out, "gallery.png")
    write_png(out, np.concatenate(images, axis=1))
    apply_render_settings(args)    # the scene's settings back to the command's own
    return [os.path.abspath(out)] + [os.path.abspath(p) for p in panels]


def _demo_pictures(args, study: Study) -> list[str]:
    """For teaching: the cinematic look in Cycles (ivory bone, lit by the rig), a labelled
    figure board of three views, and a turntable."""
    size = args.size
    study.settings.preset = "ct-bone-ivory"
    look = argparse.Namespace(**{**vars(args), "look": "cinematic", "unshaded": False,
                                 "background": (0.02, 0.02, 0.025)})
    paths = [render_image("cycles", os.path.join(args.out, "cinematic_cycles.png"), look)]
    apply_render_settings(args)
    fig = study_figure(bpy.context, os.path.join(args.out, "figure.png"), StudyFigureOptions(
        engine="cycles", size=max(96, size * 3 // 4), dpi=300, look="cinematic", title="CT head: bone",
        caption=None), study)
    paths.append(fig.path)
    t = time.time()
    paths.append(render_turntable(bpy.context, os.path.join(args.out, "turntable.mp4"), 36, "volumina-gpu",
                                  size, study=study))
    print(f"volumina: turntable of 36 frames in {time.time() - t:.1f} s -> {paths[-1]}", flush=True)
    study.settings.preset = DEMO_PRESETS[0]
    return paths


def _demo_assess(args, study: Study):
    """Thesis chapter 5 on the CT head: graph sliders for the step size and for an opacity
    control point, plain and automatically rescaled, and a control point's stability map
    with arrows and shape, as labelled figures."""
    bpy.context.view_layer.objects.active = study.obj
    out = []
    for param, point, title, axis in (("step_size", 0, "Step size", "step size, 0.25 to 4 voxels"),
                                      ("tf_opacity", 2, "Opacity of control point 2", "opacity, 0 to 1")):
        job = assessment.SliderJob(bpy.context, study, param, point, samples=64, batch=16, size=96)
        res = job.run()
        current = job.target.current()
        plain = draw.graph_slider(res.values, res.profile, slider.linear(res.values[0], res.values[-1]),
                                  420, 70, cursor=current)
        auto = draw.graph_slider(res.values, res.profile, res.rescaled, 420, 70, cursor=current)
        out.append(render_board([(plain, f"{title}: plain graph slider", axis + " (white: current)", ""),
                                 (auto, f"{title}: rescaled automatically", "equal moves, equal change "
                                  "(red: sub-region bounds)", "")],
                                os.path.join(args.out, f"assess_{param}.png")))
    target, st, tips, _ = assessment.stability(bpy.context, study, 2, (12, 12), 12, 80, 16)
    tf = target.tf
    xs = [p[0] for p in tf.opacity_points]
    x0, y0 = tf.opacity_points[2]
    full = draw.tf_editor(tf, (min(xs), max(xs)), 420, 260, stability=st.change, point=2)
    near = draw.tf_editor(tf, (min(xs), max(xs)), 420, 260, point=2, arrows=tips, shape=tips)
    span = ((min(xs), max(xs)), (0.0, 1.0))           # what the editor's width and height show
    axis = value_axis(study)
    out.append(render_board([(full, f"Stability of control point 2 ({x0:.0f} HU, {y0:.2f})", axis, "opacity",
                              PanelAxes(*span, scale=(draw.stability_colors, "least change", "most change"))),
                             (near, "Arrows and shape: change for moves around it",
                              f"{axis}; a longer arrow: more change that way", "opacity", PanelAxes(*span))],
                            os.path.join(args.out, "assess_stability.png")))
    return out


def _demo_cells(args) -> list[str]:
    """The two-channel cells sample (nuclei and membranes, each in its own color) in Cycles
    and the GPU engine, in a scene of its own."""
    scene = bpy.data.scenes.new("Volumina cells demo")
    window_scene = bpy.context.window.scene if bpy.context.window else None
    cells = argparse.Namespace(**{**vars(args), "sample": "cells", "input": None, "phantom_size": 96})
    paths = []
    with bpy.context.temp_override(scene=scene):
        load(cells, None)
        for engine in ("cycles", "volumina-gpu"):
            paths.append(render_image(engine, os.path.join(args.out, f"cells_{engine}.png"), cells))
    if window_scene is not None:
        bpy.context.window.scene = window_scene
    return paths


def _demo_cardiac(args):
    """The phantom's thickening figure, in a scene of its own (the study stays as it was).
    Its arguments go through cardiac-figure's own parser, so it gets that command's defaults."""
    scene = bpy.data.scenes.new("Volumina cardiac demo")
    window_scene = bpy.context.window.scene if bpy.context.window else None
    with bpy.context.temp_override(scene=scene):
        parser = Parser(prog="volumina cardiac-figure")
        add_cardiac_figure_arguments(parser)
        fig = parser.parse_args(["--phantom", "--size", str(max(args.size * 5, 1200)),
                                 "--out", os.path.join(args.out, "cardiac_phantom.png")])
        path = run_cardiac_figure(fig).paths[0]
    if window_scene is not None:
        bpy.context.window.scene = window_scene
    return path
