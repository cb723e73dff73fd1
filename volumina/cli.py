"""Volumina's command line, the same in plain Python (bpy module) and in Blender:

    python tools/cli.py render --sample ct-head --preset ct-bone --engine cycles --out head.png
    blender -b -c volumina render --input study.nii.gz --engine eevee --out study.png

Each command turns its arguments into the same service calls the UI's operators make
(services/), so the two cannot disagree. Choices come from core's vocabularies. Exit
codes: 0 done, 2 bad input (one line on stderr says why), 1 an unexpected failure.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import signal
import sys
import time
import traceback
import warnings
from dataclasses import dataclass

import bpy
import numpy as np

from .core import transfer_tree as tt
from .core.anatomy import DEFAULT_VIEWS, VIEWS
from .core.assess import draw, slider
from .core.assess.compare import METRICS
from .core.assess.parameters import ASSESSABLE
from .core.cardiac.colormap import DEFAULT_RANGE, MAPPINGS, RANGES
from .core.cardiac.io_masks import CONVENTIONS
from .core.cardiac.parameters import PARAMETERS
from .core.cardiac.report import format_table
from .core.cardiac.report import report as cardiac_report
from .core.cast_settings import OUTLINE_MODES
from .core.derived import DISTANCE_KINDS, GRADIENT_METHODS
from .core.engines import ENGINES
from .core.enhance import parse_post
from .core.errors import VoluminaError, as_user_error
from .core.io.atomic import write_atomically
from .core.io.labels import SEGMENTATION_FORMATS
from .core.io.mesh import read_mesh
from .core.io.png import read_png, write_png
from .core.io.read import FORMATS
from .core.io.samples import SAMPLES
from .core.labels import LABELS_PRESET
from .core.resample import DOWNSAMPLE_FILTERS
from .core.transfer import PRESETS
from .services import assessment, classification
from .services.cardiac import CardiacSource, study_parameters
from .services.cardiac_figure import FigureOptions, cardiac_figure
from .services.figure_board import PanelAxes, render_board
from .services.framing import frame_study
from .services.ingest import MIN_BUDGET, ImportOptions, import_study, load_sample
from .services.render import MAX_SIZE, MIN_SIZE, TURNTABLE_FPS, check_output, check_size, render_study, render_turntable
from .services.study import Study
from .services.study_figure import StudyFigureOptions, study_figure, value_axis
from .services.video import MAX_FRAMES, frame_files, frames_to_video
from .services.volumina_engines import set_post
from .shaders.looks import LOOKS
from .shaders.render_presets import QUALITY

DEMO_PRESETS = ("ct-bone", "ct-skin-bone")
DEMO_ENGINES = ("cycles", "eevee", "volumina-gpu")


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, like every other bad input
        if " " in self.prog:       # a subcommand's: say which
            message = f"{self.prog}: {message}"
        elif "invalid choice" in message and os.environ.get("VOLUMINA_SH_JOBS"):   # run as ./volumina.sh JOB
            message += f"; ./volumina.sh also runs {os.environ['VOLUMINA_SH_JOBS']}"
        raise VoluminaError(f"{message} (see --help)")


def _add_study_args(p):
    src = p.add_mutually_exclusive_group()
    src.add_argument("--input", metavar="PATH", help="study: a file or folder of " + ", ".join(
                     t.label for t in FORMATS.values()) + " (raw with --raw-shape; the README's formats table)")
    src.add_argument("--sample", choices=SAMPLES.names(),
                     help="built-in sample (ct-head falls back to the phantom when not installed)")
    p.add_argument("--series", metavar="UID", help="DICOM SeriesInstanceUID when a folder holds several")
    p.add_argument("--raw-shape", nargs=3, type=_whole(1, 1 << 20), metavar=("Z", "Y", "X"))
    p.add_argument("--raw-dtype", default="int16")
    p.add_argument("--spacing", nargs=3, type=SPACING, metavar=("Z", "Y", "X"),
                   help="voxel spacing in mm (image stacks and TIFF, replacing what their files say; raw and .npy "
                   "files)")
    p.add_argument("--max-voxels", type=_whole(MIN_BUDGET, 4096 ** 3), default=None,
                   help="downsample larger studies to this many voxels (default: the engine's own: Cycles and "
                   "EEVEE by this computer's memory, the GPU engine by its 3D texture)")
    p.add_argument("--filter", default="tent", choices=DOWNSAMPLE_FILTERS.names(),
                   help="reconstruction filter for downsampling")
    p.add_argument("--labels", metavar="PATH", help="a segmentation made on the study, placed by its own geometry, "
                   "up to 65535 structures (fields 'label:<name>' or 'label:<number>' in --tf trees; --preset labels): "
                   "a " + ", ".join(t.label for t in SEGMENTATION_FORMATS.values()))
    p.add_argument("--label-names", metavar="PATH", help="the segmentation's names/colors table (atlas.nii.txt, .lut, "
                   ".ctbl, *LUT.txt, ITK-SNAP labels, JSON {\"1\": \"spleen\"}, id,name CSV), when it is not beside "
                   "it with its name and the segmentation does not carry its own")
    p.add_argument("--isotropic", action="store_true",
                   help="resample onto cubic voxels of the finest spacing first")
    p.add_argument("--phantom-size", type=_whole(8, 512), default=128)
    p.add_argument("--frame", type=_whole(1, 1 << 20), metavar="N",
                   help="a time series' frame to show (from 1; every engine, and the assessment's frame)")


def _add_classification_args(p):
    p.add_argument("--preset", choices=[*PRESETS.names(), LABELS_PRESET], help="transfer-function preset "
                   "(default: ct-bone for CT values in HU, else mr-default fitted to the study's percentile "
                   f"window; '{LABELS_PRESET}' colors every structure of --labels from its table)")
    p.add_argument("--tf", metavar="JSON", help="multidimensional transfer function (a "
                   "core/transfer_tree.py tree); its fields are computed first")
    p.add_argument("--gradient", choices=GRADIENT_METHODS.names(), default="sobel27",
                   help="gradient stencil for gradient magnitude and curvature fields")
    p.add_argument("--distance", choices=DISTANCE_KINDS.names(), default="point",
                   help="what the 'distance' field measures to")
    p.add_argument("--mesh", metavar="PATH", help="mesh for --distance mesh (STL/PLY/OBJ, world "
                   "mm LPS); signed (negative inside) when it is closed")
    p.add_argument("--point", nargs=3, type=FINITE, metavar=("X", "Y", "Z"), default=(0.0, 0.0, 0.0),
                   help="focal point / point on the plane, world mm (LPS)")
    p.add_argument("--normal", nargs=3, type=FINITE, metavar=("X", "Y", "Z"), default=(0.0, 0.0, 1.0))
    p.add_argument("--iso", type=FINITE, default=300.0, help="iso value for --distance isosurface")
    p.add_argument("--gpu-edt", action="store_true", help="exact distances to iso-surfaces and meshes "
                   "with a GPU compute shader (same results; for hardware GPUs)")


def _add_render_args(p, size, samples):
    p.add_argument("--size", type=SIZE, default=size, help=f"image width and height (default {size})")
    p.add_argument("--outline", type=_ranged(float, 1e-3, 1e3), metavar="T",
                   help="outlines of thickness T mm (Eq. 3.12)")
    p.add_argument("--outline-mode", choices=OUTLINE_MODES, default="smooth")
    p.add_argument("--post", action="append", metavar="FILTER", help="post-processing: highpass:m=0.5, "
                   "blur, sharpen or emboss (every engine; Cycles/EEVEE through the compositor)")
    p.add_argument("--step", type=_ranged(float, 0.01, 64), default=1.0,
                   help="ray-casting step in voxels (Volumina engines)")
    p.add_argument("--slices", type=_whole(1, 4096), metavar="N", help="volumina-gpu: draw N textured slices "
                   "instead of ray casting (the object-order methods of thesis 2.4.1)")
    p.add_argument("--slice-mode", choices=("axis", "view"), default="axis")
    p.add_argument("--look", choices=LOOKS.names(), default="standard", help="standard, cinematic (scattering, "
                   "a light rig, AgX), surface (an iso-surface) or unshaded (emission-absorption only), in every "
                   "engine")
    p.add_argument("--unshaded", action="store_true", help="the same as --look unshaded")
    p.add_argument("--background", type=_rgb, metavar="R,G,B", default=(0.02, 0.02, 0.025),
                   help="background color, 0-1 each, in every engine")
    p.add_argument("--transparent", action="store_true", help="a transparent background (PNG alpha)")
    p.add_argument("--samples", type=SAMPLE_COUNT, default=samples,
                   help="render samples (default: the quality preset's)")
    p.add_argument("--quality", choices=QUALITY.names(), default="preview")


def _add_cardiac_source(p):
    src = p.add_mutually_exclusive_group()
    src.add_argument("--phantom", action="store_true", help="the synthetic LV (default)")
    src.add_argument("--sunnybrook", metavar="DIR", help="a Sunnybrook case folder (dicom/, i-contours/, o-contours/)")
    src.add_argument("--contours", metavar="FILE", help="Volumina's .json/.npz contours (core/cardiac/io_volumina.py)")
    src.add_argument("--labels", metavar="FILE", help="a NIfTI label map (3D or 4D)")
    p.add_argument("--convention", choices=CONVENTIONS.names(), default="acdc",
                   help="label numbers: acdc (1 RV, 2 myocardium, 3 LV) or mnms (1 LV, 2 myocardium, 3 RV)")
    p.add_argument("--levels", type=_whole(1, 16), default=1, help="phantom stress levels")
    p.add_argument("--points", type=_whole(16, 4096), default=128, help="points per contour")
    p.add_argument("--septum-angle", type=_ranged(float, -360, 360), metavar="DEG",
                   help="where the septum lies, degrees "
                   "counter-clockwise from the image's +x as displayed (default 180: the image's left); "
                   "label maps with an RV label find it themselves")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="volumina", description="Volumina: CT/MRI volume rendering in Blender")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    r = sub.add_parser("render", help="render one study to an image")
    _add_study_args(r)
    _add_classification_args(r)
    r.add_argument("--engine", choices=ENGINES.names(), default="cycles",
                   help="cycles, eevee, volumina-gpu (GLSL ray caster) or volumina-ref (NumPy)")
    _add_render_args(r, 512, 0)
    r.add_argument("--turntable", type=_whole(2, 3600), metavar="N", help="N frames orbiting the study once about its "
                   "superior axis; --out names an .mp4 video or a folder of PNG frames")
    r.add_argument("--only-frames", type=_frame_list, metavar="LIST", help="with --turntable and a folder --out: "
                   "render just these frames (from 1, e.g. 1-10,15), the images the whole turntable has there")
    r.add_argument("--out", default="volumina.png", help="output PNG (with --turntable: OUT.mp4 or a folder)")
    fg = sub.add_parser("figure", help="a figure of a study for teaching and print: front, left and top views "
                        "at one scale with orientation letters, a scale bar, the color bar, title and caption")
    _add_study_args(fg)
    _add_classification_args(fg)
    fg.add_argument("--views", type=_views, default=DEFAULT_VIEWS, metavar="V,V,...",
                    help=f"views, from {', '.join(VIEWS)} (default {','.join(DEFAULT_VIEWS)})")
    fg.add_argument("--engine", choices=ENGINES.names(), default="cycles")
    _add_render_args(fg, 384, 0)
    fg.set_defaults(look=None, background=(1.0, 1.0, 1.0))
    fg.add_argument("--dpi", type=DPI, default=300.0, help="print resolution written into the PNG (default 300)")
    fg.add_argument("--title", help="title (default: the study's name)")
    fg.add_argument("--caption", help="caption under the figure (default: what was rendered, how); "
                    "'\\n' starts a new line")
    fg.add_argument("--no-color-bar", action="store_true")
    fg.add_argument("--no-scale-bar", action="store_true")
    fg.add_argument("--no-letters", action="store_true", help="no orientation letters")
    fg.add_argument("--out", default="figure.png", help="output PNG")
    d = sub.add_parser("demo", help="render the sample CT head with two presets in Cycles, EEVEE and "
                       "Volumina's GPU ray caster, and a gallery of outlines, post-processing and slices")
    d.add_argument("--out", default="out/demo", help="output folder (default out/demo)")
    d.add_argument("--phantom-size", type=_whole(8, 512), default=128)
    d.add_argument("--max-voxels", type=_whole(MIN_BUDGET, 4096 ** 3), default=None)
    d.add_argument("--filter", default="tent", choices=DOWNSAMPLE_FILTERS.names())
    _add_render_args(d, 256, 0)
    a = sub.add_parser("assess", help="a graph slider: how much the image changes along a parameter "
                       "(thesis 5.5.1-5.5.2), rendered with the GPU ray caster")
    _add_study_args(a)
    a.add_argument("--preset", choices=PRESETS.names(), help="(default: by the study's values)")
    a.add_argument("--param", default="step_size", choices=ASSESSABLE.names())
    a.add_argument("--point", type=WHOLE, default=1, help="control point, threshold or weight (from 0)")
    a.add_argument("--samples", type=_whole(2, 4096), default=128)
    a.add_argument("--sub", nargs=2, type=FINITE, metavar=("LO", "HI"), help="analyse this sub-range only")
    a.add_argument("--size", type=SIZE, default=128, help="render size of each sample image")
    a.add_argument("--batch", type=_whole(1, 256), default=16, help="images rendered (and held) at a time")
    a.add_argument("--metric", default="delta_e", choices=METRICS.names())
    a.add_argument("--clamp", nargs=2, type=FINITE, metavar=("C0", "C1"),
                   help="also draw the manually rescaled slider: [C0, C1] over --clamp-share of it (thesis 5.5.2)")
    a.add_argument("--clamp-share", type=_ranged(float, 0.01, 1.0, "a share of the slider"), default=1.0,
                   help="how much of the slider the clamped range takes (default 1: all of it)")
    a.add_argument("--out", default="graph.png", help="graph slider picture (plain above, rescaled below; "
                   "with --clamp, the clamped slider last)")
    a.add_argument("--json", metavar="FILE", help="write the samples, changes and rescaled slider")
    st = sub.add_parser("stability", help="a transfer-function control point's stability map, arrows "
                        "and shape (thesis 5.5.3)")
    _add_study_args(st)
    st.add_argument("--preset", choices=PRESETS.names(), help="(default: by the study's values)")
    st.add_argument("--point", type=WHOLE, default=1, help="opacity control point")
    st.add_argument("--grid", nargs=2, type=_whole(2, 256), default=(16, 16), metavar=("NX", "NY"))
    st.add_argument("--sub-x", nargs=2, type=FINITE, metavar=("LO", "HI"))
    st.add_argument("--sub-y", nargs=2, type=FINITE, metavar=("LO", "HI"))
    st.add_argument("--arrows", type=_whole(0, 360), default=12, help="radial samples for arrows and shape (0: none)")
    st.add_argument("--radius", nargs=2, type=_ranged(float, 1e-9, 1e9), default=None, metavar=("DX", "DOPACITY"))
    st.add_argument("--size", type=SIZE, default=96)
    st.add_argument("--batch", type=_whole(1, 256), default=16)
    st.add_argument("--metric", default="delta_e", choices=METRICS.names())
    st.add_argument("--out", default="stability.png")
    st.add_argument("--json", metavar="FILE")
    f = sub.add_parser("cardiac-figure", help="a color-coded left ventricle, its bull's-eye plot and "
                       "a legend from segmented short-axis MRI (or the phantom), as one image")
    _add_cardiac_source(f)
    f.add_argument("--parameter", choices=PARAMETERS.names(), help="what the colors show (default: "
                   "thickening when the study has every phase, else end-diastolic thickness)")
    f.add_argument("--mapping", choices=MAPPINGS.names(), default="linear")
    f.add_argument("--bullseye", choices=("segments", "points"), default="segments", help="the bull's-eye: one color "
                   "and its value per AHA segment (default; the report's numbers), or the values point by point")
    f.add_argument("--title", help="the study's name on the figure (default: its description; never the patient's)")
    f.add_argument("--show-patient", action="store_true", help="print the patient's name and ID on the figure")
    f.add_argument("--range", dest="color_range", default=DEFAULT_RANGE, choices=RANGES.names(),
                   help=f"color range (default {DEFAULT_RANGE}: perceptual and color-blind safe; red-blue is the "
                   "thesis's)")
    f.add_argument("--steps", type=_whole(2, 32), default=5, help="colors of the discrete mapping")
    f.add_argument("--lens", choices=PARAMETERS.names(), help="a second parameter shown inside a lens on the "
                   "bull's-eye")
    f.add_argument("--stress-bands", action="store_true", help="one sub-band per stress level (5D studies)")
    f.add_argument("--level", type=_whole(1, 16), default=1, help="stress level shown (from 1)")
    f.add_argument("--phase", type=_whole(0, 1000), default=0, help="phase shown, from 1 (default: end-diastole)")
    f.add_argument("--engine", choices=("cycles", "eevee"), default="cycles", help="cycles (the default: a figure is "
                   "unlit, and Cycles renders it in a second on a CPU) or eevee")
    f.add_argument("--size", type=_ranged(int, 64, 8192, "a whole number of pixels"), default=1200,
                   help="figure width in pixels (the height is half)")
    f.add_argument("--dpi", type=_whole(30, 2400), default=150, help="print resolution written into the PNG")
    f.add_argument("--no-aha-grid", action="store_true", help="no 17-segment lines and numbers")
    f.add_argument("--background", type=_rgb, default=(1.0, 1.0, 1.0), metavar="R,G,B",
                   help="background color, 0-1 each (default white)")
    f.add_argument("--transparent", action="store_true", help="a transparent background")
    f.add_argument("--export-mesh", metavar="FILE", help="also write the closed epicardium of the shown "
                   "phase (patient mm) as .stl, .ply or .obj (trimesh)")
    f.add_argument("--report", metavar="FILE", help="also write the report (JSON, as cardiac-report)")
    f.add_argument("--animate", metavar="OUT", help="the beating LV over the cycle instead of a still: OUT.mp4 "
                   "(a video) or a folder of PNG frames")
    f.add_argument("--only-frames", type=_frame_list, metavar="LIST", help="with --animate FOLDER: render just "
                   "these frames (from 1, e.g. 1-10,15)")
    f.add_argument("--out", default="cardiac.png")
    rp = sub.add_parser("cardiac-report", help="end-diastole and end-systole, per-slice wall thickness, AHA "
                        "segment means and notes of a cardiac study, as a table or JSON")
    _add_cardiac_source(rp)
    rp.add_argument("--json", metavar="FILE", help="write the report as JSON instead of printing a table")
    v = sub.add_parser("video", help="PNG frames (frame_0001.png, ... in a folder, as --turntable and --animate "
                       "write them) as one MP4")
    v.add_argument("--frames", required=True, metavar="FOLDER", help="the folder of frames")
    v.add_argument("--fps", type=_whole(1, 240), default=24, help="frames per second (default 24)")
    v.add_argument("--out", default="video.mp4", help="output .mp4")
    return parser


def _ranged(kind, lo, hi, what="a number"):
    """An argparse type: ``kind`` (int or float) from ``lo`` to ``hi``, refused (never
    clamped) outside, with the accepted range in the message."""
    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"'{text}' is not {what}") from None
        if not (math.isfinite(value) and lo <= value <= hi):
            raise argparse.ArgumentTypeError(f"{text} is out of range ({lo:g} to {hi:g})")
        return value
    parse.__name__ = kind.__name__
    return parse


def _whole(lo, hi):
    return _ranged(int, lo, hi, "a whole number")


WHOLE = _whole(0, 2 ** 31)
SIZE = _ranged(int, MIN_SIZE, MAX_SIZE, "a whole number of pixels")
SAMPLE_COUNT = _ranged(int, 1, 1 << 16, "a whole number of samples")   # absent: the quality preset's
SPACING = _ranged(float, 1e-3, 1e4, "a spacing in mm")
FINITE = _ranged(float, -1e9, 1e9)
DPI = _ranged(float, 30, 2400)


def _frame_list(text: str) -> tuple:
    """Frame numbers from 1 as typed: ``3``, ``1-10``, ``1-4,9,12-13``."""
    frames = set()
    for part in text.split(","):
        lo, _, hi = part.strip().partition("-")
        try:
            a, b = int(lo), int(hi or lo)
        except ValueError:
            raise argparse.ArgumentTypeError(f"'{text}' is not a frame list like 1-10,15") from None
        if not 1 <= a <= b <= MAX_FRAMES:
            raise argparse.ArgumentTypeError(f"'{part}': frames are numbered 1 to {MAX_FRAMES}, low to high")
        frames.update(range(a, b + 1))
    return tuple(sorted(frames))


def _rgb(text: str) -> tuple:
    try:
        rgb = tuple(float(v) for v in text.split(","))
    except ValueError:
        rgb = ()
    if len(rgb) != 3 or not all(0.0 <= v <= 1.0 for v in rgb):
        raise argparse.ArgumentTypeError(f"'{text}' is not R,G,B with each from 0 to 1")
    return rgb


def _views(text: str) -> tuple:
    views = tuple(v.strip() for v in text.split(",") if v.strip())
    for v in views:
        if v not in VIEWS:
            raise argparse.ArgumentTypeError(f"unknown view '{v}'; choose from {', '.join(VIEWS)}")
    if not views:
        raise argparse.ArgumentTypeError("name at least one view")
    return views


def cardiac_source(args) -> CardiacSource:
    """The cardiac source an argument set names (the phantom by default)."""
    for kind in ("sunnybrook", "contours", "labels"):
        if getattr(args, kind, None):
            return CardiacSource(kind, os.path.abspath(getattr(args, kind)), args.convention,
                                 septum_angle=args.septum_angle)
    return CardiacSource("phantom", levels=args.levels, septum_angle=args.septum_angle)


def _cardiac_figure(args) -> str:
    options = FigureOptions(
        parameter=args.parameter, mapping=args.mapping, color_range=args.color_range, steps=args.steps,
        lens=args.lens, stress_bands=args.stress_bands, level=args.level - 1,
        phase=None if args.phase == 0 else args.phase - 1, points=args.points, engine=ENGINES.value(args.engine),
        size=args.size, dpi=args.dpi, aha_grid=not args.no_aha_grid, background=tuple(args.background),
        transparent=args.transparent, export_mesh=args.export_mesh, report=args.report, animate=args.animate,
        only_frames=args.only_frames, segments=args.bullseye == "segments", title=args.title,
        show_patient=args.show_patient)
    out = check_output(args.animate, (".mp4",), folder_ok=True) if args.animate else check_output(args.out)
    for extra, ext in ((args.report, ".json"), (args.export_mesh, (".stl", ".ply", ".obj"))):
        if extra:
            check_output(extra, (ext,) if isinstance(ext, str) else ext)
    result = cardiac_figure(bpy.context, cardiac_source(args), out, options)
    args.timing = (result.frames, result.fps)
    for note in result.notes:
        print(f"volumina: note: {note}", flush=True)
    if result.mesh:
        print(f"volumina: epicardium mesh -> {result.mesh}", flush=True)
    if args.report:
        print(f"volumina: report -> {os.path.abspath(args.report)}", flush=True)
    print(f"volumina: cardiac figure -> {result.path}", flush=True)
    return result.path


def _video(args) -> str:
    frames = frame_files(os.path.abspath(args.frames))
    if not frames:
        raise VoluminaError(f"'{args.frames}' holds no frames (frame_0001.png, ...)")
    path = frames_to_video(frames, check_output(args.out, (".mp4",)), args.fps)
    print(f"volumina: video of {len(frames)} frames at {args.fps} fps -> {path}", flush=True)
    return path


def _cardiac_report(args) -> list[str]:
    if args.json:
        check_output(args.json, (".json",))
    study, params = study_parameters(cardiac_source(args), args.points)
    doc = cardiac_report(study, params)
    if args.json:
        _write_json(args.json, doc)
        print(f"volumina: cardiac report -> {os.path.abspath(args.json)}", flush=True)
        return [os.path.abspath(args.json)]
    print(format_table(doc), flush=True)
    return []


def _write_json(path, doc):
    def write(tmp):
        with open(tmp, "w") as f:
            json.dump(doc, f, indent=1)
    write_atomically(path, write, ".json.tmp")


def _assess(args) -> list[str]:
    args.out = check_output(args.out)
    if args.json:
        check_output(args.json, (".json",))
    study = _load(args, args.preset)
    t0 = time.time()
    if args.command == "assess":
        job = assessment.SliderJob(bpy.context, study, args.param, args.point, args.samples, args.batch, args.size,
                                   args.metric, args.sub)
        res = job.run()
        current = job.target.current()
        w = 512
        plain = draw.graph_slider(res.values, res.profile, slider.linear(res.values[0], res.values[-1]), w, 64,
                                  cursor=current)
        auto = draw.graph_slider(res.values, res.profile, res.rescaled, w, 64, cursor=current)
        gap = np.zeros((6, w, 4)) + (0, 0, 0, 1)
        strips = [plain, gap, auto]
        doc = {"param": args.param, "point": args.point, "metric": args.metric, "values": res.values.tolist(),
               "change": res.profile.tolist(), "rescaled_positions": res.rescaled.positions.tolist(),
               "rescaled_values": res.rescaled.values.tolist(), "seconds": time.time() - t0}
        if args.clamp:
            held = slider.clamped(float(res.values[0]), float(res.values[-1]), *args.clamp, args.clamp_share)
            strips += [gap, draw.graph_slider(res.values, res.profile, held, w, 64, cursor=current)]
            doc.update(clamped_positions=held.positions.tolist(), clamped_values=held.values.tolist())
        elif args.clamp_share != 1.0:
            raise VoluminaError("--clamp-share goes with --clamp C0 C1 (the range it gives that share)")
        write_png(args.out, np.concatenate(strips), linear=False)
        print(f"volumina: {args.param}: {len(res.values)} samples in {time.time() - t0:.1f} s -> "
              f"{os.path.abspath(args.out)}", flush=True)
    else:
        target, st, tips, changes = assessment.stability(
            bpy.context, study, args.point, tuple(args.grid), args.arrows, args.size, args.batch, args.metric,
            args.sub_x, args.sub_y, tuple(args.radius) if args.radius else None)
        tf = target.tf
        xs = [p[0] for p in tf.opacity_points]
        full = args.sub_x is None and args.sub_y is None
        pic = draw.tf_editor(tf, (min(xs), max(xs)), 512, 320, stability=st.change if full else None,
                             point=args.point, arrows=tips, shape=tips)
        write_png(args.out, pic, linear=False)
        doc = {"point": args.point, "metric": args.metric, "grid": st.grid.tolist(), "change": st.change.tolist(),
               "arrow_tips": None if tips is None else np.asarray(tips).tolist(),
               "arrow_change": np.asarray(changes).tolist(), "seconds": time.time() - t0}
        print(f"volumina: stability of point {args.point}: {args.grid[0]}x{args.grid[1]} map in "
              f"{time.time() - t0:.1f} s -> {os.path.abspath(args.out)}", flush=True)
    if args.json:
        _write_json(args.json, doc)
    return [os.path.abspath(args.out)]


def _load(args, preset) -> Study:
    options = ImportOptions(preset=preset, max_voxels=args.max_voxels, resample_filter=args.filter,
                            isotropic=getattr(args, "isotropic", False),
                            engine=getattr(args, "engine", None) or "volumina-gpu")   # (the demo: every engine)
    if getattr(args, "sample", None) or not getattr(args, "input", None):
        obj, summary = load_sample(bpy.context, getattr(args, "sample", None) or "ct-head", args.phantom_size,
                                   options)
        print(f"volumina: {summary}", flush=True)
        return _show_frame(Study(obj), getattr(args, "frame", None))
    options.series_uid = args.series
    if args.raw_shape:
        options.raw_shape, options.raw_dtype = tuple(args.raw_shape), args.raw_dtype
    if args.spacing:
        options.spacing = tuple(args.spacing)
    if args.labels:
        options.label_map = os.path.abspath(args.labels)
        options.label_names = os.path.abspath(args.label_names) if args.label_names else None
    elif args.label_names:
        raise VoluminaError("--label-names goes with --labels (the label map it names)")
    obj, summary = import_study(bpy.context, os.path.abspath(args.input), options)
    print(f"volumina: {summary}", flush=True)
    return _show_frame(Study(obj), getattr(args, "frame", None))


def _show_frame(study: Study, frame: int | None) -> Study:
    """Put the scene on a time series' frame ``frame`` (from 1): Cycles and EEVEE show the
    sequence's file for the scene frame, Volumina's engines read the same (Study.frame_at)."""
    if frame is not None:
        frames = len(study.frame_files())
        if frame > frames:
            raise VoluminaError(f"--frame {frame}: the study has {frames} frame(s); choose 1 to {frames}")
        bpy.context.scene.frame_set(int(study.obj.data.frame_start) + frame - 1 if frames > 1 else frame)
    return study


def _classify(study: Study, args) -> None:
    tree = classification.read_tree_file(args.tf)
    if "visibility" in tt.fields_used(tree):
        bpy.context.view_layer.update()
        frame_study(bpy.context.scene, study.obj)   # bake visibility for the camera that renders
        bpy.context.view_layer.update()
    opts = classification.field_options(
        bpy.context, study, tree, gradient_method=args.gradient, distance_kind=args.distance,
        distance_point=tuple(args.point), distance_normal=tuple(args.normal), iso_value=args.iso,
        gpu_edt=args.gpu_edt)
    if args.distance == "mesh" and "distance" in tt.grid_fields(tree):
        if not args.mesh:
            raise VoluminaError("--distance mesh needs --mesh PATH")
        opts.mesh = read_mesh(args.mesh)
    classification.apply_tree(bpy.context, study, tree, options=opts)


def _clear_scene():
    """Start from an empty scene, but only when no saved file is open: the startup scene's
    cube, light and camera go; a user's own .blend is never touched."""
    if bpy.data.filepath:
        return
    for obj in list(bpy.context.scene.objects):
        bpy.data.objects.remove(obj)


