"""What the commands share: the parser that fails in one line, the argument groups several
commands take (study, classification, render settings, cardiac source), the argparse types
that refuse out-of-range values, the study's loading and classification, one render, and
``Outcome``, what a command returns."""
from __future__ import annotations

import argparse
import json
import math
import os
import time
from dataclasses import dataclass

import bpy

from ..core import transfer_tree as tt
from ..core.cardiac.io_masks import CONVENTIONS
from ..core.cast_settings import OUTLINE_MODES
from ..core.derived import DISTANCE_KINDS, GRADIENT_METHODS
from ..core.enhance import parse_post
from ..core.errors import VoluminaError
from ..core.io.atomic import write_atomically
from ..core.io.labels import SEGMENTATION_FORMATS
from ..core.io.mesh import read_mesh
from ..core.io.read import FORMATS
from ..core.io.samples import SAMPLES
from ..core.labels import LABELS_PRESET
from ..core.resample import DOWNSAMPLE_FILTERS
from ..core.transfer import PRESETS
from ..services import channels, classification
from ..services.cardiac import CardiacSource
from ..services.framing import frame_study
from ..services.ingest import MIN_BUDGET, ImportOptions, import_study, load_sample
from ..services.render import MAX_SIZE, MIN_SIZE, render_study
from ..services.study import Study
from ..services.video import MAX_FRAMES
from ..services.volumina_engines import set_post
from ..shaders.looks import LOOKS
from ..shaders.render_presets import QUALITY


@dataclass
class Outcome:
    """What a command wrote: its files and, for an animation, its frame count and rate
    (how the batch runner splits an animation into frames and puts the video together)."""
    paths: list
    frames: int = 0
    fps: int = 0


class Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, like every other bad input
        if " " in self.prog:       # a subcommand's: say which
            message = f"{self.prog}: {message}"
        elif "invalid choice" in message and os.environ.get("VOLUMINA_SH_JOBS"):   # run as ./volumina.sh JOB
            message += f"; ./volumina.sh also runs {os.environ['VOLUMINA_SH_JOBS']}"
        raise VoluminaError(f"{message} (see --help)")


def ranged(kind, lo, hi, what="a number"):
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


def whole(lo, hi):
    return ranged(int, lo, hi, "a whole number")


WHOLE = whole(0, 2 ** 31)
SIZE = ranged(int, MIN_SIZE, MAX_SIZE, "a whole number of pixels")
SAMPLE_COUNT = ranged(int, 1, 1 << 16, "a whole number of samples")   # absent: the quality preset's
SPACING = ranged(float, 1e-3, 1e4, "a spacing in mm")
FINITE = ranged(float, -1e9, 1e9)


def frame_list(text: str) -> tuple:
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


def rgb(text: str) -> tuple:
    try:
        color = tuple(float(v) for v in text.split(","))
    except ValueError:
        color = ()
    if len(color) != 3 or not all(0.0 <= v <= 1.0 for v in color):
        raise argparse.ArgumentTypeError(f"'{text}' is not R,G,B with each from 0 to 1")
    return color


def channel_color(text: str) -> tuple:
    """--channel-color NAME=R,G,B (0 to 1 each; NAME a channel's name or number from 1)."""
    name, eq, value = text.rpartition("=")
    if not eq or not name:
        raise argparse.ArgumentTypeError(f"'{text}' is not NAME=R,G,B (a channel's name or number, then its color)")
    return name, rgb(value)


def channel_window(text: str) -> tuple:
    """--channel-window NAME=LO,HI (the channel's values from transparent to full opacity)."""
    name, eq, value = text.rpartition("=")
    try:
        lo, hi = (float(v) for v in value.split(","))
    except ValueError:
        lo = hi = float("nan")
    if not eq or not name or not (math.isfinite(lo) and math.isfinite(hi) and hi > lo):
        raise argparse.ArgumentTypeError(f"'{text}' is not NAME=LO,HI with LO below HI (a channel's name or number, "
                                         "then its window)")
    return name, (lo, hi)


