"""A long fuzzing run of every parser (tests/core/test_fuzz.py with many more examples than
CI's 150 per parser): any input must give a result or a VoluminaError, never another
exception. Writes the count per parser, the time and the outcome to BENCHMARKS.md.

    ./volumina.sh bench fuzz [EXAMPLES]     (default 5000 per parser)
"""
from __future__ import annotations

import os
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from measure import ROOT, replace_section  # noqa: E402


def main(argv) -> int:
    examples = int(argv[0]) if argv else 5000
    env = {**os.environ, "FUZZ_EXAMPLES": str(examples)}
    t = time.time()
    done = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "--junit-xml",
                           os.path.join(ROOT, ".fuzz.xml"), os.path.join(ROOT, "tests", "core", "test_fuzz.py")],
                          env=env, cwd=ROOT)
    tests = _count(os.path.join(ROOT, ".fuzz.xml"))
    outcome = ("no input gave an exception other than VoluminaError" if done.returncode == 0
               else "FAILED: see the run's output")
    line = (f"{examples} examples for each of {tests} fuzz tests (`tests/core/test_fuzz.py`, "
            f"hypothesis), {time.time() - t:.0f} s on this machine: {outcome}.")
    print(f"fuzz: {line}")
    if done.returncode == 0:
        replace_section(os.path.join(ROOT, "BENCHMARKS.md"), "Fuzzing (`bench/bench_fuzz.py`)",
                        line + " CI runs 150 per parser.")
    return done.returncode


def _count(xml_path: str) -> int:
    try:
        with open(xml_path) as f:
            text = f.read()
        os.remove(xml_path)
    except OSError:
        return 0
    return text.count("<testcase ")


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
