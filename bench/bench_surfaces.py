"""Benchmark: surfaces of label maps. uint8 NIfTI label maps of 256^3 and 512^3 voxels with 10
and 100 structures (ellipsoids of random sizes on a lattice, filling about a third of the
box), made into surfaces by the command line (``surfaces --input MAP --labels MAP --out
DIR``: every structure's STL, and the whole as .glb, .obj and .ply), each run a fresh process
with an empty cache, Blender's start included.

Baseline, timed in the same run on the same map: VTK's vtkSurfaceNets3D (the multi-label
surface extractor, all labels in one pass, in this process; no smoothing, no files), a
well-kept library's fastest answer to the same question. Rows: voxels, structures,
triangles, seconds (Volumina's whole command; its meshing alone in this process; VTK's
extraction), meshing over VTK, peak resident
memory of Volumina's process and its ratio to the label map's own size. Writes the table to
BENCHMARKS.md.

    ./volumina.sh bench surfaces [--sizes 256,512] [--structures 10,100] [--json OUT] [--no-write-md]
"""
from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from bench_scale import run  # noqa: E402
from measure import ROOT, replace_section  # noqa: E402


def label_map(n: int, count: int, seed: int = 0):
    """(n, n, n) uint8: ``count`` ellipsoids, one per lattice cell, random radii and axes."""
    import numpy as np
    rng = np.random.default_rng(seed)
    side = int(np.ceil(count ** (1 / 3)))
    cell = n / side
    out = np.zeros((n, n, n), np.uint8)
    for k in range(count):
        c = (np.array([k // (side * side), k // side % side, k % side]) + 0.5) * cell
        r = cell * rng.uniform(0.25, 0.45, 3)
        lo = np.maximum((c - r).astype(int), 0)
        hi = np.minimum((c + r).astype(int) + 2, n)
        z, y, x = np.ogrid[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]]
        inside = ((z - c[0]) / r[0]) ** 2 + ((y - c[1]) / r[1]) ** 2 + ((x - c[2]) / r[2]) ** 2 <= 1
        out[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]][inside] = k + 1
    return out


def vtk_surface_nets(labels) -> tuple[float, int]:
    """(seconds, triangles) of VTK's vtkSurfaceNets3D on ``labels`` (all labels, no smoothing)."""
    import numpy as np
    import vtk
    from vtk.util import numpy_support
    img = vtk.vtkImageData()
    img.SetDimensions(*labels.shape[::-1])
    img.GetPointData().SetScalars(numpy_support.numpy_to_vtk(labels.ravel(), deep=True,
                                                             array_type=vtk.VTK_UNSIGNED_CHAR))
    nets = vtk.vtkSurfaceNets3D()
    nets.SetInputData(img)
    nets.GenerateLabels(int(labels.max()), 1, int(labels.max()))
    nets.SmoothingOff()
    nets.SetOutputMeshTypeToTriangles()
    t = time.perf_counter()
    nets.Update()
    seconds = time.perf_counter() - t
    del np
    return seconds, nets.GetOutput().GetNumberOfPolys()


def volumina_meshing(labels) -> float:
    """Seconds of core/surfaces.py structure_surfaces on ``labels`` in this process (every
    structure: its smoothed mask meshed by OpenVDB, Taubin-smoothed; no files): the same
    work as VTK's extraction plus the smoothing."""
    import bpy  # Blender's OpenVDB module comes with bpy, importable once exposed
    bpy.utils.expose_bundled_modules()
    import numpy as np

    from volumina.core.labels import LabelAtlas, LabelEntry
    from volumina.core.surfaces import structure_surfaces
    from volumina.core.volume import Volume
    atlas = LabelAtlas(labels.astype(np.uint16), {int(k): LabelEntry(f"label {k}") for k in np.unique(labels) if k})
    volume = Volume(np.zeros(labels.shape, np.uint8), (0.7, 0.7, 0.7), atlas=atlas)
    t = time.perf_counter()
    structure_surfaces(volume)
    return time.perf_counter() - t


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--sizes", default="256,512")
    p.add_argument("--structures", default="10,100")
    p.add_argument("--json", metavar="OUT")
    p.add_argument("--no-write-md", action="store_true")
    args = p.parse_args()
    import nibabel as nib
    import numpy as np
    rows, work = [], tempfile.mkdtemp(prefix="volumina-surfaces-")
    try:
        for n in (int(v) for v in args.sizes.split(",")):
            for count in (int(v) for v in args.structures.split(",")):
                labels = label_map(n, count)
                src = os.path.join(work, f"labels_{n}_{count}.nii.gz")
                nib.save(nib.Nifti1Image(labels.transpose(2, 1, 0), np.diag([0.7, 0.7, 0.7, 1.0])), src)
                vtk_s, vtk_tris = vtk_surface_nets(labels)
                mesh_s = volumina_meshing(labels)
                size = labels.nbytes
                del labels
                out = os.path.join(work, "out")
                cache = os.path.join(work, "cache")
                seconds, rss, log = run(["surfaces", "--input", src, "--labels", src, "--max-voxels", str(n ** 3),
                                         "--out", out], cache)
                tris = sum(int(t) for t in re.findall(r": (\d+) triangles", log))
                made = len(re.findall(r": \d+ triangles", log))
                row = {"voxels": n ** 3, "structures": count, "made": made, "triangles": tris,
                       "seconds": round(seconds, 2), "vtk_seconds": round(vtk_s, 3), "vtk_triangles": vtk_tris,
                       "over_vtk": round(seconds / vtk_s, 2),
                       "meshing_seconds": round(mesh_s, 2), "meshing_over_vtk": round(mesh_s / vtk_s, 2),
                       "peak_rss_gb": round(rss / 2**30, 3), "peak_over_map": round(rss / size, 2)}
                rows.append(row)
                print(json.dumps(row), flush=True)
                shutil.rmtree(out, ignore_errors=True)
                shutil.rmtree(cache, ignore_errors=True)
                os.remove(src)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"rows": rows, "cores": os.cpu_count()}, f, indent=1)
    table = ["| voxels | structures | triangles | whole command s | meshing s | VTK SurfaceNets3D s "
             "| meshing / VTK | peak GB | peak / map's bytes |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        table.append(f"| {round(r['voxels'] ** (1 / 3))}^3 | {r['made']} of {r['structures']} | {r['triangles']:,} "
                     f"| {r['seconds']:.1f} | {r['meshing_seconds']:.1f} | {r['vtk_seconds']:.2f} "
                     f"| {r['meshing_over_vtk']:.0f} | {r['peak_rss_gb']:.2f} | {r['peak_over_map']:.1f} |")
    text = "\n".join(table)
    print(text)
    if not args.no_write_md:
        mem = os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE") / 2**30
        replace_section(os.path.join(ROOT, "BENCHMARKS.md"), "Surfaces of label maps (`bench/bench_surfaces.py`)",
                        f"""Whole command lines (`surfaces --input MAP --labels MAP --out DIR`: each structure's
STL checked closed, and all of them as .glb, .obj and .ply; default smoothing, 10 Taubin
iterations), each a fresh process with an empty cache, Blender's start, reading the map and the
files included; the map a uint8 NIfTI of ellipsoids on a lattice (0.7 mm voxels). *Meshing*
is core/surfaces.py `structure_surfaces` alone on the same array in the bench's process
(every structure's smoothed mask meshed by OpenVDB and Taubin-smoothed, no files). Baseline
in the same run: VTK's vtkSurfaceNets3D on the same array (every label in one pass,
unsmoothed), a multi-label extractor that answers the voxel-faithful question at memory speed;
Volumina's surfaces cost more per structure for sub-voxel placement and smoothing that keeps
the volume. Each structure is meshed
on its own box (its smoothed mask), so memory is the map plus one structure's box and the
meshes, whatever the count. {os.cpu_count()} cores, {mem:.0f} GiB; run {time.strftime('%Y-%m-%d')}.

{text}
""")
    return 0


if __name__ == "__main__":
    sys.exit(main())
