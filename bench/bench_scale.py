"""Benchmark: studies at their full size. uint16 phantoms of 256^3, 512^3 and 1024 x 1024 x 512
voxels with realistic content (an air background, exactly the minimum, around a body of
noisy soft tissue and a noisy bone shell: about half of the box is air) rendered by the
command line with no size option in Cycles (4 samples) and in Volumina's GPU caster (64
px), each run a fresh process: cold (an empty cache), then warm (the same command again).

Rows: voxels, source, engine, the grid the study got, cold seconds for the whole command
(Blender's start included), peak resident memory of the process, bytes per voxel of the
source's grid, the cache's size, warm over cold. Writes the table to BENCHMARKS.md.

    ./volumina.sh bench scale [--sizes 256,512,1024x1024x512] [--json OUT] [--no-write-md]
"""
from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from measure import ROOT, replace_section  # noqa: E402

CLI = os.path.join(ROOT, "tools", "cli.py")
ENGINES = {"cycles": ["--samples", "4", "--size", "64"], "volumina-gpu": ["--size", "64"]}
PEAK = ("import resource, subprocess, sys\n"
        "rc = subprocess.run(sys.argv[2:]).returncode\n"
        "open(sys.argv[1], 'w').write(str(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss * 1024))\n"
        "sys.exit(rc)\n")


def phantom(path: str, shape) -> None:
    """A uint16 NIfTI (uncompressed) of ``shape`` (z, y, x), written slab by slab: air 0
    around an ellipsoid body of soft tissue (1000 +- 40) with a bone shell (2000 +- 80)."""
    import nibabel as nib
    import numpy as np
    nz, ny, nx = shape
    hdr = nib.Nifti1Header()
    hdr.set_data_shape((nx, ny, nz))
    hdr.set_data_dtype(np.uint16)
    hdr.set_zooms((0.5, 0.5, 0.5))
    hdr.set_sform(np.diag([0.5, 0.5, 0.5, 1.0]), code=1)
    hdr["vox_offset"] = 352
    rng = np.random.default_rng(0)
    y, x = np.mgrid[0:ny, 0:nx]
    with open(path, "wb") as f:
        f.write(hdr.binaryblock + b"\0" * 4)
        for z in range(nz):
            # an ellipsoid of semi-axes 0.49 of the box: about 49 % of it is body
            r = (((z - nz / 2) / (0.49 * nz)) ** 2 + ((y - ny / 2) / (0.49 * ny)) ** 2
                 + ((x - nx / 2) / (0.49 * nx)) ** 2)
            sl = np.zeros((ny, nx), np.uint16)
            body = r < 1.0
            sl[body] = np.clip(rng.normal(1000, 40, int(body.sum())), 1, 65535).astype(np.uint16)
            shell = (r > 0.8) & body
            sl[shell] = np.clip(rng.normal(2000, 80, int(shell.sum())), 1, 65535).astype(np.uint16)
            f.write(sl.tobytes())


def run(args, cache) -> tuple[float, int, str]:
    """(seconds, peak resident bytes, output) of one command line in a fresh process."""
    with tempfile.NamedTemporaryFile("r", suffix=".peak") as peak:
        t = time.perf_counter()
        done = subprocess.run([sys.executable, "-c", PEAK, peak.name, sys.executable, CLI, *args],
                              env={**os.environ, "VOLUMINA_CACHE": cache}, capture_output=True, text=True)
        seconds = time.perf_counter() - t
        rss = int(peak.read() or 0)
    log = done.stdout + done.stderr
    if done.returncode:
        raise SystemExit(f"bench scale: {' '.join(args)} failed: {log[-800:]}")
    return seconds, rss, log


