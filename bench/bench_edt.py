"""Benchmark: the exact distance to an iso-surface (two exact Euclidean distance transforms,
core/distance.py) with the compiled `edt` package and with Volumina's NumPy passes, on the
CT head and the 512^3 phantom, in the same run; the two results are compared too.

    ./volumina.sh bench edt [--repeat 3] [--size 512] [--no-write-md]
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from measure import ROOT, replace_section  # noqa: E402


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--size", type=int, default=512)
    p.add_argument("--no-write-md", action="store_true")
    args = p.parse_args()
    import numpy as np

    from volumina.core import distance, edt
    from volumina.core.io import ct_head_phantom
    from volumina.core.io.inv3 import read_inv3
    from volumina.core.io.samples import ct_head_path
    if edt.compiled_edt is None:
        print("bench edt: the `edt` package is not installed (pip install edt)", file=sys.stderr)
        return 2
    compiled = edt.compiled_edt
    cases = ([("ct-head", read_inv3(ct_head_path()))] if ct_head_path() else []) + \
        [(f"phantom-{args.size}", ct_head_phantom(args.size))]
    lines = ["| study | edt package: s | NumPy passes: s | speed-up | largest difference (mm) |",
             "|---|---|---|---|---|"]
    for name, vol in cases:
        times, results = {}, {}
        for _ in range(args.repeat):                 # interleaved rounds
            for path in ("edt", "numpy"):
                edt.compiled_edt = compiled if path == "edt" else None
                t = time.perf_counter()
                results[path] = distance.distance_to_isosurface(vol, 300.0)
                times.setdefault(path, []).append(time.perf_counter() - t)
        edt.compiled_edt = compiled
        a, b = (statistics.median(times[k]) for k in ("edt", "numpy"))
        diff = float(np.abs(results["edt"] - results["numpy"]).max())
        lines.append(f"| {name} ({' x '.join(map(str, vol.shape))}) | {a:.2f} | {b:.2f} | {b / a:.2f}x | {diff:.1e} |")
        print(lines[-1], flush=True)
    body = (f"Distance to the 300 HU iso-surface (two exact EDTs and the signed combination), `edt` "
            f"{getattr(compiled, '__version__', '')} against core/edt.py's NumPy passes; median of {args.repeat} "
            f"interleaved runs; {os.cpu_count()} cores; run {time.strftime('%Y-%m-%d')}.\n\n" + "\n".join(lines))
    print(body)
    if not args.no_write_md:
        replace_section(os.path.join(ROOT, "BENCHMARKS.md"), "Exact distance transforms (`bench/bench_edt.py`)",
                        body)
    return 0


if __name__ == "__main__":
    sys.exit(main())
