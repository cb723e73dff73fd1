"""AHA 17-segment model (Cerqueira et al. 2002) on Volumina's wall points.

Slices run from base to apex; with four or more slices the most apical one is the apex
(segment 17) and the others split into thirds: basal (1-6), mid (7-12), apical (13-16);
with fewer, there is no apex segment and the thirds take all slices. Angles are measured
from the reference direction (the anterior RV insertion, between segments 1 and 2) towards
the septum (``septum_sign`` +1: counter-clockwise in the slice plane): basal and mid rings
are 6 x 60 degrees, segment 1 (anterior) just before the reference, 2 (anteroseptal) just
after; the apical ring is 4 x 90 degrees centred on anterior (13), septal (14), inferior
(15) and lateral (16).
"""
from __future__ import annotations

import numpy as np

NAMES = ["basal anterior", "basal anteroseptal", "basal inferoseptal", "basal inferior",
         "basal inferolateral", "basal anterolateral", "mid anterior", "mid anteroseptal",
         "mid inferoseptal", "mid inferior", "mid inferolateral", "mid anterolateral",
         "apical anterior", "apical septal", "apical inferior", "apical lateral", "apex"]


def slice_rings(slices: int) -> np.ndarray:
    """Ring per slice: 0 basal, 1 mid, 2 apical, 3 apex."""
    apex = slices >= 4
    body = slices - 1 if apex else slices
    ring = np.minimum((np.arange(body) * 3) // max(body, 1), 2)
    return np.concatenate([ring, [3]]) if apex else ring


def segments(slices: int, points: int, septum_sign: int = 1) -> np.ndarray:
    """(slices, points) AHA segment numbers 1-17 for points k at angle 2 pi k / points
    from the reference direction."""
    deg = (np.degrees(2 * np.pi * np.arange(points) / points) * septum_sign) % 360.0
    six = 1 + ((np.floor((deg + 60.0) / 60.0).astype(int)) % 6)           # 1..6
    four = 13 + ((np.floor((deg + 75.0) / 90.0).astype(int)) % 4)          # 13..16
    out = np.empty((slices, points), int)
    for s, ring in enumerate(slice_rings(slices)):
        out[s] = six if ring == 0 else six + 6 if ring == 1 else four if ring == 2 else 17
    return out


def segment_means(values: np.ndarray, seg: np.ndarray) -> np.ndarray:
    """Mean of (..., slices, points) values per segment 1-17 -> (..., 17); NaN where a
    segment has no values."""
    out = np.full(values.shape[:-2] + (17,), np.nan)
    for k in range(1, 18):
        mask = seg == k
        if mask.any():
            with np.errstate(invalid="ignore"):
                v = values[..., mask]
                ok = ~np.isnan(v)
                cnt = ok.sum(axis=-1)
                out[..., k - 1] = np.where(cnt > 0, np.nansum(v, axis=-1) / np.maximum(cnt, 1), np.nan)
    return out
