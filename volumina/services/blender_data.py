"""Making Blender data safely: what a half-finished build made is removed again, and long
steps report progress (the status bar in the UI, a line per step in background mode)."""
from __future__ import annotations

import ctypes
import ctypes.util
import gc
import sys
import time
from contextlib import contextmanager

import bpy

# datablock type -> the collection that owns it
_OWNERS = (("Object", "objects"), ("Volume", "volumes"), ("Mesh", "meshes"), ("Curve", "curves"),
           ("Material", "materials"), ("Image", "images"), ("Camera", "cameras"), ("Light", "lights"),
           ("World", "worlds"), ("Scene", "scenes"), ("NodeTree", "node_groups"))


def remove(block) -> None:
    """Remove one datablock Volumina made; one already gone with its owner is skipped."""
    for kind, where in _OWNERS:
        if isinstance(block, getattr(bpy.types, kind)):
            try:
                getattr(bpy.data, where).remove(block)
            except ReferenceError:
                pass   # already gone with its owner (a material's image, say)
            return


def remove_made(blocks) -> None:
    """Undo a half-finished build: remove ``blocks``, the last made first."""
    for block in reversed(list(blocks)):
        remove(block)


class Made(list):
    """A list of the datablocks a build makes; ``with Made() as made:`` removes them all if
    the block raises, so a failure leaves the file as it was."""

    def __enter__(self):
        return self

    def __exit__(self, kind, value, tb):
        if kind is not None:
            remove_made(self)
        return False


@contextmanager
def progress(wm):
    """The window manager's progress cursor for a long step: begun, ended however the step
    ends; yields the ``progress(fraction, what)`` callback core's long steps take."""
    wm.progress_begin(0.0, 1.0)
    try:
        yield progress_reporter(wm)
    finally:
        wm.progress_end()


REPORT_EVERY_S = 1.0      # background mode prints a step's progress at most this often


def progress_reporter(wm):
    """A ``progress(fraction, what)`` callback for core's long steps: the window manager's
    progress cursor, and in background mode a line at most every second saying what, how
    far and, once it is seconds long, how long it has taken and about how long is left."""
    started: dict = {}
    printed = [0.0]

    def report(fraction, what):
        fraction = min(max(fraction, 0.0), 1.0)
        wm.progress_update(fraction)
        if not bpy.app.background:
            return
        now = time.monotonic()
        t0 = started.setdefault(what, now)
        if fraction < 1.0 and now - printed[0] < REPORT_EVERY_S:
            return
        printed[0] = now
        spent = now - t0
        when = ""
        if spent >= 2.0 and 0.02 < fraction < 1.0:
            when = f" ({spent:.0f} s, about {spent * (1 - fraction) / fraction:.0f} s left)"
        elif spent >= 2.0:
            when = f" ({spent:.0f} s)"
        print(f"volumina: {what} {100 * fraction:.0f}%{when}", flush=True)
    return report


def give_memory_back() -> None:
    """Return what an import freed to the system before Blender loads and renders its grids:
    the reading's arrays and OpenVDB's copy of the grids are gone by then, but the C
    allocator keeps freed pages for reuse (glibc's malloc_trim hands them back), so without
    this they would count twice in the peak of a large study."""
    gc.collect()
    if sys.platform.startswith("linux"):
        try:
            ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6").malloc_trim(0)
        except (OSError, AttributeError):
            pass          # (another C library: nothing to trim)


def blender_filepath(path: str) -> str:
    """``path`` as Blender must be given it to write there: its path templates (Blender 5
    expands ``{...}``; a folder named ``br{x}ce`` would be read as one) escaped by doubling
    the braces. (A leading ``//``, Blender's "beside the .blend", never reaches here: outputs
    are absolute, collapsed by render.check_output; ``#`` is a frame number in a still's file
    name only, and Volumina's temporaries have none.)"""
    return path.replace("{", "{{").replace("}", "}}")
