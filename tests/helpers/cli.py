"""Running Volumina's command line in a fresh Python, as a user would."""
import os
import subprocess
import sys
import tempfile

from .paths import CLI

# Runs the command in its arguments and writes its peak resident memory (bytes) to the file
# named by the first: the child's own ru_maxrss, not that of the test process's other children.
_PEAK = ("import resource, subprocess, sys\n"
         "rc = subprocess.run(sys.argv[2:]).returncode\n"
         "open(sys.argv[1], 'w').write(str(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss * 1024))\n"
         "sys.exit(rc)\n")


def cli_command(*args):
    return [sys.executable, CLI, *map(str, args)]


def cli_env(cache=None, env=None):
    e = {**os.environ, **(env or {})}
    if cache:
        e["VOLUMINA_CACHE"] = str(cache)
    return e


def run_cli(*args, cache=None, timeout=900, env=None, cwd=None):
    """subprocess.CompletedProcess of ``python tools/cli.py ARGS`` (text output)."""
    return subprocess.run(cli_command(*args), capture_output=True, text=True, timeout=timeout,
                          env=cli_env(cache, env), cwd=cwd)


def run_cli_peak(*args, cache=None, timeout=900, env=None):
    """(CompletedProcess, peak resident memory in bytes) of ``python tools/cli.py ARGS``."""
    with tempfile.NamedTemporaryFile("r", suffix=".peak") as peak:
        done = subprocess.run([sys.executable, "-c", _PEAK, peak.name, *cli_command(*args)], capture_output=True,
                              text=True, timeout=timeout, env=cli_env(cache, env))
        return done, int(peak.read() or 0)
