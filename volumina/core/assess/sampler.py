"""Sampling a parameter's domain (thesis 5.2, Fig. 5.1): uniform positions along a line
(a slider, or a sub-range of it), on a regular grid over an area (or a sub-rectangle),
radially around a point, and radially around a point on a spline with the directions set
relative to the spline's local tangent there."""
from __future__ import annotations

import numpy as np

from ..errors import ParameterError


def _count(n, what="samples"):
    if not isinstance(n, (int, np.integer)) or n < 1:
        raise ParameterError(f"the number of {what} must be a positive whole number, got {n!r}")
    return int(n)


def _within(sub, lo, hi, what):
    if sub is None:
        return lo, hi
    a, b = (float(v) for v in sub)
    if not (np.isfinite(a) and np.isfinite(b)) or a >= b:
        raise ParameterError(f"the {what} sub-range must be an increasing pair of numbers, got {sub}")
    if a < lo - 1e-12 or b > hi + 1e-12:
        raise ParameterError(f"the {what} sub-range [{a:g}, {b:g}] lies outside the domain [{lo:g}, {hi:g}]")
    return a, b


def line(lo: float, hi: float, n: int, sub=None) -> np.ndarray:
    """n values evenly spaced from the start to the end of [lo, hi] (or ``sub`` inside it)."""
    n = _count(n)
    if not hi > lo:
        raise ParameterError(f"the domain must have lo < hi, got [{lo}, {hi}]")
    a, b = _within(sub, lo, hi, "line")
    return np.linspace(a, b, n) if n > 1 else np.array([0.5 * (a + b)])


def area(x_domain, y_domain, nx: int, ny: int, sub_x=None, sub_y=None) -> np.ndarray:
    """(ny, nx, 2) grid positions (x, y) over the domain or a sub-rectangle."""
    xs = line(*x_domain, nx, sub_x)
    ys = line(*y_domain, ny, sub_y)
    gx, gy = np.meshgrid(xs, ys)
    return np.stack([gx, gy], axis=-1)


def radial(centre, radius, n: int, start_angle: float = 0.0) -> np.ndarray:
    """(n, 2) points at ``radius`` round ``centre`` (radius a number or (rx, ry) for
    domains whose axes differ in units), directions evenly spaced from ``start_angle``."""
    n = _count(n)
    r = np.broadcast_to(np.asarray(radius, float), (2,))
    if not np.all(r > 0):
        raise ParameterError("the sampling radius must be positive")
    a = start_angle + 2 * np.pi * np.arange(n) / n
    return np.asarray(centre, float) + np.stack([np.cos(a), np.sin(a)], axis=1) * r


def radial_on_spline(xs, ys, index: int, radius, n: int) -> np.ndarray:
    """Radial samples round control point ``index`` of the polyline/spline through
    (xs, ys): the first direction is the local tangent (central difference of the
    neighbouring points, one-sided at the ends), the rest evenly spaced from it."""
    xs, ys = np.asarray(xs, float), np.asarray(ys, float)
    if not 0 <= index < len(xs):
        raise ParameterError(f"there is no control point {index}; the function has {len(xs)} (0-{len(xs) - 1})")
    i0, i1 = max(index - 1, 0), min(index + 1, len(xs) - 1)
    r = np.broadcast_to(np.asarray(radius, float), (2,))
    tx, ty = (xs[i1] - xs[i0]) / r[0], (ys[i1] - ys[i0]) / r[1]   # the tangent in radius units
    angle = float(np.arctan2(ty, tx)) if (tx or ty) else 0.0
    return radial((xs[index], ys[index]), r, n, angle)
