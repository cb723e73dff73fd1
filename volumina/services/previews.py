"""Pictures the panels show (graph sliders, stability maps, histograms): made when a result
changes, kept in one preview collection, looked up by name while drawing (panels never
compute or upload pictures)."""
from __future__ import annotations

import bpy
import bpy.utils.previews
import numpy as np

_collection = None


def set_picture(name: str, image: np.ndarray) -> int:
    """Store ``image`` ((h, w, 4) float, rows from the top) as preview ``name``; returns
    its icon id."""
    global _collection
    if _collection is None:
        _collection = bpy.utils.previews.new()
    pv = _collection.get(name) or _collection.new(name)
    h, w = image.shape[:2]
    pv.image_size = (w, h)
    pv.image_pixels_float.foreach_set(np.ascontiguousarray(image[::-1], np.float32).ravel())
    return pv.icon_id


def icon(name: str) -> int | None:
    """The icon id of preview ``name``, None when there is none (draw code checks). (In
    background mode Blender hands out icon id 0.)"""
    if _collection is None or name not in _collection:
        return None
    return _collection[name].icon_id


def pixels(name: str) -> np.ndarray | None:
    """The stored picture ``name`` as (h, w, 4) float, rows from the top (for checks)."""
    if _collection is None or name not in _collection:
        return None
    pv = _collection[name]
    w, h = pv.image_size
    return np.array(pv.image_pixels_float[:], np.float32).reshape(h, w, 4)[::-1]


def drop(name: str) -> None:
    """Forget preview ``name`` (its result went stale)."""
    if _collection is not None and name in _collection:
        del _collection[name]


def free() -> None:
    global _collection
    if _collection is not None:
        bpy.utils.previews.remove(_collection)
        _collection = None


def show_image(context, image) -> None:
    """Show ``image`` (a rendered file) in an Image Editor: the screen's own, else Blender's
    render window opened for it; in background mode it stays a datablock."""
    image.reload()
    wm = getattr(context, "window_manager", None)
    if wm is None or bpy.app.background:
        return
    editors = [a for w in wm.windows for a in w.screen.areas if a.type == "IMAGE_EDITOR"]
    if not editors:
        bpy.ops.render.view_show("INVOKE_DEFAULT")
        editors = [a for w in wm.windows for a in w.screen.areas if a.type == "IMAGE_EDITOR"]
    for area in editors[:1]:
        area.spaces.active.image = image
