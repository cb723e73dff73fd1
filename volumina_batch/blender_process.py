"""A worker's Blender: one process that imports bpy and registers Volumina once, then runs
command lines one after another, each from Blender's factory startup (as a fresh
``./volumina.sh`` run starts), through the command line's own ``execute``.

Why a process of its own: bpy's context belongs to the main thread (from another thread
``bpy.context`` has no scene and ``read_factory_settings`` crashes), and dask runs tasks in
a worker's executor threads, its main thread being the event loop. So each dask worker
keeps this process (volumina_batch/worker.py) and hands it command lines over a pipe.

Protocol: one JSON request per line on stdin ({"argv", "cwd"}), one JSON reply per line
on the original stdout ({"code", "error", "paths", "frames", "fps", "seconds"}); everything
Blender and Volumina print goes to stderr (the worker's log). The process exits when stdin
closes or when its parent (the worker) is gone, so a killed worker leaves no Blender behind.
"""
from __future__ import annotations

import json
import os
import sys
import threading
import time


def _watch_parent(parent: int) -> None:
    while True:
        time.sleep(0.5)
        if os.getppid() != parent:
            os._exit(3)


def main() -> int:
    replies = os.fdopen(os.dup(1), "w", buffering=1)
    os.dup2(2, 1)                 # Blender's own prints (C code writes to fd 1) go to the log
    threading.Thread(target=_watch_parent, args=(os.getppid(),), daemon=True).start()
    sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    import bpy  # noqa: F401 -- imported once for every task this process runs

    import volumina
    from volumina import cli
    volumina.register()
    replies.write(json.dumps({"ready": os.getpid()}) + "\n")
    for line in sys.stdin:
        request = json.loads(line)
        t = time.time()
        bpy.ops.wm.read_factory_settings()        # every task starts as a fresh run does
        os.chdir(request["cwd"])
        code, outcome, error = cli.execute(request["argv"])
        print(f"volumina batch: {' '.join(request['argv'])} -> {code} {error or ''}", file=sys.stderr, flush=True)
        reply = {"code": code, "error": error, "seconds": time.time() - t}
        if outcome is not None:
            reply.update(paths=outcome.paths, frames=outcome.frames, fps=outcome.fps)
        replies.write(json.dumps(reply) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
