"""Benchmark: 8 Cycles frames at 128 px (a turntable of the CT head, the phantom without it)
rendered serially in one process (``render --turntable 8``) and by ``batch`` (one task per
frame) on a LocalCluster of 2 and of 1 worker, in one run; the 1-worker batch gives the
cluster's overhead: its start (workers up, Blender imported in each) and the cost per task
beyond the render itself. Every run writes into a fresh folder with a warm grid cache.

    ./volumina.sh bench batch [--frames 8] [--size 128] [--samples 16 128] [--no-write-md]
"""
from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from measure import ROOT, replace_section  # noqa: E402

CLI, BATCH = os.path.join(ROOT, "tools", "cli.py"), os.path.join(ROOT, "tools", "batch.py")


def timed(cmd, cwd, env) -> tuple[float, str]:
    t = time.perf_counter()
    done = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True)
    if done.returncode != 0:
        sys.exit(f"bench batch: {' '.join(cmd)} failed:\n{done.stderr[-2000:]}")
    return time.perf_counter() - t, done.stdout + done.stderr


def measure(work, env, frames, size, samples) -> tuple[list, str]:
    render = ["render", "--sample", "ct-head", "--engine", "cycles", "--size", str(size),
              "--samples", str(samples), "--turntable", str(frames)]
    timed([sys.executable, CLI, *render, "--out", os.path.join(work, "warm")], work, env)   # grids cached
    runs = {}
    for name in ("serial", "batch-2", "batch-1"):
        out = os.path.join(work, f"{name}-{samples}")
        os.makedirs(out)
        if name == "serial":
            runs[name] = timed([sys.executable, CLI, *render, "--out", "frames"], out, env)
            continue
        with open(os.path.join(out, "jobs.json"), "w") as f:
            json.dump([" ".join([*render, "--out", "frames"])], f)
        runs[name] = timed([sys.executable, BATCH, "jobs.json", "--workers", name[-1], "--summary", "s.json"],
                           out, env)
        with open(os.path.join(out, "s.json")) as f:
            runs[name] += (json.load(f)["jobs"][0],)
    serial = runs["serial"][0]
    one_render = float(re.search(r"in ([0-9.]+) s", runs["serial"][1]).group(1)) / frames
    b1, b2 = runs["batch-1"], runs["batch-2"]
    # batch-1's wall time = start-up + per task (render + overhead); its summary has the tasks' own seconds
    task_seconds = b1[2]["seconds"] / frames
    rows = [f"| {samples} | serial, one process (`render --turntable {frames}`) | {serial:.1f} | 1.00x |",
            f"| {samples} | `batch --workers 2` ({frames} frame tasks) | {b2[0]:.1f} | {serial / b2[0]:.2f}x |",
            f"| {samples} | `batch --workers 1` | {b1[0]:.1f} | {serial / b1[0]:.2f}x |"]
    note = (f"{samples} samples: {one_render:.2f} s per frame in the serial run (its turntable time / frames), "
            f"{task_seconds:.2f} s per task in a worker's Blender (factory reset, study read from the cache, "
            f"framing, render, write): {task_seconds - one_render:.2f} s per task beside it (differences under "
            f"~0.3 s are this machine's noise, which is ±15% between runs); the cluster's start and end (workers "
            f"up, Blender imported in each, frames moved) {b1[0] - b1[2]['seconds']:.1f} s.")
    return rows, note


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--frames", type=int, default=8)
    p.add_argument("--size", type=int, default=128)
    p.add_argument("--samples", type=int, nargs="+", default=[16, 128])
    p.add_argument("--no-write-md", action="store_true")
    args = p.parse_args()
    work = tempfile.mkdtemp(prefix="volumina-bench-batch-")
    env = {**os.environ, "VOLUMINA_CACHE": os.path.join(work, "cache")}
    lines, notes = ["| samples | run | wall s | vs serial |", "|---|---|---|---|"], []
    for samples in args.samples:
        rows, note = measure(work, env, args.frames, args.size, samples)
        lines += rows
        notes.append(note)
        print("\n".join(rows), flush=True)
    body = (f"{args.frames} Cycles frames of the CT head turntable at {args.size} px; {os.cpu_count()} cores; "
            f"grids cached beforehand; run {time.strftime('%Y-%m-%d')}.\n\n" + "\n".join(lines) + "\n\n"
            + "\n".join(f"- {n}" for n in notes) + "\n\n"
            "What limits the speed-up on this machine: Cycles already renders each frame on both cores in the "
            "serial run, so two workers only split the same two cores between them, and each task pays the "
            "overhead that the single process pays once (and the cluster its start). The batch pays off with "
            "more machines than one, and with frames long beside that overhead.")
    print(body)
    if not args.no_write_md:
        replace_section(os.path.join(ROOT, "BENCHMARKS.md"), "Batches on a cluster (`bench/bench_batch.py`)", body)
    return 0


if __name__ == "__main__":
    sys.exit(main())
