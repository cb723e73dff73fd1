"""Graph sliders (thesis 5.5.1-5.5.2): the change profile of a 1D parameter, manual
rescaling between two clamps, and automatic rescaling by the change inside sub-regions.

A slider map takes a slider position s in [0, 1] to a parameter value and back. The plain
slider is linear. The clamped slider gives [c0, c1] a chosen share of the slider (all of
it: s = 0 -> c0, s = 1 -> c1), the rest linear on both sides. The automatic one partitions the sampled domain into
``regions`` sub-regions and gives each a share of the slider proportional to the change
inside it (the sum of the change profile over its intervals), so equal cursor moves make
near-equal changes; a region with no change keeps only ``floor`` of a fair share, so dead
regions all but vanish while the map stays invertible.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError


def change_profile(differences) -> np.ndarray:
    """The graph's thickness: the change between consecutive samples (length n - 1)."""
    d = np.asarray(differences, float)
    if d.ndim != 1 or not np.all(np.isfinite(d)) or np.any(d < 0):
        raise ParameterError("a change profile is a 1D array of finite, non-negative differences")
    return d


@dataclass
class SliderMap:
    """A slider's mapping: positions in [0, 1] to parameter values, piecewise linear."""
    positions: np.ndarray     # slider positions in [0, 1] of the knots
    values: np.ndarray        # parameter values at the knots (increasing)

    def value(self, s):
        """Parameter value at slider position(s) s (clamped to [0, 1])."""
        return np.interp(np.clip(s, 0.0, 1.0), self.positions, self.values)

    def position(self, v):
        """Slider position of parameter value(s) v."""
        return np.interp(v, self.values, self.positions)


def linear(lo: float, hi: float) -> SliderMap:
    """The plain slider: [0, 1] onto [lo, hi]."""
    if not hi > lo:
        raise ParameterError(f"a slider needs lo < hi, got [{lo}, {hi}]")
    return SliderMap(np.array([0.0, 1.0]), np.array([float(lo), float(hi)]))


def clamped(lo: float, hi: float, c0: float, c1: float, share: float = 1.0) -> SliderMap:
    """Manual rescaling (Fig. 5.6, thesis 5.5.2): the clamps' sub-range [c0, c1] takes
    ``share`` of the slider (0 < share <= 1; 1 stretches it over the entire slider, as far
    as the thesis allows); the rest of the slider maps [lo, c0] and [c1, hi] linearly, at
    one rate on both sides, so every value stays reachable while share < 1."""
    if not (lo <= c0 < c1 <= hi):
        raise ParameterError(f"the clamps must satisfy {lo:g} <= c0 < c1 <= {hi:g}, got {c0:g}, {c1:g}")
    if not (0.0 < share <= 1.0):
        raise ParameterError(f"the clamped region's share of the slider must be in (0, 1], got {share:g}")
    outside = (c0 - lo) + (hi - c1)
    if share == 1.0 or outside == 0:
        return SliderMap(np.array([0.0, 1.0]), np.array([float(c0), float(c1)]))
    s0 = (1.0 - share) * (c0 - lo) / outside
    knots = [(0.0, lo), (s0, c0), (s0 + share, c1), (1.0, hi)]
    kept = [knots[0]] + [k for prev, k in zip(knots, knots[1:]) if k[0] > prev[0]]   # no empty sides
    return SliderMap(np.array([p for p, _ in kept]), np.array([float(v) for _, v in kept]))


def automatic(values, profile, regions: int | None = None, floor: float = 0.02) -> SliderMap:
    """Automatic rescaling (Fig. 5.7) from the sample values (n) and change profile (n - 1)."""
    v = np.asarray(values, float)
    d = change_profile(profile)
    if len(v) != len(d) + 1 or len(v) < 2 or np.any(np.diff(v) <= 0):
        raise ParameterError("automatic rescaling needs increasing sample values and one change per interval")
    k = len(d) if regions is None else int(regions)
    if not 1 <= k <= len(d):
        raise ParameterError(f"regions must be between 1 and {len(d)}")
    bounds = np.linspace(0, len(d), k + 1).round().astype(int)
    change = np.array([d[a:b].sum() for a, b in zip(bounds[:-1], bounds[1:])])
    share = change + floor * max(change.mean(), 1e-300)
    pos = np.concatenate([[0.0], np.cumsum(share) / share.sum()])
    pos[-1] = 1.0          # the sum's rounding must not leave the slider's end short of 1
    return SliderMap(pos, v[bounds])


def step_changes(slider: SliderMap, change_at, steps: int = 64) -> np.ndarray:
    """The change made by each of ``steps`` equal cursor moves, from a function giving the
    change between two parameter values (used to measure uniformity)."""
    s = np.linspace(0, 1, steps + 1)
    vals = slider.value(s)
    return np.array([change_at(a, b) for a, b in zip(vals[:-1], vals[1:])])


def coefficient_of_variation(x) -> float:
    """std / mean of ``x`` (0 when the mean is not positive): how uneven the changes are."""
    x = np.asarray(x, float)
    return float(x.std() / x.mean()) if x.mean() > 0 else 0.0
