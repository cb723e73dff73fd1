"""Axis ticks people can read: 3 to 6 "nice" values (1, 2 or 5 times a power of ten) over a
range widened outward to whole steps, labels without '-0' or float noise, and a default
range that one outlier cannot stretch (percentiles of the data)."""
from __future__ import annotations

import math

import numpy as np

from .errors import ParameterError

NICE_STEPS = (1.0, 2.0, 5.0, 10.0)


def nice_ticks(lo: float, hi: float, min_ticks: int = 3, max_ticks: int = 6):
    """(lo', hi', ticks): [lo, hi] widened to multiples of a nice step with ``min_ticks``
    to ``max_ticks`` ticks, both ends ticks. An empty range is widened around its value."""
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise ParameterError(f"ticks need a finite range, got [{lo}, {hi}]")
    if hi < lo:
        lo, hi = hi, lo
    if hi - lo < 1e-12 * max(1.0, abs(lo)):
        pad = 0.5 if lo == 0 else abs(lo) * 0.1
        lo, hi = lo - pad, hi + pad
    best = None
    for exp in range(int(math.floor(math.log10(hi - lo))) - 2, int(math.floor(math.log10(hi - lo))) + 2):
        for m in NICE_STEPS:
            step = m * 10.0 ** exp
            a, b = math.floor(lo / step + 1e-9) * step, math.ceil(hi / step - 1e-9) * step
            n = int(round((b - a) / step)) + 1
            if min_ticks <= n <= max_ticks:
                waste = (b - a) - (hi - lo)
                if best is None or waste < best[0] - 1e-12:
                    best = (waste, a, b, step, n)
    if best is None:       # (cannot happen for min_ticks <= 3 <= max_ticks; kept safe)
        return lo, hi, [lo, hi]
    _, a, b, step, n = best
    ticks = [round(a + i * step, 12) for i in range(n)]
    return ticks[0], ticks[-1], ticks


def tick_label(value: float, ticks) -> str:
    """``value`` with as many decimals as the tick step needs, never '-0'."""
    step = abs(ticks[1] - ticks[0]) if len(ticks) > 1 else 1.0
    decimals = max(0, -int(math.floor(math.log10(step) + 1e-9))) if step > 0 else 0
    text = f"{value:.{decimals}f}"
    return "0" if float(text) == 0 else text


def robust_range(values, low_percentile: float = 2.0, high_percentile: float = 98.0):
    """(lo, hi) of the finite values between two percentiles: one outlier does not stretch
    it. None when there are no finite values."""
    v = np.asarray(values, float).ravel()
    v = v[np.isfinite(v)]
    if v.size == 0:
        return None
    lo, hi = np.percentile(v, [low_percentile, high_percentile])
    return float(lo), float(hi)


def scale_bar_length(width: float, fraction: float = 0.3) -> float:
    """The longest nice length (1, 2 or 5 times a power of ten) not over ``fraction`` of
    ``width``: a scale bar's length in the width's unit."""
    if not (math.isfinite(width) and width > 0 and 0 < fraction <= 1):
        raise ParameterError(f"a scale bar needs a positive finite width, got {width}")
    limit = width * fraction
    exp = math.floor(math.log10(limit))
    return max(m * 10.0 ** exp for m in NICE_STEPS[:3] + (10.0,) if m * 10.0 ** exp <= limit * (1 + 1e-9))


LEGEND_TICKS = (4, 8)      # a color legend's ticks: enough to read values off, few enough to print


def data_range(values, low_percentile: float = 2.0, high_percentile: float = 98.0):
    """(lo, hi, ticks) of a color legend for ``values``: their 2nd to 98th percentile
    (robust_range), widened only to the nearest nice ticks (4 to 8 of them, so 1.8-10.5 mm
    becomes 0-12 in steps of 2, not 0-15). (0, 1) for no finite values."""
    span = robust_range(values, low_percentile, high_percentile) or (0.0, 1.0)
    return nice_ticks(*span, *LEGEND_TICKS)


def edge_label(value: float, edges) -> str:
    """A class edge written with as many decimals as the edges need to be exact (0, 3.75,
    7.5, 11.25, 15: two decimals where needed, none where not), never '-0'; edges no
    decimal writes exactly (12 / 7) get two significant decimals of their step."""
    edges = list(edges)
    step = min((abs(b - a) for a, b in zip(edges, edges[1:]) if b != a), default=1.0)
    cap = max(0, 1 - math.floor(math.log10(step))) + 1 if step > 0 else 2
    for decimals in range(0, cap + 1):
        if all(abs(round(e, decimals) - e) <= 1e-9 * max(1.0, abs(e)) for e in edges):
            break
    text = f"{value:.{decimals}f}"
    if "." in text:
        text = text.rstrip("0").rstrip(".")
    return "0" if float(text) == 0 else text


def printed_decimals(lo: float, hi: float) -> int:
    """The decimals a value of the range lo..hi is printed with (23 %, 7.4 mm, 0.85)."""
    span = abs(hi - lo)
    return 0 if span >= 20 else 1 if span >= 2 else 2


def as_printed(values, lo: float, hi: float):
    """``values`` rounded as they are printed (printed_decimals; halves up, as a shader's
    floor(x + 0.5) does): a value's class is taken from the number people read, so a
    segment printing '50' is never colored as 49.8 and 50.001 differently."""
    scale = 10.0 ** printed_decimals(lo, hi)
    return np.floor(np.asarray(values, float) * scale + 0.5) / scale
