"""``volumina figure``: a study's views at one scale with orientation letters, a scale bar,
the color bar, title and caption, for teaching and print."""
from __future__ import annotations

import argparse
import time

import bpy

from ..core.anatomy import DEFAULT_VIEWS, VIEWS
from ..core.engines import ENGINES
from ..services.render import check_output
from ..services.study_figure import StudyFigureOptions, study_figure
from .common import (
    Outcome,
    add_classification_args,
    add_render_args,
    add_study_args,
    apply_render_settings,
    load_classified,
    ranged,
)

HELP = ("a figure of a study for teaching and print: front, left and top views at one scale with orientation "
        "letters, a scale bar, the color bar, title and caption")
DPI = ranged(float, 30, 2400)


def _views(text: str) -> tuple:
    views = tuple(v.strip() for v in text.split(",") if v.strip())
    for v in views:
        if v not in VIEWS:
            raise argparse.ArgumentTypeError(f"unknown view '{v}'; choose from {', '.join(VIEWS)}")
    if not views:
        raise argparse.ArgumentTypeError("name at least one view")
    return views


def add_arguments(p):
    add_study_args(p)
    add_classification_args(p)
    p.add_argument("--views", type=_views, default=DEFAULT_VIEWS, metavar="V,V,...",
                   help=f"views, from {', '.join(VIEWS)} (default {','.join(DEFAULT_VIEWS)})")
    p.add_argument("--engine", choices=ENGINES.names(), default="cycles")
    add_render_args(p, 384, 0)
    p.set_defaults(look=None, background=(1.0, 1.0, 1.0))
    p.add_argument("--dpi", type=DPI, default=300.0, help="print resolution written into the PNG (default 300)")
    p.add_argument("--title", help="title (default: the study's name)")
    p.add_argument("--caption", help="caption under the figure (default: what was rendered, how); "
                   "'\\n' starts a new line")
    p.add_argument("--no-color-bar", action="store_true")
    p.add_argument("--no-scale-bar", action="store_true")
    p.add_argument("--no-letters", action="store_true", help="no orientation letters")
    p.add_argument("--out", default="figure.png", help="output PNG")


def run(args) -> Outcome:
    check_output(args.out)                      # a wrong output name is refused before the study loads
    study = load_classified(args)
    apply_render_settings(args)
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
    return Outcome([path])