def _apply_render_settings(args):
    s = bpy.context.scene.volumina_render
    posts = args.post or []
    for spec in posts:
        parse_post(spec)       # every spec checked before anything renders
    if len(posts) > 1:
        raise VoluminaError("--post takes one filter per render here; chain them on the image afterwards")
    set_post(s, posts[0] if posts else None)
    s.use_outline = args.outline is not None
    if args.outline is not None:
        if not args.outline > 0:
            raise VoluminaError("--outline T needs a positive thickness in mm")
        s.outline_thickness = args.outline
        s.outline_mode = args.outline_mode.upper()
    if not args.step > 0:
        raise VoluminaError("--step must be a positive number of voxels")
    s.step_voxels = args.step
    s.look = "unshaded" if args.unshaded else (args.look or "standard")
    s.background, s.transparent = tuple(args.background), args.transparent
    if args.slices is not None and not 1 <= args.slices <= 4096:
        raise VoluminaError("--slices takes a whole number from 1 to 4096")
    s.slice_mode = "NONE" if args.slices is None else args.slice_mode.upper()
    if args.slices is not None:
        s.slice_count = args.slices


def _render(engine, out, args):
    _apply_render_settings(args)
    t = time.time()
    path = render_study(bpy.context, os.path.abspath(out), engine, args.size, args.samples, args.quality)
    print(f"volumina: {engine} render {args.size}px in {time.time() - t:.1f} s -> {path}", flush=True)
    return path