def folder_mb(path: str) -> float:
    return sum(os.path.getsize(os.path.join(d, f)) for d, _, fs in os.walk(path) for f in fs) / 2**20


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--sizes", default="256,512,1024x1024x512", help="cubes (N) or XxYxZ shapes, comma-separated")
    p.add_argument("--json", metavar="OUT")
    p.add_argument("--no-write-md", action="store_true")
    args = p.parse_args()
    rows = []
    work = tempfile.mkdtemp(prefix="volumina-scale-")
    try:
        for spec in args.sizes.split(","):
            dims = [int(v) for v in spec.lower().split("x")]         # N, or X x Y x Z
            shape = (dims[0],) * 3 if len(dims) == 1 else (dims[2], dims[1], dims[0])
            src = os.path.join(work, f"phantom_{spec}.nii")
            phantom(src, shape)
            voxels = shape[0] * shape[1] * shape[2]
            for engine, extra in ENGINES.items():
                cache = os.path.join(work, f"cache_{spec}_{engine}")
                cmd = ["render", "--input", src, "--engine", engine, *extra, "--out", os.path.join(work, "out.png")]
                cold, rss, log = run(cmd, cache)
                warm, _, warm_log = run(cmd, cache)
                got = re.search(r"\((\d+), (\d+), (\d+)\) voxels", log)
                grid = "x".join(got.groups()) if got else "?"
                row = {"voxels": voxels, "source": "NIfTI uint16, uncompressed", "engine": engine, "grid": grid,
                       "seconds": round(cold, 2), "peak_rss_gb": round(rss / 2**30, 3),
                       "bytes_per_voxel": round(rss / voxels, 2), "cache_mb": round(folder_mb(cache), 1),
                       "dense_mb": round(voxels * 4 / 2**20, 1), "warm_over_cold": round(warm / cold, 3),
                       "warm_read_from_cache": "read from the cache" in warm_log}
                rows.append(row)
                print(json.dumps(row), flush=True)
                shutil.rmtree(cache, ignore_errors=True)
            os.remove(src)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"rows": rows, "cores": os.cpu_count(),
                       "memory_gb": round(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE") / 2**30, 1)},
                      f, indent=1)
    table = ["| voxels (x, y, z) | engine | grid | cold s | peak GB | bytes / voxel | cache MB (dense float32 MB) "
             "| warm / cold |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        table.append(f"| {r['voxels'] / 1e6:.0f} M | {r['engine']} | {r['grid']} | {r['seconds']:.1f} "
                     f"| {r['peak_rss_gb']:.2f} | {r['bytes_per_voxel']:.2f} "
                     f"| {r['cache_mb']:.0f} ({r['dense_mb']:.0f}) "
                     f"| {r['warm_over_cold']:.2f} |")
    text = "\n".join(table)
    print(text)
    if not args.no_write_md:
        write_md(text)
    return 0


def write_md(table: str) -> None:
    mem = os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE") / 2**30
    body = f"""Whole command lines (`render --input phantom.nii --engine E`, no size option: Cycles at 4
samples and 64 px, the GPU caster at 64 px), each in a fresh process, Blender's start
included; the source a uint16 NIfTI phantom whose body fills about half of the box (air
exactly the minimum; noisy tissue and bone). Peak is the process's peak resident memory;
bytes per voxel divide it by the source's voxels; the cache is the entry's folder against
the dense float32 grid; warm is the same command again with the cache filled (it reads no
source voxel). {os.cpu_count()} cores, {mem:.0f} GiB; run {time.strftime('%Y-%m-%d')}.

{table}

Where the time and memory go (1024 x 1024 x 512 in Cycles; the rows vary by about 10 % from
run to run). The import peaks at about 2.5 GB (the float32 grid beside OpenVDB's sparse tree
as it is written); the render at Blender's own float grid of the active voxels (about 4.2
bytes each) plus Cycles' half-float NanoVDB copy and its conversion. Volumina sets each
volume's clipping to 0: its grids are sparse already, and with Blender's default (0.001)
Cycles deep-copies the whole grid to deactivate the voxels under it before converting, which
measured 6.45 bytes a voxel here instead of 5.1-5.5. A warm run reads and downsamples
nothing: at 512^3 (profiled) it is Blender's and Volumina's start (1.4 s, importing bpy 0.9 s
of it; the readers' libraries are not imported), Blender's read of the cached grid (0.7 s)
and Cycles' conversion and render (1.0 s), about a third of the cold run; those three are
Blender's own, so a warm run cannot go below about 3 s here. The GPU caster builds its
textures and compiles its shader in every run (at 256^3 that is most of the run, so warm is
no faster there). The GPU caster here renders on Mesa's
llvmpipe, whose textures are in main memory: its grid is what keeps its textures and texels
within an eighth of the memory (429^3, 540 x 540 x 270), fitted from the header before any
voxel is read.
"""
    replace_section(os.path.join(ROOT, "BENCHMARKS.md"), "Studies at full size (`bench/bench_scale.py`)", body)


if __name__ == "__main__":
    sys.exit(main())