def add_study_args(p):
    src = p.add_mutually_exclusive_group()
    src.add_argument("--input", metavar="PATH", help="study: a file or folder of " + ", ".join(
                     t.label for t in FORMATS.values()) + " (raw with --raw-shape; the README's formats table)")
    src.add_argument("--sample", choices=SAMPLES.names(),
                     help="built-in sample (ct-head falls back to the phantom when not installed)")
    p.add_argument("--series", metavar="UID", help="DICOM SeriesInstanceUID when a folder holds several")
    p.add_argument("--raw-shape", nargs=3, type=whole(1, 1 << 20), metavar=("Z", "Y", "X"))
    p.add_argument("--raw-dtype", default="int16")
    p.add_argument("--spacing", nargs=3, type=SPACING, metavar=("Z", "Y", "X"),
                   help="voxel spacing in mm (image stacks and TIFF, replacing what their files say; raw and .npy "
                   "files)")
    p.add_argument("--max-voxels", type=whole(MIN_BUDGET, 4096 ** 3), default=None,
                   help="downsample larger studies to this many voxels (default: the engine's own: Cycles and "
                   "EEVEE by this computer's memory, the GPU engine by its 3D texture)")
    p.add_argument("--keep-table", action="store_true", help="keep a CT's table and head rest (by default what "
                   "lies apart from the body across air is left out: the patient alone in every picture)")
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
    p.add_argument("--phantom-size", type=whole(8, 512), default=128)
    p.add_argument("--frame", type=whole(1, 1 << 20), metavar="N",
                   help="a time series' frame to show (from 1; every engine, and the assessment's frame)")


def add_classification_args(p):
    p.add_argument("--preset", choices=[*PRESETS.names(), LABELS_PRESET], help="transfer-function preset "
                   "(default: ct-bone for CT values in HU, else mr-default fitted to the study's percentile "
                   f"window; '{LABELS_PRESET}' colors every structure of --labels from its table)")
    p.add_argument("--tf", metavar="JSON", help="multidimensional transfer function (a "
                   "core/transfer_tree.py tree); its fields are computed first")
    p.add_argument("--channels", metavar="NAMES", help="a multichannel study's channels to show, by name or number "
                   "from 1, comma-separated (default: all)")
    p.add_argument("--channel-color", type=channel_color, action="append", metavar="NAME=R,G,B",
                   help="a channel's color, 0 to 1 each (repeat for several channels)")
    p.add_argument("--channel-window", type=channel_window, action="append", metavar="NAME=LO,HI",
                   help="a channel's window: its values from transparent to full opacity (repeat for several)")
    p.add_argument("--color-background", type=rgb, metavar="R,G,B",
                   help="a color study's background (the embedding medium), 0 to 1 each: voxels near it are "
                   "transparent (default: the color around the subject)")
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
    p.add_argument("--pre-classify", action="store_true", help="with --tf: evaluate the tree once per voxel "
                   "and render the baked colors and extinction (pre-classification, thesis 3.1.1); by default "
                   "the tree is evaluated at every sample (post-classification)")


def add_render_args(p, size, samples):
    p.add_argument("--size", type=SIZE, default=size, help=f"image width and height (default {size})")
    p.add_argument("--outline", type=ranged(float, 1e-3, 1e3), metavar="T",
                   help="outlines of thickness T mm (Eq. 3.12)")
    p.add_argument("--outline-mode", choices=OUTLINE_MODES, default="smooth")
    p.add_argument("--post", action="append", metavar="FILTER", help="post-processing: highpass:m=0.5, "
                   "blur, sharpen or emboss (every engine; Cycles/EEVEE through the compositor)")
    p.add_argument("--step", type=ranged(float, 0.01, 64), default=1.0,
                   help="ray-casting step in voxels (Volumina engines)")
    p.add_argument("--slices", type=whole(1, 4096), metavar="N", help="volumina-gpu: draw N textured slices "
                   "instead of ray casting (the object-order methods of thesis 2.4.1)")
    p.add_argument("--slice-mode", choices=("axis", "view"), default="axis")
    p.add_argument("--look", choices=LOOKS.names(), default="standard", help="the look, in every engine: "
                   + "; ".join(f"{t.name}: {t.description}" for t in LOOKS.values()))
    p.add_argument("--unshaded", action="store_true", help="the same as --look unshaded")
    p.add_argument("--background", type=rgb, metavar="R,G,B", default=(0.02, 0.02, 0.025),
                   help="background color, 0-1 each, in every engine")
    p.add_argument("--transparent", action="store_true", help="a transparent background (PNG alpha)")
    p.add_argument("--samples", type=SAMPLE_COUNT, default=samples,
                   help="render samples (default: the quality preset's)")
    p.add_argument("--quality", choices=QUALITY.names(), default="preview")


def add_cardiac_source(p):
    src = p.add_mutually_exclusive_group()
    src.add_argument("--phantom", action="store_true", help="the synthetic LV (default)")
    src.add_argument("--sunnybrook", metavar="DIR", help="a Sunnybrook case folder (dicom/, i-contours/, o-contours/)")
    src.add_argument("--contours", metavar="FILE", help="Volumina's .json/.npz contours (core/cardiac/io_volumina.py)")
    src.add_argument("--labels", metavar="FILE", help="a NIfTI label map (3D or 4D)")
    p.add_argument("--convention", choices=CONVENTIONS.names(), default="acdc",
                   help="label numbers: acdc (1 RV, 2 myocardium, 3 LV) or mnms (1 LV, 2 myocardium, 3 RV)")
    p.add_argument("--levels", type=whole(1, 16), default=1, help="phantom stress levels")
    p.add_argument("--points", type=whole(16, 4096), default=128, help="points per contour")
    p.add_argument("--septum-angle", type=ranged(float, -360, 360), metavar="DEG",
                   help="where the septum lies, degrees "
                   "counter-clockwise from the image's +x as displayed (default 180: the image's left); "
                   "label maps with an RV label find it themselves")