def _figure(study: Study, args) -> str:
    _apply_render_settings(args)
    options = StudyFigureOptions(
        views=tuple(args.views), engine=args.engine, quality=args.quality,
        look="unshaded" if args.unshaded else args.look, size=args.size, samples=args.samples, dpi=args.dpi,
        title=args.title, caption=None if args.caption is None else args.caption.replace("\\n", "\n"),
        background=tuple(args.background), transparent=args.transparent, color_bar=not args.no_color_bar,
        scale_bar=not args.no_scale_bar, letters=not args.no_letters)
    t = time.time()
    path = study_figure(bpy.context, args.out, options, study,
                        progress=lambda what: print(f"volumina: {what}", flush=True)).path
    print(f"volumina: figure of {len(options.views)} views ({args.engine}) in {time.time() - t:.1f} s -> {path}",
          flush=True)
    return path


def _turntable(study: Study, args) -> str:
    _apply_render_settings(args)
    t = time.time()
    path = render_turntable(bpy.context, args.out, args.turntable, args.engine, args.size, args.samples,
                            args.quality, study, only=args.only_frames)
    args.timing = (args.turntable, TURNTABLE_FPS)
    what = (f"{len(args.only_frames)} of {args.turntable} turntable frames" if args.only_frames
            else f"turntable of {args.turntable} frames")
    print(f"volumina: {what} ({args.engine}) in {time.time() - t:.1f} s -> {path}", flush=True)
    return path


