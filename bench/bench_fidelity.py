"""One optical model, four engines, same picture: each engine's render of the CT head
against Volumina's NumPy reference (the volume rendering integral), per look, with the
time it took. Fidelity is the unshaded look's (emission-absorption only, which every engine
integrates): mean CIE 1976 dE*ab to the reference over the image, and sharpness (mean
|Laplacian| of L*) as a share of the reference's. Other looks: time and sharpness.

    python bench/bench_fidelity.py [--size 128] [--quality final] [--no-write-md] [--json OUT]
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(os.path.dirname(HERE), "tests"))
from measure import ROOT, replace_section  # noqa: E402

ENGINES = ("volumina-ref", "volumina-gpu", "cycles", "eevee")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--size", type=int, default=128)
    ap.add_argument("--quality", default="final")
    ap.add_argument("--looks", nargs="+", default=["unshaded", "standard", "cinematic", "surface"])
    ap.add_argument("--no-write-md", action="store_true")
    ap.add_argument("--json", metavar="OUT")
    args = ap.parse_args()
    import bpy
    from helpers.images import blender_pixels

    import volumina
    from volumina.core.assess.compare import difference, sharpness
    from volumina.services.ingest import ImportOptions, load_sample
    from volumina.services.render import render_study
    volumina.register()
    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj)
    obj, _ = load_sample(bpy.context, "ct-head", 128, ImportOptions(preset="ct-bone"))
    study_name = obj.name
    out = tempfile.mkdtemp()
    settings = bpy.context.scene.volumina_render
    # (Blender's 8-bit dither, whose noise would count as sharpness, is off in every quality preset)
    rows = []
    for look in args.looks:
        settings.look = look
        images = {}
        for engine in ENGINES:
            t = time.perf_counter()
            path = render_study(bpy.context, os.path.join(out, f"{look}_{engine}.png"), engine, args.size, 0,
                                args.quality)
            seconds = time.perf_counter() - t
            images[engine] = blender_pixels(bpy, path)[..., :3] / 255.0
            rows.append({"look": look, "engine": engine, "seconds": seconds})
        ref = images["volumina-ref"]
        for row in rows[-len(ENGINES):]:
            img = images[row["engine"]]
            row["delta_e"] = float(difference(img, ref, "delta_e", blur=False, encoded=True))
            row["sharpness"] = sharpness(img, True) / sharpness(ref, True)
            print(row, flush=True)
    volumina.unregister()
    lines = [f"{study_name}, preset ct-bone, {args.size} x {args.size}, quality '{args.quality}' for Cycles and "
             f"EEVEE; {os.cpu_count()} cores, Mesa llvmpipe. One run, Blender's dither off, as every quality "
             "preset sets it (before, its noise cost EEVEE's unshaded render 0.54 -> 0.67 of the reference's "
             "sharpness); the CT head without its head rest (left out at import). dE*ab: mean CIE 1976 difference to "
             "Volumina's NumPy reference of the same look (blur off); sharpness: mean |Laplacian| of L* over "
             "the reference's. Only the unshaded look is the same integral in every engine; the others light "
             "differently by design (Volumina's casters: Blinn-Phong; Blender: scattering), so their dE "
             "says how different, not how wrong.", "",
             "| look | engine | time | dE*ab to reference | sharpness / reference |", "|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['look']} | {r['engine']} | {r['seconds']:.1f} s | {r['delta_e']:.2f} | "
                     f"{r['sharpness']:.2f} |")
    body = "\n".join(lines)
    print(body)
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"rows": rows}, f, indent=1)
    if not args.no_write_md:
        title = "Fidelity and looks per engine (`bench/bench_fidelity.py`)"
        replace_section(os.path.join(ROOT, "BENCHMARKS.md"), title, body)


if __name__ == "__main__":
    main()
