"""The dask side of a worker: a worker plugin that keeps one Blender process
(blender_process.py) for the worker's life, and the task function that hands it a command
line. A task whose Blender dies (killed, out of memory, a crash) raises BlenderDied, which
the runner retries elsewhere; a command that fails on its own is a reply, never retried
(it would fail the same way again)."""
from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import tempfile
import threading

from distributed import WorkerPlugin, get_worker

PLUGIN = "volumina-blender"
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


class BlenderDied(RuntimeError):
    """The worker's Blender process ended while it ran a task."""


class BlenderProcess(WorkerPlugin):
    name = PLUGIN

    def setup(self, worker):             # (on the worker: nothing unpicklable is made on the client)
        self.proc, self.log, self.lock = None, None, threading.Lock()
        self.worker_name = f"{socket.gethostname()}/{worker.name}"
        self.start()                    # bpy imported as the worker starts, not in its first task

    def teardown(self, worker):
        self.stop()

    def start(self):
        fd, self.log = tempfile.mkstemp(prefix="volumina-blender-", suffix=".log")
        env = {**os.environ, "PYTHONUNBUFFERED": "1"}
        with os.fdopen(fd, "wb") as log:
            self.proc = subprocess.Popen([sys.executable, "-m", "volumina_batch.blender_process"], cwd=ROOT, env=env,
                                         stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=log)
        ready = self.proc.stdout.readline()
        if not ready:
            self.proc.wait()
            raise BlenderDied(f"Blender did not start on {self.worker_name}: {self.last_log_line()}")

    def stop(self):
        if self.proc is not None and self.proc.poll() is None:
            self.proc.stdin.close()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        if self.log and os.path.exists(self.log):
            os.remove(self.log)
        self.proc = None

    def last_log_line(self) -> str:
        try:
            with open(self.log, "rb") as f:
                lines = [x for x in f.read()[-4000:].decode("utf-8", "replace").splitlines() if x.strip()]
        except OSError:
            lines = []
        return lines[-1] if lines else "(no output)"

    def run(self, argv, cwd: str) -> dict:
        with self.lock:             # one command at a time in one Blender
            if self.proc is None or self.proc.poll() is not None:
                self.stop()
                self.start()
            pid = self.proc.pid
            try:
                self.proc.stdin.write((json.dumps({"argv": list(argv), "cwd": cwd}) + "\n").encode())
                self.proc.stdin.flush()
                line = self.proc.stdout.readline()
            except (BrokenPipeError, OSError):
                line = b""
            if not line:
                code = self.proc.wait()
                why = f"signal {-code}" if code < 0 else f"exit status {code}"
                raise BlenderDied(f"Blender (pid {pid}) on {self.worker_name} ended ({why}) while running it; "
                                  f"last output: {self.last_log_line()}")
            reply = json.loads(line)
            reply["worker"] = self.worker_name
            return reply


def run_command(argv, cwd: str) -> dict:
    """A dask task: run the Volumina command line ``argv`` in this worker's Blender."""
    return get_worker().plugins[PLUGIN].run(argv, cwd)