@dataclass
class Outcome:
    """What a command wrote: its files and, for an animation, its frame count and rate
    (how the batch runner splits an animation into frames and puts the video together)."""
    paths: list
    frames: int = 0
    fps: int = 0


def run(argv) -> Outcome:
    """Parse and run. Raises VoluminaError on bad input."""
    args = build_parser().parse_args(argv)
    args.timing = (0, 0)
    return Outcome(_run(args), *args.timing)


def _run(args) -> list[str]:
    if getattr(args, "engine", None) and getattr(args, "size", None):
        check_size(args.engine, args.size)          # before minutes of loading
    if args.command == "video":
        return [_video(args)]
    _clear_scene()
    if args.command == "cardiac-figure":
        return [_cardiac_figure(args)]
    if args.command == "cardiac-report":
        return _cardiac_report(args)
    if args.command in ("assess", "stability"):
        return _assess(args)
    if args.command in ("render", "figure"):
        if args.command == "figure" or args.turntable is None:
            check_output(args.out)                  # a wrong output name is refused before the study loads
        study = _load(args, None if args.preset == LABELS_PRESET else args.preset)
        if args.preset == LABELS_PRESET:
            if args.tf:
                raise VoluminaError(f"--preset {LABELS_PRESET} and --tf both choose the classification; "
                                    "give one of them")
            classification.apply_labels(bpy.context, study)
        if args.tf:
            _classify(study, args)
        if args.command == "figure":
            return [_figure(study, args)]
        if args.turntable is not None:
            return [_turntable(study, args)]
        if args.only_frames:
            raise VoluminaError("--only-frames goes with --turntable N")
        return [_render(args.engine, args.out, args)]
    return _demo(args)


