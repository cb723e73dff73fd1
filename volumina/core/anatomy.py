"""Anatomical directions in the patient frame Volumina's studies use (LPS: +x toward the
patient's left, +y posterior, +z superior; core/volume.py): the letters for a direction,
as radiology viewers print them at an image's edges, and the standard views of a figure.
"""
from __future__ import annotations

import numpy as np

from .errors import ParameterError
from .vocabulary import Term, Vocabulary

# (negative, positive) letter of each LPS axis
AXIS_LETTERS = (("R", "L"), ("A", "P"), ("I", "S"))
OBLIQUE = 0.25      # a component this large next to the largest adds its letter ("LP")


def direction_letters(v) -> str:
    """The letters of direction ``v`` (LPS): the largest component's first, then any
    other at least OBLIQUE of it (an oblique view's edge reads "LA", say)."""
    v = np.asarray(v, float)
    if v.shape != (3,) or not np.all(np.isfinite(v)) or not np.any(v):
        raise ParameterError(f"a direction needs three finite components, not all zero; got {v}")
    order = np.argsort(-np.abs(v), kind="stable")
    top = abs(v[order[0]])
    return "".join(AXIS_LETTERS[k][int(v[k] > 0)] for k in order if abs(v[k]) >= OBLIQUE * top)


def edge_letters(right, up) -> dict:
    """The letters at an image's four edges for a camera whose image right and up are
    ``right`` and ``up`` (LPS): {'left', 'right', 'top', 'bottom'}."""
    right, up = np.asarray(right, float), np.asarray(up, float)
    return {"right": direction_letters(right), "left": direction_letters(-right),
            "top": direction_letters(up), "bottom": direction_letters(-up)}


def _view(towards, up):
    return {"towards": tuple(float(c) for c in towards), "up": tuple(float(c) for c in up)}


# value: the direction from the study toward the camera and the image's up, both LPS.
# The front view is the radiological anterior view (the patient faces the viewer: their
# left on the image's right); the top view has anterior up, as an axial slice seen from above.
VIEWS = Vocabulary("view", [
    Term("front", "Front (anterior)", "seen from the front: the patient's left on the image's right",
         value=_view((0, -1, 0), (0, 0, 1))),
    Term("back", "Back (posterior)", "seen from behind", value=_view((0, 1, 0), (0, 0, 1))),
    Term("left", "Left", "seen from the patient's left side", value=_view((1, 0, 0), (0, 0, 1))),
    Term("right", "Right", "seen from the patient's right side", value=_view((-1, 0, 0), (0, 0, 1))),
    Term("top", "Top (superior)", "seen from above, anterior up", value=_view((0, 0, 1), (0, -1, 0))),
    Term("bottom", "Bottom (inferior)", "seen from below, anterior up", value=_view((0, 0, -1), (0, -1, 0))),
])
DEFAULT_VIEWS = ("front", "left", "top")


def view_axes(name: str):
    """(right, up, towards) unit vectors (LPS) of the view ``name`` (VIEWS)."""
    v = VIEWS.value(name)
    towards, up = np.array(v["towards"]), np.array(v["up"])
    right = np.cross(-towards, up)          # camera looks along -towards; right = forward x up
    return right, up, towards
