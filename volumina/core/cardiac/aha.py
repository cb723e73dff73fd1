"""AHA 17-segment model (Cerqueira et al. 2002) on Volumina's wall points.

Slices run from base to apex. They split into thirds of the long axis by their positions:
basal (1-6), mid (7-12), apical (13-16); the most apical slice is the apex (segment 17) only
when it is a true apical cap: its cavity at most ``APEX_CAP_FRACTION`` of the largest
slice's (:func:`slice_rings_of`). Without positions the thirds follow the slice order. Angles are measured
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


APEX_CAP_FRACTION = 0.15
RINGS = ("basal", "mid", "apical", "apex")


def slice_rings(slices: int, positions=None, apex_cap: bool = False) -> np.ndarray:
    """Ring per slice: 0 basal, 1 mid, 2 apical, 3 apex. ``positions`` (mm along the long
    axis, base first) make the thirds thirds of length; ``apex_cap`` makes the last slice
    the apex segment."""
    body = slices - 1 if apex_cap and slices >= 2 else slices
    if positions is None or body < 2:
        ring = np.minimum((np.arange(body) * 3) // max(body, 1), 2)
    else:
        pos = np.abs(np.asarray(positions, float)[:body] - positions[0])
        d = float(np.median(np.diff(pos))) if body > 1 else 1.0
        f = (pos + d / 2) / (pos[-1] + d)
        ring = np.minimum(np.floor(3 * f).astype(int), 2)
    return np.concatenate([ring, [3]]) if body < slices else ring


def slice_rings_of(study) -> np.ndarray:
    """The rings of a CardiacStudy's slices: thirds by position along the slices' normal,
    and an apex segment when the last slice is a true apical cap (its largest cavity at
    most APEX_CAP_FRACTION of the largest slice's)."""
    o = study.planes[:, 0]
    n = np.cross(study.planes[0, 1], study.planes[0, 2])
    positions = (o - o[0]) @ n
    areas = np.zeros(study.slices)
    for s in range(study.slices):
        for lv in range(study.levels):
            for ph in range(study.phases):
                c = study.endo[lv][ph][s]
                if c is not None:
                    x, y = c[:, 0], c[:, 1]
                    areas[s] = max(areas[s], abs(0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)))
    cap = study.slices >= 4 and areas.max() > 0 and areas[-1] <= APEX_CAP_FRACTION * areas.max()
    return slice_rings(study.slices, positions, cap)


def segments(slices: int, points: int, septum_sign: int = 1, rings=None) -> np.ndarray:
    """(slices, points) AHA segment numbers 1-17 for points k at angle 2 pi k / points
    from the reference direction; ``rings`` per slice (:func:`slice_rings_of`), else by
    slice order without an apex segment."""
    deg = (np.degrees(2 * np.pi * np.arange(points) / points) * septum_sign) % 360.0
    six = 1 + ((np.floor((deg + 60.0) / 60.0).astype(int)) % 6)           # 1..6
    four = 13 + ((np.floor((deg + 75.0) / 90.0).astype(int)) % 4)          # 13..16
    out = np.empty((slices, points), int)
    for s, ring in enumerate(slice_rings(slices) if rings is None else rings):
        out[s] = six if ring == 0 else six + 6 if ring == 1 else four if ring == 2 else 17
    return out


def wall_at(angle_deg: float, septum_sign: int = 1) -> str:
    """The wall (of the six of the basal and mid rings: 'anterior', 'anteroseptal', ...) at
    ``angle_deg`` from the reference direction, counted as :func:`segments` counts points."""
    deg = (float(angle_deg) * septum_sign) % 360.0
    return NAMES[6 + int(np.floor((deg + 60.0) / 60.0)) % 6].split(" ", 1)[1]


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


def segment_percent_change(ed: np.ndarray, es: np.ndarray, seg: np.ndarray) -> np.ndarray:
    """Percent systolic thickening per segment 1-17, as the ratio of the segment's means:
    (mean WT_ES - mean WT_ED) / mean WT_ED x 100 over the points measured at both phases
    (not the mean of per-point ratios: a point whose thin diastolic wall nearly vanishes
    would weigh without bound). (..., slices, points) -> (..., 17); NaN where not measured."""
    both = np.isfinite(ed) & np.isfinite(es)
    a, b = np.where(both, ed, np.nan), np.where(both, es, np.nan)
    m_ed, m_es = segment_means(a, seg), segment_means(b, seg)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(m_ed > 0, (m_es - m_ed) / m_ed * 100.0, np.nan)


def overall_percent(ed_values: np.ndarray, es_values: np.ndarray) -> float:
    """The ratio of the means over the points measured at both phases (NaN if none)."""
    both = np.isfinite(ed_values) & np.isfinite(es_values)
    if not both.any() or np.mean(ed_values[both]) <= 0:
        return float("nan")
    return float((np.mean(es_values[both]) - np.mean(ed_values[both])) / np.mean(ed_values[both]) * 100.0)