def _demo(args) -> list[str]:
    args.sample, args.input = "ct-head", None
    study = _load(args, DEMO_PRESETS[0])
    print(f"volumina: demo study is the {study.sample or 'sample'}", flush=True)
    paths = []
    for preset in DEMO_PRESETS:
        study.settings.preset = preset
        for engine in DEMO_ENGINES:
            paths.append(_render(engine, os.path.join(args.out, f"{preset}_{engine}.png"), args))
    study.settings.preset = DEMO_PRESETS[0]
    paths += _gallery(args)
    paths += _demo_pictures(args, study)
    paths.append(_demo_cardiac(args))
    paths += _demo_assess(args, study)
    for p in paths:
        print(p)
    return paths


def _demo_pictures(args, study: Study) -> list[str]:
    """For teaching: the cinematic look in Cycles (ivory bone, lit by the rig), a labelled
    figure board of three views, and a turntable."""
    size = args.size
    study.settings.preset = "ct-bone-ivory"
    look = argparse.Namespace(**{**vars(args), "look": "cinematic", "unshaded": False,
                                 "background": (0.02, 0.02, 0.025)})
    paths = [_render("cycles", os.path.join(args.out, "cinematic_cycles.png"), look)]
    _apply_render_settings(args)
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


def _demo_cardiac(args):
    """The phantom's thickening figure, in a scene of its own (the study stays as it was)."""
    scene = bpy.data.scenes.new("Volumina cardiac demo")
    window_scene = bpy.context.window.scene if bpy.context.window else None
    with bpy.context.temp_override(scene=scene):
        fig = build_parser().parse_args(["cardiac-figure", "--phantom", "--size", str(max(args.size * 5, 1200)),
                                         "--out", os.path.join(args.out, "cardiac_phantom.png")])
        path = _cardiac_figure(fig)
    if window_scene is not None:
        bpy.context.window.scene = window_scene
    return path


