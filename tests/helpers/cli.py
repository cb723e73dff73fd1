"""Running Volumina's command line in a fresh Python, as a user would."""
import os
import subprocess
import sys

from .paths import CLI


def run_cli(*args, cache=None, timeout=900, env=None, cwd=None):
    """subprocess.CompletedProcess of ``python tools/cli.py ARGS`` (text output)."""
    e = {**os.environ, **(env or {})}
    if cache:
        e["VOLUMINA_CACHE"] = str(cache)
    return subprocess.run([sys.executable, CLI, *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, env=e, cwd=cwd)
