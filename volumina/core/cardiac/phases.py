"""End-diastole and end-systole of a cardiac study: the study's own when it says (``ed_phase``
/ ``es_phase`` in its meta, numbered from 1), else the phases of largest and smallest cavity
volume (the endocardial areas times the slice spacing, over the phases contoured on as many
slices as the fullest one)."""
from __future__ import annotations

import numpy as np

from .contours import signed_area


def slice_positions(study) -> np.ndarray:
    """Distance (mm) of each slice from the basal one along the slices' normal."""
    o = study.planes[:, 0]
    n = np.cross(study.planes[0, 1], study.planes[0, 2])
    return np.abs((o - o[0]) @ n)


def cavity_volumes(study, level: int = 0) -> np.ndarray:
    """(phases,) cavity volume in ml (endocardial areas x slice spacing); NaN for phases
    contoured on fewer slices than the fullest phase."""
    pos = slice_positions(study)
    spacing = float(np.median(np.diff(pos))) if len(pos) > 1 else 1.0
    counts = np.array([sum(c is not None for c in study.endo[level][ph]) for ph in range(study.phases)])
    out = np.full(study.phases, np.nan)
    for ph in range(study.phases):
        if counts[ph] and counts[ph] == counts.max():
            out[ph] = sum(abs(signed_area(c)) for c in study.endo[level][ph] if c is not None) * spacing / 1000.0
    return out


def ed_es(study, level: int = 0):
    """(ed, es) phase indices from 0 (None where unknown) and a note on how they were found."""
    meta = study.meta
    if meta.get("ed_phase") and meta.get("es_phase"):
        return int(meta["ed_phase"]) - 1, int(meta["es_phase"]) - 1, "ED and ES as the study gives them"
    vol = cavity_volumes(study, level)
    if np.isfinite(vol).sum() < 2:
        crossed = len(getattr(study, "left_out", {}) or {})
        if crossed:
            return None, None, (f"ED and ES unknown: once the {crossed} pair(s) of crossing contours are left out, "
                                "fewer than two phases have an endocardium on every slice")
        return None, None, "ED and ES unknown: the endocardium is contoured in fewer than two phases"
    ed, es = int(np.nanargmax(vol)), int(np.nanargmin(vol))
    return ed, es, (f"ED = phase {ed + 1} ({vol[ed]:.0f} ml) and ES = phase {es + 1} ({vol[es]:.0f} ml): "
                    "the largest and smallest cavity")
