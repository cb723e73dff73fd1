"""Benchmark: derived fields (core/fields.py) against numpy.gradient on float64, the obvious
baseline, timed in the same run. Each figure is a fresh child process; times are medians of
--repeat runs, peak memory is the growth of the peak resident set during the call, in
float32 copies of the volume (the input is already in memory). Writes BENCHMARKS.md.

    python bench/bench_fields.py [--repeat 3] [--size 512] [--no-write-md]
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from measure import ROOT, replace_section, run_child, timed  # noqa: E402

OPS = ("numpy.gradient (float64)", "gradient central", "gradient sobel27", "gradient magnitude",
       "curvature", "distance to point", "distance to iso-surface", "distance to iso-surface (GPU EDT)",
       "distance to mesh", "distance to mesh (GPU EDT)", "visibility")


def child(case: str, op: str, size: int) -> dict:
    import numpy as np

    from volumina.core import distance, fields
    from volumina.core.io import ct_head_phantom
    from volumina.core.io.inv3 import read_inv3
    from volumina.core.io.samples import ct_head_path
    from volumina.core.transfer import preset
    vol = read_inv3(ct_head_path()) if case == "ct-head" else ct_head_phantom(size)
    f64 = vol.data.astype(np.float64) if op.startswith("numpy") else None
    if op.startswith("distance to mesh"):   # a closed sphere of 5120 triangles around the study's centre
        import trimesh
        ball = trimesh.creation.icosphere(subdivisions=4, radius=0.3 * min(np.multiply(vol.shape, vol.spacing)))
        centre = vol.index_to_world() @ np.array([*(np.array(vol.shape) - 1) / 2, 1.0])
        mesh = (ball.vertices + centre[:3], ball.faces)
    line_pass = None
    if op.endswith("(GPU EDT)"):    # Blender's compute-shader line passes (shaders/gpu_edt.py)
        import bpy  # noqa: F401

        from volumina.shaders.gpu_edt import GPULinePass
        line_pass = GPULinePass()
    calls = {
        "numpy.gradient (float64)": lambda: np.gradient(f64, *vol.spacing),
        "gradient central": lambda: fields.gradient(vol, method="central"),
        "gradient sobel27": lambda: fields.gradient(vol, method="sobel27"),
        "gradient magnitude": lambda: fields.gradient_magnitude(vol),
        "curvature": lambda: fields.curvature(vol),
        "distance to point": lambda: distance.distance_to_point(vol, (0.0, 0.0, 0.0)),
        "distance to iso-surface": lambda: distance.distance_to_isosurface(vol, 300.0),
        "distance to mesh": lambda: distance.distance_to_mesh(vol, *mesh),
        "distance to iso-surface (GPU EDT)": lambda: distance.distance_to_isosurface(vol, 300.0, line_pass=line_pass),
        "distance to mesh (GPU EDT)": lambda: distance.distance_to_mesh(vol, *mesh, line_pass=line_pass),
        "visibility": lambda: fields.visibility(vol, preset("ct-bone").opacity, (0.3, 1.0, -0.2)),
    }
    result = timed(calls[op])
    n = int(np.prod(vol.shape))
    return {**result, "voxels": n, "shape": list(vol.shape)}


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--child", nargs=3)
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--size", type=int, default=512)
    p.add_argument("--ops", default=",".join(OPS))
    p.add_argument("--no-write-md", action="store_true")
    args = p.parse_args()
    if args.child:
        case, op, size = args.child
        print(json.dumps(child(case, op, int(size))))
        return 0
    from volumina.core.io.samples import ct_head_path
    cases = (["ct-head"] if ct_head_path() else []) + [f"phantom-{args.size}"]
    ops = args.ops.split(",")
    lines = ["| study | field | seconds | time / numpy.gradient | speed-up | peak memory, float32 copies |",
             "|---|---|---|---|---|---|"]
    for case in cases:
        name = "ct-head" if case == "ct-head" else "phantom"
        base = run_child(__file__, [name, OPS[0], str(args.size)], args.repeat)
        shape = " x ".join(map(str, base["shape"]))
        for op in ops:
            r = base if op == OPS[0] else run_child(__file__, [name, op, str(args.size)], args.repeat)
            ratio = r["seconds"] / base["seconds"]
            row = (f"| {case} ({shape}) | {op} | {r['seconds']:.2f} | {ratio:.2f} | {1 / ratio:.1f}x "
                   f"| {r['peak_bytes'] / (4 * r['voxels']):.2f} |")
            lines.append(row)
            print(row, flush=True)
    table = "\n".join(lines)
    if not args.no_write_md:
        body = f"""Baseline, timed in the same run: `numpy.gradient` of the study as float64 (the
conversion is done before timing). Every other row is one call of `core/fields.py` on the
study as read (int16), float32 out, processed in slabs (or blocks) along z. Peak memory is the growth
of the peak resident set during the call in float32 copies of the volume; a gradient's own
output is 3 copies. Median of {args.repeat} run(s); {os.cpu_count()} cores; run {time.strftime('%Y-%m-%d')}.

{table}

Reading it: the float64 baseline is itself unsteady on this machine (it allocates and first
touches three float64 outputs; between runs it has varied 2-3x), so compare ratios within
one table and read the seconds too. Targets: at least 3x faster than the baseline and
under 4 float32 copies. (A rerun replaces this section: write down what the new table says.)

Exact distances: an iso-surface places a disc of the surface at each voxel next to it (the
interpolated crossing, across the gradient) and measures to them with the feature transform;
a mesh measures to the band's exact closest points the same way. core/edt.py runs at about
25 ns per voxel and pass on one core; the GIL keeps its many small NumPy calls on one core,
so two threads gain little. For scale, SciPy's compiled
`ndimage.distance_transform_edt` (not a dependency; timed once by hand, SciPy 1.18, same
machine) took 49.8 s for one side of the 512^3 iso-surface and 4.7 s at 256^3, where
core/edt.py took 8.7 s and 1.3 s, and numpy.gradient 8.9 s and 1.0 s: a single exact
transform costs about the baseline, so these two rows miss the 3x target by design of the
target, not of the code. The GPU rows run the y and z passes as a compute shader; on this
machine that is llvmpipe (software), so they measure the path, not a GPU.
"""
        replace_section(os.path.join(ROOT, "BENCHMARKS.md"),
                        "Derived fields (`bench/bench_fields.py`)", body)
    return 0


if __name__ == "__main__":
    sys.exit(main())
