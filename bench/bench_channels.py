"""Benchmark: multichannel studies. uint16 NRRD studies of 256^3 and 512^3 voxels with 1 to 4
channels (each channel its own noisy structures in an exactly-zero background, about a fifth
of the box each), rendered by the command line with no size option in Cycles (4 samples, 64
px) and Volumina's GPU caster (64 px), each run a fresh process with an empty cache.

Rows: voxels, channels, engine, the grid the study got, seconds for the whole command
(Blender's start included), peak resident memory of the process and its ratio to the one-
channel study's of the same size and engine. Writes the table to BENCHMARKS.md.

    ./volumina.sh bench channels [--sizes 256,512] [--channels 1,2,3,4] [--json OUT] [--no-write-md]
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
from bench_scale import ENGINES, run  # noqa: E402
from measure import ROOT, replace_section  # noqa: E402


def study(path: str, n: int, channels: int) -> None:
    """A raw NRRD of ``channels`` x n^3 uint16 (the channel axis slowest, 'list'), written
    slab by slab: channel k holds noisy spheres (1000 +- 40) on a lattice of its own."""
    import numpy as np
    rng = np.random.default_rng(0)
    sizes = f"{n} {n} {n}" + (f" {channels}" if channels > 1 else "")
    kinds = "domain domain domain" + (" list" if channels > 1 else "")
    head = (f"NRRD0004\ntype: uint16\ndimension: {3 + (channels > 1)}\nsizes: {sizes}\nkinds: {kinds}\n"
            "space: left-posterior-superior\nspace directions: (0.5,0,0) (0,0.5,0) (0,0,0.5)"
            + (" none" if channels > 1 else "") + "\nendian: little\nencoding: raw\n\n")
    y, x = np.mgrid[0:n, 0:n].astype(np.float32) / n
    with open(path, "wb") as f:
        f.write(head.encode())
        for k in range(channels):
            cx, cy = 0.3 + 0.4 * (k % 2), 0.3 + 0.4 * (k // 2 % 2)
            for z in range(n):
                zz = z / n
                r = np.sqrt((x - cx) ** 2 + (y - cy) ** 2 + (zz - 0.5) ** 2)
                inside = r < 0.25
                sl = np.zeros((n, n), np.uint16)
                sl[inside] = np.clip(rng.normal(1000, 40, int(inside.sum())), 1, 65535).astype(np.uint16)
                f.write(sl.tobytes())


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--sizes", default="256,512")
    p.add_argument("--channels", default="1,2,3,4")
    p.add_argument("--json", metavar="OUT")
    p.add_argument("--no-write-md", action="store_true")
    args = p.parse_args()
    rows, work = [], tempfile.mkdtemp(prefix="volumina-channels-")
    try:
        for n in (int(v) for v in args.sizes.split(",")):
            base = {}
            for c in (int(v) for v in args.channels.split(",")):
                src = os.path.join(work, f"study_{n}_{c}.nrrd")
                study(src, n, c)
                for engine, extra in ENGINES.items():
                    cache = os.path.join(work, f"cache_{n}_{c}_{engine}")
                    seconds, rss, log = run(["render", "--input", src, "--engine", engine, *extra,
                                             "--out", os.path.join(work, "out.png")], cache)
                    got = re.search(r"\((\d+), (\d+), (\d+)\) voxels", log)
                    base.setdefault(engine, rss)
                    row = {"voxels": n ** 3, "channels": c, "engine": engine,
                           "grid": "x".join(got.groups()) if got else "?", "seconds": round(seconds, 2),
                           "peak_rss_gb": round(rss / 2**30, 3), "over_one_channel": round(rss / base[engine], 2)}
                    rows.append(row)
                    print(json.dumps(row), flush=True)
                    shutil.rmtree(cache, ignore_errors=True)
                os.remove(src)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"rows": rows, "cores": os.cpu_count()}, f, indent=1)
    table = ["| voxels | channels | engine | grid | seconds | peak GB | peak / one channel's |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        table.append(f"| {round(r['voxels'] ** (1 / 3))}^3 | {r['channels']} | {r['engine']} | {r['grid']} "
                     f"| {r['seconds']:.1f} | {r['peak_rss_gb']:.2f} | {r['over_one_channel']:.2f} |")
    text = "\n".join(table)
    print(text)
    if not args.no_write_md:
        mem = os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE") / 2**30
        replace_section(os.path.join(ROOT, "BENCHMARKS.md"), "Multichannel studies (`bench/bench_channels.py`)",
                        f"""Whole command lines (`render --input study.nrrd --engine E`, no size option: Cycles at
4 samples and 64 px, the GPU caster at 64 px), each in a fresh process with an empty cache,
Blender's start included; the source a raw uint16 NRRD with 1 to 4 channels (the channel
axis a 'list'), each channel noisy spheres filling about a fifth of the box in an exactly-zero
background. Every channel is a grid of its own in the study's .vdb (the first shares the
'value' grid) and the channels share the voxel budget (the GPU caster's grid shrinks with
more channels). Peak is the process's resident memory; its ratio is to the one-channel
study's of the same size and engine. {os.cpu_count()} cores, {mem:.0f} GiB; run
{time.strftime('%Y-%m-%d')}.

{text}
""")
    return 0


if __name__ == "__main__":
    sys.exit(main())
