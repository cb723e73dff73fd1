"""Run a batch of Volumina command lines on a dask cluster:
``python tools/batch.py JOBS [--workers N | --scheduler ADDRESS] [--retries K] [--summary OUT.json]``
(see volumina_batch/runner.py)."""
import os
import sys

# (also what dask's spawned worker processes run first: the repository on their path, nothing imported)
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def main() -> int:
    from volumina_batch.runner import main as run
    return run(sys.argv[1:])


if __name__ == "__main__":
    sys.exit(main())
