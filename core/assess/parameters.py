"""Parameters the assessment can vary: transfer-function control points (position along
the data axis and opacity) and thresholds of transfer-function trees."""
from __future__ import annotations

import copy

import numpy as np

from ..errors import ParameterError
from ..transfer import TransferFunction1D


def move_point(tf: TransferFunction1D, index: int, x: float | None = None,
               opacity: float | None = None) -> TransferFunction1D:
    """``tf`` with opacity control point ``index`` moved to data value x and/or opacity
    (clamped to [0, 1]); points are kept in order (a point moved past a neighbour takes
    its place in the order, as dragging it in an editor would)."""
    pts = list(tf.opacity_points)
    if not isinstance(index, (int, np.integer)) or not 0 <= index < len(pts):
        raise ParameterError(f"there is no control point {index}; the function has {len(pts)} "
                             f"(0-{len(pts) - 1})")
    px, py = pts[index]
    nx = px if x is None else float(x)
    ny = py if opacity is None else float(np.clip(opacity, 0.0, 1.0))
    others = [p for i, p in enumerate(pts) if i != index]
    xs = {p[0] for p in others}
    span = max(p[0] for p in pts) - min(p[0] for p in pts) or 1.0
    while nx in xs:                       # two points may not share a value
        nx += 1e-6 * span
    new = sorted(others + [(nx, ny)])
    return TransferFunction1D(opacity_points=new, color_stops=tf.color_stops, name=tf.name,
                              shading=tf.shading)


def thresholds(tree: dict) -> list:
    """The tree's threshold nodes in the order of their numbers: children before their
    parent (post-order), the order of the material's 'Threshold N' sliders."""
    found = []

    def walk(n):
        if n.get("type") == "threshold":
            walk(n["below"])
            walk(n["above"])
            found.append(n)
        for c in n.get("inputs", []):
            walk(c)
    walk(tree)
    return found


def set_threshold(tree: dict, index: int, value: float) -> dict:
    """A copy of ``tree`` whose threshold number ``index`` (see :func:`thresholds`) is ``value``."""
    out = copy.deepcopy(tree)
    found = thresholds(out)
    if not 0 <= index < len(found):
        raise ParameterError(f"there is no threshold {index}; the tree has {len(found)}")
    found[index]["threshold"] = float(value)
    return out
