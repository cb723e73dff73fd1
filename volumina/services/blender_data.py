"""Making Blender data safely: what a half-finished build made is removed again, and long
steps report progress (the status bar in the UI, a line per step in background mode)."""
from __future__ import annotations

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


def progress_reporter(wm):
    """A ``progress(fraction, what)`` callback for core's long steps: the window manager's
    progress cursor, and a printed line in background mode."""
    def report(fraction, what):
        wm.progress_update(min(max(fraction, 0.0), 1.0))
        if bpy.app.background:
            print(f"volumina: {what} {100 * fraction:.0f}%", flush=True)
    return report
