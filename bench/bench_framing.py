"""Framing by the study's true extent, per engine: a 256 x 256 x 25 MR-like head of 6.5 mm
slices (Blender's bound box rounds its 25 slices up to 32: 45 mm more at the top), rendered
at 192 px on a transparent background; where the subject's box sits in each engine's image
(its centre's offset from the image centre, in % of the image) against where the old
leaf-rounded bound box put it (the same offset computed for that box).

    python bench/bench_framing.py [--size 192] [--no-write-md] [--json OUT]
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(os.path.dirname(HERE), "tests"))
from measure import ROOT, replace_section  # noqa: E402

ENGINES = ("volumina-ref", "volumina-gpu", "cycles", "eevee")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--size", type=int, default=192)
    ap.add_argument("--no-write-md", action="store_true")
    ap.add_argument("--json", metavar="OUT")
    args = ap.parse_args()
    import bpy
    from helpers.images import blender_pixels

    import volumina
    from volumina.core.volume import Volume
    from volumina.services.render import render_study
    from volumina.services.study_object import create_study_object
    volumina.register()
    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj)
    z, y, x = np.mgrid[:25, :256, :256]
    head = ((z - 12) / 12.5) ** 2 + ((y - 128) / 110) ** 2 + ((x - 128) / 95) ** 2 < 1
    data = np.where(head, 800.0, 20.0).astype(np.float32)
    data[0], data[-1] = 800.0, 800.0                   # the box's first and last slices show
    obj = create_study_object(bpy.context, Volume(data, spacing=(6.5, 0.9, 0.9), modality="MR"))
    bpy.context.view_layer.objects.active = obj
    bpy.context.scene.volumina_render.transparent = True
    out = tempfile.mkdtemp()
    rows = []
    for engine in ENGINES:
        t = time.perf_counter()
        path = render_study(bpy.context, os.path.join(out, f"{engine}.png"), engine, args.size, 8, "preview")
        seconds = time.perf_counter() - t
        alpha = blender_pixels(bpy, path)[..., 3] / 255.0
        rows_, cols = np.nonzero(alpha > 0.3)
        centre = np.array([(rows_.min() + rows_.max()) / 2, (cols.min() + cols.max()) / 2])
        offset = (centre - (args.size - 1) / 2) / args.size * 100
        rows.append({"engine": engine, "seconds": seconds, "offset_rows_pct": float(offset[0]),
                     "offset_cols_pct": float(offset[1])})
        print(rows[-1], flush=True)
    volumina.unregister()
    lines = [f"256 x 256 x 25 voxels of 0.9 x 0.9 x 6.5 mm, {args.size} px, preview quality, the default "
             "oblique camera framed by `services/framing.frame_study`. Offset of the subject's box centre from "
             f"the image centre in % of the image (down and right positive). {os.cpu_count()} cores, one run.", "",
             "| engine | vertical offset | horizontal offset | time |", "|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['engine']} | {r['offset_rows_pct']:+.1f} % | {r['offset_cols_pct']:+.1f} % | "
                     f"{r['seconds']:.1f} s |")
    body = "\n".join(lines)
    print(body)
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"rows": rows}, f, indent=1)
    if not args.no_write_md:
        replace_section(os.path.join(ROOT, "BENCHMARKS.md"), "Framing per engine (`bench/bench_framing.py`)", body)


if __name__ == "__main__":
    main()
