"""Benchmark: parameter assessment on the CT head (thesis chapter 5) - a 128-sample graph
slider for the step size at 128x128 and a 16x16 stability map for a control point at
128x128, with Volumina's GPU ray caster in batches, against the same sweeps rendered with
EEVEE (a few EEVEE renders timed and extrapolated, as said in the table), in one run.

    python bench/bench_assess.py [--samples 128] [--grid 16] [--size 128] [--eevee 3] [--no-write-md]
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from measure import ROOT, replace_section  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--samples", type=int, default=128)
    ap.add_argument("--grid", type=int, default=16)
    ap.add_argument("--size", type=int, default=128)
    ap.add_argument("--batch", type=int, default=16)
    ap.add_argument("--eevee", type=int, default=3, help="EEVEE renders timed for the extrapolation")
    ap.add_argument("--no-write-md", action="store_true")
    args = ap.parse_args()
    import bpy

    import volumina
    from volumina.core.assess import analysis
    from volumina.services.assessment import Target
    from volumina.services.render import render_study
    from volumina.services.study import Study
    volumina.register()
    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj)
    bpy.ops.volumina.load_sample(sample="ct-head", preset="ct-bone")
    obj = Study(bpy.context.view_layer.objects.active)
    out = tempfile.mkdtemp()
    render_study(bpy.context, os.path.join(out, "warm.png"), "eevee", args.size)   # frames the camera, compiles
    t = time.perf_counter()
    target = Target(bpy.context, obj, "step_size", 0, args.size)
    setup = time.perf_counter() - t
    t = time.perf_counter()
    res = analysis.analyze_slider(target.render_values, *target.domain(), samples=args.samples, k=args.batch)
    t_slider = time.perf_counter() - t
    st_target = Target(bpy.context, obj, "tf_x", 2, args.size)
    xs = [p[0] for p in st_target.tf.opacity_points]
    t = time.perf_counter()
    analysis.stability_map(st_target.render_tfs, st_target.tf, 2, (min(xs), max(xs)), args.grid, args.grid,
                           k=args.batch)
    t_map = time.perf_counter() - t
    n_map = args.grid * args.grid + 1
    eevee = []
    for i in range(args.eevee):
        t = time.perf_counter()
        render_study(bpy.context, os.path.join(out, f"e{i}.png"), "eevee", args.size, frame=False)
        eevee.append(time.perf_counter() - t)
    e = sum(eevee) / len(eevee)
    volumina.unregister()
    del res
    body = "\n".join([
        f"CT head, preset ct-bone, shaded, {args.size}x{args.size} sample images, batches of {args.batch}, "
        f"perceptual metric (blur, CIELAB D65, Delta E*ab); {os.cpu_count()} cores, Mesa llvmpipe. One run. "
        f"EEVEE: {args.eevee} renders of the same view timed (preview quality, after a warm-up render) and "
        "multiplied by the sample count.", "",
        "| analysis | images | GPU ray caster, total | per image | EEVEE (extrapolated) | speed-up |",
        "|---|---|---|---|---|---|",
        f"| graph slider, step size | {args.samples} | {t_slider:.2f} s | {t_slider / args.samples * 1000:.0f} ms | "
        f"{e * args.samples:.0f} s | {e * args.samples / t_slider:.0f}x |",
        f"| stability map, control point 2 | {n_map} | {t_map:.2f} s | {t_map / n_map * 1000:.0f} ms | "
        f"{e * n_map:.0f} s | {e * n_map / t_map:.0f}x |", "",
        f"Setting up the caster (reading the study's grids, textures, shader) took {setup:.2f} s once; "
        f"one EEVEE render took {e:.2f} s."])
    print(body)
    if not args.no_write_md:
        replace_section(os.path.join(ROOT, "BENCHMARKS.md"), "Parameter assessment", body)


if __name__ == "__main__":
    main()
