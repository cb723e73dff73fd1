"""Shared benchmark plumbing: each measurement runs in a fresh child process, which reports
its time and the growth of its peak resident set (VmHWM, reset through
/proc/self/clear_refs once the inputs are ready) as JSON on its last line."""
from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)   # the package volumina


def rss_kb(field: str) -> int:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(field + ":"):
                return int(line.split()[1])
    return 0


def reset_peak() -> None:
    with open("/proc/self/clear_refs", "w") as f:
        f.write("5")


def timed(fn) -> dict:
    """Run ``fn`` once; return seconds and peak memory growth in bytes."""
    reset_peak()
    before = rss_kb("VmRSS")
    t = time.perf_counter()
    fn()
    seconds = time.perf_counter() - t
    return {"seconds": seconds, "peak_bytes": (rss_kb("VmHWM") - before) * 1024}


def run_child(script: str, args: list[str], repeat: int) -> dict:
    """Median time and largest peak over ``repeat`` fresh runs of ``script --child args``."""
    runs = []
    for _ in range(repeat):
        r = subprocess.run([sys.executable, script, "--child", *args], capture_output=True,
                           text=True, check=True)
        runs.append(json.loads(r.stdout.strip().splitlines()[-1]))
    out = dict(runs[0])
    out["seconds"] = statistics.median(x["seconds"] for x in runs)
    out["peak_bytes"] = max(x["peak_bytes"] for x in runs)
    return out


def replace_section(path: str, title: str, body: str) -> None:
    """Write ``body`` under '## title' in BENCHMARKS.md, keeping the other sections."""
    text = open(path).read() if os.path.isfile(path) else "# Benchmarks\n"
    head = f"## {title}"
    parts = text.split("\n## ")
    kept = [p for p in parts[1:] if not ("## " + p).startswith(head)]
    new = parts[0].rstrip() + "\n\n" + "\n\n".join("## " + p.strip() for p in kept)
    new = new.rstrip() + f"\n\n{head}\n\n{body.strip()}\n"
    with open(path, "w") as f:
        f.write(new.replace("\n\n\n", "\n\n"))