def cardiac_source(args) -> CardiacSource:
    """The cardiac source an argument set names (the phantom by default)."""
    for kind in ("sunnybrook", "contours", "labels"):
        if getattr(args, kind, None):
            return CardiacSource(kind, os.path.abspath(getattr(args, kind)), args.convention,
                                 septum_angle=args.septum_angle)
    return CardiacSource("phantom", levels=args.levels, septum_angle=args.septum_angle)


def clear_scene():
    """Start from an empty scene, but only when no saved file is open: the startup scene's
    cube, light and camera go; a user's own .blend is never touched."""
    if bpy.data.filepath:
        return
    for obj in list(bpy.context.scene.objects):
        bpy.data.objects.remove(obj)


def load(args, preset) -> Study:
    options = ImportOptions(preset=preset, max_voxels=args.max_voxels, resample_filter=args.filter,
                            keep_table=getattr(args, "keep_table", False),
                            isotropic=getattr(args, "isotropic", False),
                            engine=getattr(args, "engine", None) or "volumina-gpu")   # (the demo: every engine)
    if getattr(args, "sample", None) or not getattr(args, "input", None):
        given = [f"--{k.replace('_', '-')}" for k in ("labels", "label_names", "series", "spacing", "raw_shape")
                 if getattr(args, k, None)]
        if given:
            raise VoluminaError(f"{', '.join(given)} {'goes' if len(given) == 1 else 'go'} with --input (a study "
                                "file); a sample brings its own")
        obj, summary = load_sample(bpy.context, getattr(args, "sample", None) or "ct-head", args.phantom_size,
                                   options)
        print(f"volumina: {summary}", flush=True)
        return show_frame(Study(obj), getattr(args, "frame", None))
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
    return show_frame(Study(obj), getattr(args, "frame", None))


def show_frame(study: Study, frame: int | None) -> Study:
    """Put the scene on a time series' frame ``frame`` (from 1): Cycles and EEVEE show the
    sequence's file for the scene frame, Volumina's engines read the same (Study.frame_at)."""
    if frame is not None:
        frames = len(study.frame_files())
        if frame > frames:
            raise VoluminaError(f"--frame {frame}: the study has {frames} frame(s); choose 1 to {frames}")
        bpy.context.scene.frame_set(int(study.obj.data.frame_start) + frame - 1 if frames > 1 else frame)
    return study


def load_classified(args) -> Study:
    """The study of render and figure, loaded and classified as their arguments say: by
    --preset (the labels' table for ``--preset labels``), then by a --tf tree."""
    if args.pre_classify and not args.tf:
        raise VoluminaError("--pre-classify goes with --tf (the tree it evaluates per voxel)")
    study = load(args, None if args.preset == LABELS_PRESET else args.preset)
    if args.channels or args.channel_color or args.channel_window:
        channels.set_channels(study, visible=args.channels.split(",") if args.channels else None,
                              colors=dict(args.channel_color or []), windows=dict(args.channel_window or []))
    if args.color_background:
        channels.set_background(bpy.context, study, args.color_background)
    if args.preset and args.preset != LABELS_PRESET and study.channels:
        classification.apply_preset(study)            # a preset asked for: its 1D function on the first channel
    if args.preset == LABELS_PRESET:
        if args.tf:
            raise VoluminaError(f"--preset {LABELS_PRESET} and --tf both choose the classification; "
                                "give one of them")
        classification.apply_labels(bpy.context, study)
    if args.tf:
        classify(study, args)
    return study


def classify(study: Study, args) -> None:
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
    if args.pre_classify:
        classification.apply_tree_preclassified(bpy.context, study, tree, options=opts)
    else:
        classification.apply_tree(bpy.context, study, tree, options=opts)


def apply_render_settings(args):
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


def render_image(engine, out, args):
    apply_render_settings(args)
    t = time.time()
    path = render_study(bpy.context, os.path.abspath(out), engine, args.size, args.samples, args.quality)
    print(f"volumina: {engine} render {args.size}px in {time.time() - t:.1f} s -> {path}", flush=True)
    return path


def write_json(path, doc):
    def write(tmp):
        with open(tmp, "w") as f:
            json.dump(doc, f, indent=1)
    write_atomically(path, write, ".json.tmp")
