"""Benchmark: images per second of Volumina's GLSL ray caster on the CT head, against the
NumPy reference and an EEVEE render of the same view (the scene camera framed by
render_study), all in one run and one process. The GPU figure is a batch of --batch images
(each with its own opacity scale, as the parameter assessment renders them), the EEVEE
figure the second of two renders (the first compiles shaders), preview quality.

    python bench/bench_render.py [--batch 32] [--sizes 128 256] [--no-write-md]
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


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--batch", type=int, default=32)
    ap.add_argument("--sizes", type=int, nargs="+", default=[128, 256])
    ap.add_argument("--no-write-md", action="store_true")
    args = ap.parse_args()
    import bpy

    import volumina
    from volumina.core import raycast as R
    from volumina.core.transfer import preset
    from volumina.services.render import render_study
    from volumina.services.study import Study
    from volumina.services.volumina_engines import study_camera
    from volumina.shaders.gpu_raycast import GPURayCaster, View

    volumina.register()
    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj)
    bpy.ops.volumina.load_sample(sample="ct-head", preset="ct-bone")
    study = Study(bpy.context.view_layer.objects.active)
    volume = study.volume()
    tf = preset("ct-bone")
    out = tempfile.mkdtemp()
    rows = []
    caster = GPURayCaster(volume, tf=tf, model="shaded")
    for size in args.sizes:
        eevee = []
        for i in range(2):
            t = time.perf_counter()
            render_study(bpy.context, os.path.join(out, f"e{size}_{i}.png"), "eevee", size)
            eevee.append(time.perf_counter() - t)
        bpy.context.view_layer.update()
        cam = study_camera(bpy.context.scene, study)
        views = [View(cam, opacity_scale=0.5 + i / args.batch) for i in range(args.batch)]
        caster.render_batch(views[:2], size, size)                  # warm-up
        t = time.perf_counter()
        caster.render_batch(views, size, size)
        gpu = (time.perf_counter() - t) / args.batch
        t = time.perf_counter()
        R.render(volume, cam, size, size, tf=tf, model="shaded")
        ref = time.perf_counter() - t
        rows.append((size, gpu, ref, eevee[1], eevee[0]))
        print(f"{size}px: gpu {1 / gpu:.1f} img/s, reference {ref:.2f} s, eevee {eevee[1]:.2f} s "
              f"(first {eevee[0]:.2f} s)", flush=True)
    volumina.unregister()
    cores = os.cpu_count()
    lines = [f"CT head {volume.shape[2]}x{volume.shape[1]}x{volume.shape[0]}, preset ct-bone, shaded, "
             f"step 1 voxel, early termination 1e-3 and empty-space skipping on; {cores} cores, "
             f"Mesa llvmpipe (software OpenGL). One run; GPU = batch of {args.batch}.",
             "", "| image | GPU ray caster | NumPy reference | EEVEE (preview) | GPU vs reference | GPU vs EEVEE |",
             "|---|---|---|---|---|---|"]
    for size, gpu, ref, ev, _ in rows:
        lines.append(f"| {size}x{size} | {1 / gpu:.1f} img/s ({gpu * 1000:.0f} ms) | {ref:.2f} s | "
                     f"{ev:.2f} s | {ref / gpu:.0f}x | {ev / gpu:.0f}x |")
    lines += ["", "EEVEE times are the second render (the first, with shader compilation, took "
              + ", ".join(f"{e0:.1f} s at {s}px" for s, _, _, _, e0 in rows) + ")."]
    body = "\n".join(lines)
    print(body)
    if not args.no_write_md:
        replace_section(os.path.join(ROOT, "BENCHMARKS.md"), "Ray casting (images per second)", body)


if __name__ == "__main__":
    main()
