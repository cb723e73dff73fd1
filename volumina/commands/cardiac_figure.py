"""``volumina cardiac-figure``: a color-coded left ventricle, its bull's-eye plot and a
legend from segmented short-axis MRI (or the phantom), as one image or, with --animate, the
beating LV over the cycle."""
from __future__ import annotations

import argparse
import os

import bpy

from ..core.cardiac.colormap import DEFAULT_RANGE, MAPPINGS, RANGES
from ..core.cardiac.parameters import PARAMETERS
from ..core.engines import ENGINES
from ..core.errors import VoluminaError
from ..services.cardiac_figure import FigureOptions, cardiac_figure
from ..services.cardiac_model import MODEL_FORMATS
from ..services.render import check_output
from ..services.video import ANIMATION_KINDS, animation_kind
from .common import Outcome, add_cardiac_source, cardiac_source, frame_list, ranged, rgb, whole

HELP = ("a color-coded left ventricle, its bull's-eye plot and a legend from segmented short-axis MRI (or the "
        "phantom), as one image")


def add_arguments(p):
    add_cardiac_source(p)
    p.add_argument("--parameter", choices=PARAMETERS.names(), help="what the colors show (default: percent "
                   "systolic thickening when the study has both contours at end-diastole and end-systole, else "
                   "end-diastolic wall thickness)")
    p.add_argument("--mapping", choices=MAPPINGS.names(), default="linear")
    p.add_argument("--bullseye", choices=("segments", "points"), default="segments", help="the bull's-eye: one color "
                   "and its value per AHA segment (default; the report's numbers), or the values point by point")
    p.add_argument("--title", help="the study's name on the figure (default: its description; never the patient's)")
    p.add_argument("--show-patient", action="store_true", help="print the patient's name and ID on the figure")
    p.add_argument("--range", dest="color_range", default=DEFAULT_RANGE, choices=RANGES.names(),
                   help=f"color range (default {DEFAULT_RANGE}: perceptual and color-blind safe; red-blue is the "
                   "thesis's)")
    p.add_argument("--steps", type=whole(2, 32), default=5, help="colors of the discrete mapping (default 5: "
                   "neighbours stay apart for color-blind readers and in grayscale)")
    p.add_argument("--scale", type=scale_arg, metavar="LO,HI|clinical", help="the values the colors span: LO,HI in "
                   "the parameter's unit, or 'clinical' (a fixed scale per parameter: thickness 0-20 mm, systolic "
                   "thickening -20-80 %%, ...), so figures of different patients compare (default: the data's range)")
    p.add_argument("--edges", type=edges_arg, metavar="E0,E1,...", help="a discrete mapping's class edges, equally "
                   "spaced (e.g. 0,5,10,15,20): sets --mapping discrete, its classes and scale")
    p.add_argument("--lens", choices=PARAMETERS.names(), help="a second parameter shown inside a lens on the "
                   "bull's-eye")
    p.add_argument("--stress-bands", action="store_true", help="one sub-band per stress level (5D studies)")
    p.add_argument("--level", type=whole(1, 16), default=1, help="stress level shown (from 1)")
    p.add_argument("--phase", type=whole(0, 1000), default=0, help="phase shown, from 1 (default: end-diastole)")
    p.add_argument("--engine", choices=("cycles", "eevee"), default="cycles", help="cycles (the default: a figure is "
                   "unlit, and Cycles renders it in a second on a CPU) or eevee")
    p.add_argument("--size", type=ranged(int, 64, 8192, "a whole number of pixels"), default=1200,
                   help="figure width in pixels (the height is half)")
    p.add_argument("--dpi", type=whole(30, 2400), default=150, help="print resolution written into the PNG")
    p.add_argument("--no-aha-grid", action="store_true", help="no 17-segment lines and numbers")
    p.add_argument("--background", type=rgb, default=(1.0, 1.0, 1.0), metavar="R,G,B",
                   help="background color as display sRGB, 0-1 each, as a color picker gives it (default white)")
    p.add_argument("--transparent", action="store_true", help="a transparent background")
    p.add_argument("--export-mesh", metavar="FILE", help="also write the color-coded LV as a model: .glb (glTF: "
                   "vertex colors, the cycle as morph targets), .ply (vertex colors), .stl or .obj (the closed wall, "
                   "to print); a .glb or .ply gets its legend beside it as FILE_legend.png")
    p.add_argument("--html", metavar="FILE", help="also a self-contained web page (.html) showing the colored LV "
                   "(beating, when the study has phases) with orbit controls and its legend")
    p.add_argument("--report", metavar="FILE", help="also write the report (JSON, as cardiac-report)")
    p.add_argument("--fps", type=whole(1, 60), metavar="N", help="with --animate: frames per second (default: the "
                   "study's phase interval)")
    p.add_argument("--cycles", type=whole(1, 100), metavar="N", help="with --animate: cycles in a video (default: "
                   "whole cycles lasting at least 2 s; a GIF or APNG loops)")
    p.add_argument("--animate", metavar="OUT", help="the beating LV over the cycle instead of a still, every "
                   "frame the whole figure: OUT.mp4 (a video), OUT.gif, OUT.apng (looping) or a folder of PNG frames")
    p.add_argument("--only-frames", type=frame_list, metavar="LIST", help="with --animate FOLDER: render just "
                   "these frames (from 1, e.g. 1-10,15)")
    p.add_argument("--out", default="cardiac.png")


def scale_arg(text: str):
    if text.strip().lower() == "clinical":
        return "clinical"
    try:
        lo, hi = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not LO,HI (two numbers) or 'clinical'") from None
    if not lo < hi:
        raise argparse.ArgumentTypeError(f"'{text}': the scale goes from a lower to a higher value")
    return (lo, hi)


def edges_arg(text: str) -> tuple:
    try:
        return tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not class edges like 0,5,10,15,20") from None


def run(args) -> Outcome:
    options = FigureOptions(
        parameter=args.parameter, mapping=args.mapping, color_range=args.color_range, steps=args.steps,
        lens=args.lens, stress_bands=args.stress_bands, level=args.level - 1,
        phase=None if args.phase == 0 else args.phase - 1, points=args.points, engine=ENGINES.value(args.engine),
        size=args.size, dpi=args.dpi, aha_grid=not args.no_aha_grid, background=tuple(args.background),
        transparent=args.transparent, export_mesh=args.export_mesh, html=args.html, report=args.report,
        animate=args.animate, fps=args.fps, cycles=args.cycles, scale=args.scale, edges=args.edges,
        only_frames=args.only_frames, segments=args.bullseye == "segments", title=args.title,
        show_patient=args.show_patient)
    if args.animate:
        animation_kind(args.animate)           # (before check_output makes a folder of 'x.avi')
    elif args.fps or args.cycles:
        raise VoluminaError("--fps and --cycles go with --animate")
    out = check_output(args.animate, tuple(ANIMATION_KINDS), folder_ok=True) if args.animate else check_output(args.out)
    for extra, ext in ((args.report, ".json"), (args.export_mesh, MODEL_FORMATS), (args.html, (".html", ".htm"))):
        if extra:
            check_output(extra, (ext,) if isinstance(ext, str) else ext)
    result = cardiac_figure(bpy.context, cardiac_source(args), out, options)
    for note in result.notes:
        print(f"volumina: note: {note}", flush=True)
    for path in result.mesh:
        print(f"volumina: LV model -> {path}", flush=True)
    if args.report:
        print(f"volumina: report -> {os.path.abspath(args.report)}", flush=True)
    print(f"volumina: cardiac figure -> {result.path}", flush=True)
    return Outcome([result.path], result.frames, result.fps)
