"""``volumina assess``: a graph slider, how much the image changes along a parameter, plain
and automatically rescaled (thesis 5.5.1-5.5.2), rendered with the GPU ray caster."""
from __future__ import annotations

import os
import time

import bpy
import numpy as np

from ..core.assess import draw, slider
from ..core.assess.compare import METRICS
from ..core.assess.parameters import ASSESSABLE
from ..core.errors import VoluminaError
from ..core.io.png import write_png
from ..core.transfer import PRESETS
from ..services import assessment
from ..services.render import check_output
from .common import FINITE, SIZE, WHOLE, Outcome, add_study_args, load, ranged, whole, write_json

HELP = ("a graph slider: how much the image changes along a parameter (thesis 5.5.1-5.5.2), rendered with the "
        "GPU ray caster")


def add_arguments(p):
    add_study_args(p)
    p.add_argument("--preset", choices=PRESETS.names(), help="(default: by the study's values)")
    p.add_argument("--param", default="step_size", choices=ASSESSABLE.names())
    p.add_argument("--point", type=WHOLE, default=1, help="control point, threshold or weight (from 0)")
    p.add_argument("--samples", type=whole(2, 4096), default=128)
    p.add_argument("--sub", nargs=2, type=FINITE, metavar=("LO", "HI"), help="analyse this sub-range only")
    p.add_argument("--size", type=SIZE, default=128, help="render size of each sample image")
    p.add_argument("--batch", type=whole(1, 256), default=16, help="images rendered (and held) at a time")
    p.add_argument("--metric", default="delta_e", choices=METRICS.names())
    p.add_argument("--clamp", nargs=2, type=FINITE, metavar=("C0", "C1"),
                   help="also draw the manually rescaled slider: [C0, C1] over --clamp-share of it (thesis 5.5.2)")
    p.add_argument("--clamp-share", type=ranged(float, 0.01, 1.0, "a share of the slider"), default=1.0,
                   help="how much of the slider the clamped range takes (default 1: all of it)")
    p.add_argument("--out", default="graph.png", help="graph slider picture (plain above, rescaled below; "
                   "with --clamp, the clamped slider last)")
    p.add_argument("--json", metavar="FILE", help="write the samples, changes and rescaled slider")


def run(args) -> Outcome:
    args.out = check_output(args.out)
    if args.json:
        check_output(args.json, (".json",))
    study = load(args, args.preset)
    t0 = time.time()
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
    if args.json:
        write_json(args.json, doc)
    return Outcome([os.path.abspath(args.out)])
