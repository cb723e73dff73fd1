"""Benchmark: study -> grids -> .vdb, against the bare OpenVDB copy-and-write of the same
voxels as one float32 array, and against BioxelNodes' path on the same study (its read ->
scipy.ndimage.zoom -> float32 + offset -> copyFromArray + write; scipy is a benchmark-only
dependency), all timed in the same run on the same machine.

Each measurement runs in a fresh child process so peak memory is its own: the peak resident
set (VmHWM, reset through /proc/self/clear_refs after the study is loaded) minus the resident
set before the step, in units of one float32 copy of the volume. Times are the median of
--repeat runs. Writes the table to BENCHMARKS.md.

    ./volumina.sh bench ingest [--repeat 3] [--size 512] [--json OUT] [--no-write-md]
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from measure import ROOT, replace_section, run_child, timed  # noqa: E402


def child(case: str, mode: str, size: int) -> dict:
    import bpy
    bpy.utils.expose_bundled_modules()
    import numpy as np
    import openvdb

    from volumina.core import vdb
    from volumina.core.io import ct_head_phantom
    from volumina.core.io.inv3 import read_inv3
    from volumina.core.io.samples import ct_head_path
    vol = read_inv3(ct_head_path()) if case == "ct-head" else ct_head_phantom(size)
    data = vol.data.astype(np.float32) if mode == "bare" else vol.data  # bare starts from float32
    # the grids ingest writes: the values and each segmentation mask the study has
    masks = [m.astype(np.float32) for m in vol.labels.values()] if mode == "bare" else []
    out = tempfile.mkdtemp(prefix="volumina-bench-")

    def bare():
        grids = []
        for arr in (data, *masks):
            grid = openvdb.FloatGrid()
            grid.copyFromArray(arr)
            grids.append(grid)
        openvdb.write(os.path.join(out, "bare.vdb"), grids)

    def bioxel():      # BioxelNodes' import: resample (here to the same grid), float32 from 0, write
        import scipy.ndimage
        zoomed = scipy.ndimage.zoom(vol.data, 1.0, order=1)
        values = zoomed.astype(np.float32)
        values -= values.min()
        grid = openvdb.FloatGrid()
        grid.copyFromArray(values)
        openvdb.write(os.path.join(out, "bioxel.vdb"), [grid])

    steps = {"bare": bare, "bioxel": bioxel, "ingest": lambda: vdb.write_study(vol, out)}
    result = timed(steps[mode])
    size_bytes = sum(os.path.getsize(os.path.join(out, f)) for f in os.listdir(out))
    for f in os.listdir(out):
        os.remove(os.path.join(out, f))
    os.rmdir(out)
    n = int(np.prod(vol.shape))
    return {**result, "peak_copies": result["peak_bytes"] / (4 * n), "voxels": n,
            "shape": list(vol.shape), "dtype": str(vol.data.dtype), "file_mb": size_bytes / 2**20}


def _median(runs: list) -> dict:
    out = dict(runs[0])
    out["seconds"] = statistics.median(r["seconds"] for r in runs)
    out["peak_copies"] = max(r["peak_copies"] for r in runs)
    return out


def measure(case, mode, size, repeat):
    out = run_child(__file__, [case, mode, str(size)], repeat)
    out["peak_copies"] = out["peak_bytes"] / (4 * out["voxels"])
    return out


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--child", nargs=3)
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--size", type=int, default=512)
    p.add_argument("--json", metavar="OUT")
    p.add_argument("--no-write-md", action="store_true")
    args = p.parse_args()
    if args.child:
        case, mode, size = args.child
        print(json.dumps(child(case, mode, int(size))))
        return 0
    from volumina.core.io.samples import ct_head_path
    cases = (["ct-head"] if ct_head_path() else []) + [f"phantom-{args.size}"]
    rows = []
    for case in cases:
        name = "ct-head" if case == "ct-head" else "phantom"
        got = {}
        for _ in range(args.repeat):             # interleaved: each round times all three
            for mode in ("bare", "ingest", "bioxel"):
                got.setdefault(mode, []).append(measure(name, mode, args.size, 1))
        bare, ours, bio = (_median(got[m]) for m in ("bare", "ingest", "bioxel"))
        rows.append((case, bare, ours, bio))
        print(f"{case}: bare {bare['seconds']:.2f} s, ingest {ours['seconds']:.2f} s, bioxel {bio['seconds']:.2f} s, "
              f"ratio {ours['seconds'] / bare['seconds']:.2f}, peak {ours['peak_copies']:.2f} copies", flush=True)
    lines = [
        "| study | voxels (dtype) | bare write: Mvox/s | ingest: Mvox/s | ingest / bare (time) "
        "| BioxelNodes' path / ingest (time) | peak memory, float32 copies: bare / ingest / BioxelNodes "
        "| files MB: bare / ingest |",
        "|---|---|---|---|---|---|---|---|"]
    for case, bare, ours, bio in rows:
        lines.append(
            f"| {case} | {' x '.join(map(str, ours['shape']))} ({ours['dtype']}) "
            f"| {bare['voxels'] / bare['seconds'] / 1e6:.0f} | {ours['voxels'] / ours['seconds'] / 1e6:.0f} "
            f"| {ours['seconds'] / bare['seconds']:.2f} | {bio['seconds'] / ours['seconds']:.2f} "
            f"| {bare['peak_copies']:.2f} / {ours['peak_copies']:.2f} / {bio['peak_copies']:.2f} "
            f"| {bare['file_mb']:.0f} / {ours['file_mb']:.0f} |")
    table = "\n".join(lines)
    print(table)
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"rows": [{"study": case, "ratio_to_bare": ours["seconds"] / bare["seconds"],
                                 "peak_copies": ours["peak_copies"],
                                 "bioxel_over_ingest": bio["seconds"] / ours["seconds"],
                                 "file_ratio_to_bare": ours["file_mb"] / bare["file_mb"]}
                                for case, bare, ours, bio in rows], "repeat": args.repeat}, f, indent=1)
    if not args.no_write_md:
        write_md(table, args.repeat)
    return 0


def write_md(table: str, repeat: int) -> None:
    body = f"""Baseline, timed in the same run: the bare OpenVDB `copyFromArray` + `write` of the
same voxels already as float32 arrays, one grid each: the values and, where the study has
segmentation masks (the CT head's two InVesalius masks), each mask, as ingest writes them.
Ingest is `core.vdb.write_study`: from the study's own dtype, one `value` grid (the data minus
its minimum, so the background is 0; the material adds the minimum back and maps values in
their own units), converted and copied in slabs along z, each mask as its own grid from its
box of non-zero voxels, written atomically. BioxelNodes' path (values only: it has no masks):
`scipy.ndimage.zoom` (to the same grid, order 1), float32, minus the minimum, one grid,
written. Peak memory is the growth of the process's peak resident set during the step, in
float32 copies of the volume (the study itself is already in memory and not counted). Each
figure is the median of {repeat} interleaved rounds, each measurement in a fresh process;
{os.cpu_count()} cores; run {time.strftime('%Y-%m-%d')}.

{table}
"""
    replace_section(os.path.join(ROOT, "BENCHMARKS.md"),
                    "Ingest: study -> grids -> .vdb (`bench/bench_ingest.py`)", body)


if __name__ == "__main__":
    sys.exit(main())