GALLERY = (("ray-cast", {}), ("outlines", {"outline": 2.0}), ("post-processed", {"post": ["highpass:m=1"]}),
           ("12-slices", {"slices": 12}))


def _gallery(args):
    """The GPU ray caster's image next to outlines, post-processing and a slice stack with
    few slices (thesis Fig. 2.8, 3.17, 3.19), side by side in one PNG; its path, then the
    panels' (kept: each is a picture of its own)."""
    images, panels = [], []
    for name, overrides in GALLERY:
        a = argparse.Namespace(**{**vars(args), **overrides})
        panels.append(_render("volumina-gpu", os.path.join(args.out, f"gallery_{name}.png"), a))
        images.append(read_png(panels[-1]))
    out = os.path.join(args.out, "gallery.png")
    write_png(out, np.concatenate(images, axis=1))
    _apply_render_settings(args)    # the scene's settings back to the command's own
    return [os.path.abspath(out)] + [os.path.abspath(p) for p in panels]


def main(argv=None) -> int:
    """The command line's one error path: 0 done; 2 and one line ``volumina: error: ...``
    for anything a user can cause (bad input, a file that cannot be read or written, not
    enough memory); 130 on Ctrl-C, its temporaries removed; 1 and one line for a bug
    (``--debug`` anywhere in the arguments prints the traceback too)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    debug = "--debug" in argv
    previous = signal.getsignal(signal.SIGINT)
    signal.signal(signal.SIGINT, signal.default_int_handler)   # (Blender's module ignores Ctrl-C)
    try:
        code, _, error = execute([a for a in argv if a != "--debug"], debug)
    finally:
        signal.signal(signal.SIGINT, previous)
    if error:
        print(f"volumina: {error}", file=sys.stderr, flush=True)
    return code


def execute(argv, debug: bool = False) -> tuple[int, Outcome | None, str | None]:
    """Run one command line: (exit code, what it wrote, the one-line error or None). The
    command line and the batch runner's Blender processes both come through here."""
    try:
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})   # (tools/cli.py blocks it while Blender starts)
        with warnings.catch_warnings(record=True) as caught:    # warnings are never extra lines of output
            warnings.simplefilter("always")
            outcome = run(argv)
        _say_warnings(caught)
        return 0, outcome, None
    except SystemExit as done:  # --help
        return int(done.code or 0), None, None
    except KeyboardInterrupt:
        return 130, None, "cancelled"
    except (VoluminaError, MemoryError, OSError) as err:
        return 2, None, _failure(as_user_error(err), debug, err)
    except Exception as err:  # a bug: one line, the traceback with --debug
        return 1, None, _failure(VoluminaError(f"unexpected {type(err).__name__}: {_one_line(str(err))}; this is "
                                               "a bug in Volumina: run with --debug for the traceback and report "
                                               "it"), debug, err)


def _say_warnings(caught) -> None:
    """What libraries warned of during a command that succeeded, as notes (one line each,
    repeats once): a NumPy RuntimeWarning or a reader's UserWarning may matter to the user;
    deprecations are for Volumina's developers (its tests show them) and are dropped. When
    the command fails, its one error line is all that is said."""
    seen = []
    for w in caught:
        if issubclass(w.category, (DeprecationWarning, PendingDeprecationWarning, FutureWarning)):
            continue
        text = _one_line(f"{w.category.__name__}: {w.message}", 240)
        if text not in seen:
            seen.append(text)
    for text in seen[:5]:
        print(f"volumina: note: {text}", flush=True)


def _one_line(text: str, limit: int = 300) -> str:
    line = " ".join(str(text).split())
    return line if len(line) <= limit else line[:limit - 3] + "..."


def _failure(err: VoluminaError, debug: bool, cause: BaseException | None = None) -> str:
    if debug:
        traceback.print_exception(cause or err)
    return f"error: {_one_line(str(err), 2000)}"


def blender_command(argv) -> int:
    """Handler for ``blender -c volumina ...`` (bpy.utils.register_cli_command)."""
    return main(argv)
