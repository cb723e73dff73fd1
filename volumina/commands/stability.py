"""``volumina stability``: a transfer-function control point's stability map, arrows and
shape (thesis 5.5.3)."""
from __future__ import annotations

import os
import time

import bpy
import numpy as np

from ..core.assess import draw
from ..core.assess.compare import METRICS
from ..core.io.png import write_png
from ..core.transfer import PRESETS
from ..services import assessment
from ..services.render import check_output
from .common import FINITE, SIZE, WHOLE, Outcome, add_study_args, load, ranged, whole, write_json

HELP = "a transfer-function control point's stability map, arrows and shape (thesis 5.5.3)"


def add_arguments(p):
    add_study_args(p)
    p.add_argument("--preset", choices=PRESETS.names(), help="(default: by the study's values)")
    p.add_argument("--point", type=WHOLE, default=1, help="opacity control point")
    p.add_argument("--grid", nargs=2, type=whole(2, 256), default=(16, 16), metavar=("NX", "NY"))
    p.add_argument("--sub-x", nargs=2, type=FINITE, metavar=("LO", "HI"))
    p.add_argument("--sub-y", nargs=2, type=FINITE, metavar=("LO", "HI"))
    p.add_argument("--arrows", type=whole(0, 360), default=12, help="radial samples for arrows and shape (0: none)")
    p.add_argument("--radius", nargs=2, type=ranged(float, 1e-9, 1e9), default=None, metavar=("DX", "DOPACITY"))
    p.add_argument("--size", type=SIZE, default=96)
    p.add_argument("--batch", type=whole(1, 256), default=16)
    p.add_argument("--metric", default="delta_e", choices=METRICS.names())
    p.add_argument("--out", default="stability.png")
    p.add_argument("--json", metavar="FILE")


def run(args) -> Outcome:
    args.out = check_output(args.out)
    if args.json:
        check_output(args.json, (".json",))
    study = load(args, args.preset)
    t0 = time.time()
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
        write_json(args.json, doc)
    return Outcome([os.path.abspath(args.out)])
