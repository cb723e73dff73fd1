"""Strain from contours: how much the wall shortens round the LV and thickens across it from
end-diastole to end-systole, measured on the resampled contours (core/cardiac/parameters.py:
point k of a contour is the same wall position in every phase, at the same angle from the
reference).

Circumferential strain (Lagrangian, ED the reference): a contour's length L at ES against
ED, (L_ES - L_ED) / L_ED x 100 (negative: the wall shortens). Each point owns half of the
edges to its two neighbours (``point_arcs``), so the strain of a point, of an AHA segment
(the ratio of its summed arcs: core/cardiac/aha.py segment_percent_change of the arcs) and
of the whole LV (global: all its slices' lengths) are one definition at three scales. It is
measured on the mid-wall (the iterative centerline, as the clinical mid-wall strain) and on
the endocardium (global endocardial strain).

Radial strain is the wall's thickening, (WT_ES - WT_ED) / WT_ED x 100: the systolic
thickening Volumina reports as 'percent' (the same number, the name cardiologists read in
strain reports)."""
from __future__ import annotations

import numpy as np

from .aha import overall_percent, segment_percent_change


def point_arcs(contours: np.ndarray) -> np.ndarray:
    """(..., N) each point's share of its closed contour (..., N, 3): half of each edge to
    its neighbours (the shares sum to the perimeter); NaN where the contour is missing."""
    c = np.asarray(contours, float)
    edge = np.linalg.norm(np.roll(c, -1, axis=-2) - c, axis=-1)          # k -> k + 1
    return 0.5 * (edge + np.roll(edge, 1, axis=-1))


def circumferential_strain(contours: np.ndarray, ed: int | None, es: int | None) -> np.ndarray:
    """(L, S, N) per point, % from (L, P, S, N, 3) contours: its arc at ES against ED; NaN
    where either phase lacks the contour or ED/ES is unknown."""
    L, _, S, N, _ = contours.shape
    if ed is None or es is None or ed == es:
        return np.full((L, S, N), np.nan)
    a_ed, a_es = point_arcs(contours[:, ed]), point_arcs(contours[:, es])
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(a_ed > 0, (a_es - a_ed) / a_ed * 100.0, np.nan)


def segment_strain(ed_contours: np.ndarray, es_contours: np.ndarray, seg: np.ndarray) -> np.ndarray:
    """(17,) circumferential strain per AHA segment: its summed arcs at ES against ED, over
    the points measured at both; (S, N, 3) contours, (S, N) segment numbers."""
    return segment_percent_change(point_arcs(ed_contours), point_arcs(es_contours), seg)


def global_strain(ed_contours: np.ndarray, es_contours: np.ndarray) -> float:
    """Global circumferential strain, %: the LV's contour length (every slice measured at
    both phases) at ES against ED."""
    return overall_percent(point_arcs(ed_contours), point_arcs(es_contours))
