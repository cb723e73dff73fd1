"""``volumina render``: one study to an image, or with --turntable N to N frames orbiting it
(an .mp4 or a folder of PNG frames)."""
from __future__ import annotations

import time

import bpy

from ..core.engines import ENGINES
from ..core.errors import VoluminaError
from ..services.render import TURNTABLE_FPS, check_output, render_turntable
from ..services.study import Study
from .common import (
    Outcome,
    add_classification_args,
    add_render_args,
    add_study_args,
    apply_render_settings,
    frame_list,
    load_classified,
    render_image,
    whole,
)

HELP = "render one study to an image"


def add_arguments(p):
    add_study_args(p)
    add_classification_args(p)
    p.add_argument("--engine", choices=ENGINES.names(), default="cycles",
                   help="cycles, eevee, volumina-gpu (GLSL ray caster) or volumina-ref (NumPy)")
    add_render_args(p, 512, 0)
    p.add_argument("--turntable", type=whole(2, 3600), metavar="N", help="N frames orbiting the study once about its "
                   "superior axis; --out names an .mp4 video or a folder of PNG frames")
    p.add_argument("--only-frames", type=frame_list, metavar="LIST", help="with --turntable and a folder --out: "
                   "render just these frames (from 1, e.g. 1-10,15), the images the whole turntable has there")
    p.add_argument("--out", default="volumina.png", help="output PNG (with --turntable: OUT.mp4 or a folder)")


def run(args) -> Outcome:
    if args.turntable is None:
        check_output(args.out)                  # a wrong output name is refused before the study loads
    study = load_classified(args)
    if args.turntable is not None:
        return Outcome([_turntable(study, args)], args.turntable, TURNTABLE_FPS)
    if args.only_frames:
        raise VoluminaError("--only-frames goes with --turntable N")
    return Outcome([render_image(args.engine, args.out, args)])


def _turntable(study: Study, args) -> str:
    apply_render_settings(args)
    t = time.time()
    path = render_turntable(bpy.context, args.out, args.turntable, args.engine, args.size, args.samples,
                            args.quality, study, only=args.only_frames)
    what = (f"{len(args.only_frames)} of {args.turntable} turntable frames" if args.only_frames
            else f"turntable of {args.turntable} frames")
    print(f"volumina: {what} ({args.engine}) in {time.time() - t:.1f} s -> {path}", flush=True)
    return path
