"""Ctrl-C during a Blender render. Cycles renders from a Python callback, so the
KeyboardInterrupt lands there: Cycles stops early, Blender prints the traceback, saves the
unfinished image and returns as if all went well. Blender renders go through render()
here, which remembers the interrupt, keeps that traceback off the terminal and raises
KeyboardInterrupt once Blender returns (the CLI then exits 130 and write_atomically drops
the unfinished image). Outside the main thread, or where Ctrl-C is not the Python default
(inside Blender's UI), it is a plain render."""
from __future__ import annotations

import gc
import io
import signal
import sys
import threading

import bpy


def render(**kwargs) -> set:
    """``bpy.ops.render.render(**kwargs)``, cancellable with Ctrl-C."""
    if threading.current_thread() is not threading.main_thread() or \
            signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        return bpy.ops.render.render(**kwargs)
    interrupted = []

    def on_interrupt(signum, frame):
        interrupted.append(signum)
        raise KeyboardInterrupt

    signal.signal(signal.SIGINT, on_interrupt)
    held, sys.stderr = sys.stderr, io.StringIO()
    try:
        result = bpy.ops.render.render(**kwargs)
    finally:
        if interrupted:
            _drop_the_callbacks_error()
        said, sys.stderr = sys.stderr.getvalue(), held
        signal.signal(signal.SIGINT, signal.default_int_handler)
    if interrupted:
        raise KeyboardInterrupt
    if said:
        held.write(said)
    return result


def _drop_the_callbacks_error():
    """Blender's print of the callback's error keeps it in sys.last_*, and with it Cycles'
    engine, whose clean-up then complains: let both go while stderr is still held."""
    for name in ("last_exc", "last_type", "last_value", "last_traceback"):
        if hasattr(sys, name):
            delattr(sys, name)
    gc.collect()
