"""A cardiac report people can check: end-diastole and end-systole, per-slice thickness,
AHA segment means, the clinical values beside the thesis's, and every note.

End-diastole (ED) and end-systole (ES) are the study's own when it says (``ed_phase`` /
``es_phase`` in its meta, numbered from 1), else the phases of largest and smallest cavity
volume (the endocardial areas times the slice spacing, over the phases contoured on as
many slices as the fullest one; core/cardiac/phases.py). Percent systolic wall thickening is
(WT_ES - WT_ED) / WT_ED x 100 (thickness on the centerline normal): per wall point on a
figure's continuous plot, per AHA segment and overall as the ratio of the means over the
points measured at both phases (aha.segment_percent_change; a figure's segment plot shows
the same numbers); the thesis's thickening
(Eq. 4.1) is the maximum minus the minimum over the whole cycle, in mm. The moment of
maximum thickness is given in phases, and in ms when the study has phase times.

Schema (values not computable are null, and a note says why)::

    {"study": name, "level": 1,
     "phases": {"ed": i, "es": j},                              numbered from 1, or null
     "orientation": {"source": "...", "septum_sign": +1 | -1},
     "slices": [{"slice": 1, "position_mm", "ed_thickness_mm", "ed_thickness_nearest_mm",
                 "ed_thickness_max_mm", "es_thickness_mm", "es_thickness_nearest_mm",
                 "fallback_points"}, ...],                      base to apex
     "aha": {"1": {"name", "ed_thickness_mm", "thickening_mm", "thickening_percent",
                   "mmt_phases", "mmt_ms", "speed_mm_per_phase"}, ... "17": ...},
     "overall": {"ed_thickness_mm", "ed_thickness_nearest_mm", "es_thickness_mm",
                 "thickening_mm", "thickening_percent"},
     "notes": [...]}

A figure adds ``"legend": {"colors": [[r, g, b] sRGB 0-255 as drawn], "ticks": [...]}``.
"""
from __future__ import annotations

import math

import numpy as np

from . import aha
from .orientation import orientation_of
from .phases import ed_es, slice_positions
from .strain import global_strain, segment_strain

SCHEMA_KEYS = ("study", "level", "phases", "orientation", "slices", "aha", "overall", "notes")


def _num(x, digits: int = 3):
    """A JSON number (rounded), or None for NaN / missing."""
    if x is None:
        return None
    x = float(x)
    return None if not math.isfinite(x) else round(x, digits) + 0.0


def _mean(a):
    a = np.asarray(a, float)
    return float(np.nanmean(a)) if np.isfinite(a).any() else float("nan")


def report(study, params, level: int = 0) -> dict:
    """The report of ``study`` and its WallParameters (see the module docstring)."""
    notes = list(params.notes)
    ed, es, how = ed_es(study, level)
    notes.append(how)
    pos = slice_positions(study)
    t, tn = params.thickness[level], params.thickness_nearest[level]
    fb = params.fallback[level] if params.fallback is not None else np.zeros(t.shape[:2], int)
    slices = []
    for s in range(study.slices):
        row = {"slice": s + 1, "position_mm": _num(pos[s], 2)}
        for key, ph in (("ed", ed), ("es", es)):
            vals = t[ph, s] if ph is not None else np.full(params.points, np.nan)
            near = tn[ph, s] if ph is not None else np.full(params.points, np.nan)
            row[f"{key}_thickness_mm"] = _num(_mean(vals))
            row[f"{key}_thickness_nearest_mm"] = _num(_mean(near))
            if key == "ed":
                row["ed_thickness_max_mm"] = _num(np.nanmax(vals) if np.isfinite(vals).any() else None)
        row["fallback_points"] = int(sum(fb[ph, s] for ph in (ed, es) if ph is not None))
        slices.append(row)
    pct = params.percent[level] if params.percent is not None else np.full(t.shape[1:], np.nan)   # (parameters.py)
    for what, have in (("ES thickness", es is not None and np.isfinite(t[es]).any()),
                       ("percent thickening", np.isfinite(pct).any())):
        if not have:
            notes.append(f"{what} not computed: the study has no epicardium at end-systole"
                         if ed is not None else f"{what} not computed: ED/ES unknown")
    rings = aha.slice_rings_of(study)
    seg = aha.segments(study.slices, params.points, params.septum_sign, rings)
    if 3 not in rings:
        notes.append("no apical cap among the slices: segment 17 (apex) is not shown")
    interval = float(np.median(np.diff(study.times))) if study.phases > 1 else float("nan")
    per_segment = {
        "ed_thickness_mm": aha.segment_means(t[ed], seg) if ed is not None else np.full(17, np.nan),
        "thickening_mm": aha.segment_means(params.thickening[level], seg),
        "thickening_percent": (aha.segment_percent_change(t[ed], t[es], seg) if ed is not None and es is not None
                               else np.full(17, np.nan)),
        "mmt_phases": aha.segment_means(params.mmt[level], seg),
        "speed_mm_per_phase": aha.segment_means(params.speed[level], seg),
    }
    per_segment["mmt_ms"] = per_segment["mmt_phases"] * interval
    both = ed is not None and es is not None and ed != es
    mid, endo = params.centerline[level], params.endo_points[level]
    per_segment["circumferential_strain_percent"] = (segment_strain(mid[ed], mid[es], seg) if both
                                                     else np.full(17, np.nan))
    segments = {str(k + 1): {"name": aha.NAMES[k], **{key: _num(v[k]) for key, v in per_segment.items()}}
                for k in range(17)}
    overall = {"ed_thickness_mm": _num(_mean(t[ed]) if ed is not None else None),
               "ed_thickness_nearest_mm": _num(_mean(tn[ed]) if ed is not None else None),
               "es_thickness_mm": _num(_mean(t[es]) if es is not None else None),
               "thickening_mm": _num(_mean(params.thickening[level])),
               "thickening_percent": _num(aha.overall_percent(t[ed], t[es]) if ed is not None and es is not None
                                          else None),
               # strain (core/cardiac/strain.py): mid-wall and endocardial length, ED to ES; radial
               # strain is the thickening percent above, under the name strain reports use
               "global_circumferential_strain_percent": _num(global_strain(mid[ed], mid[es]) if both else None),
               "global_endocardial_strain_percent": _num(global_strain(endo[ed], endo[es]) if both else None),
               "radial_strain_percent": _num(aha.overall_percent(t[ed], t[es]) if both else None)}
    return {"study": study.name, "level": level + 1,
            "phases": {"ed": None if ed is None else ed + 1, "es": None if es is None else es + 1},
            "orientation": {"source": orientation_source(study), "septum_sign": int(params.septum_sign)},
            "slices": slices, "aha": segments, "overall": overall, "notes": notes}


def orientation_source(study) -> str:
    """How segment 1 was placed, as a sentence."""
    return orientation_of(study).source


# The text table's columns: (heading, slice-row key, decimals); thicknesses in mm, positions
# to 0.1 mm (a DICOM slice location of 79.99 mm is 80.0 as a reader expects it)
TABLE_COLUMNS = (("slice", "slice", None), ("position mm", "position_mm", 1), ("ED thickness", "ed_thickness_mm", 2),
                 ("ED nearest", "ed_thickness_nearest_mm", 2), ("ED max", "ed_thickness_max_mm", 2),
                 ("ES thickness", "es_thickness_mm", 2), ("ES nearest", "es_thickness_nearest_mm", 2),
                 ("fallbacks", "fallback_points", None))
OVERALL_LABELS = {"ed_thickness_mm": ("ED thickness", " mm"), "ed_thickness_nearest_mm": ("ED nearest", " mm"),
                  "es_thickness_mm": ("ES thickness", " mm"), "thickening_mm": ("thickening", " mm"),
                  "thickening_percent": ("percent thickening", " %"),
                  "global_circumferential_strain_percent": ("global circumferential strain (mid-wall)", " %"),
                  "global_endocardial_strain_percent": ("endocardial", " %"),
                  "radial_strain_percent": ("radial strain", " %")}


def format_table(doc: dict) -> str:
    """The report as text: phases, one line per slice (columns aligned, '-' where a value is
    not measured), the overall values with their units, and the notes."""
    def f(x, decimals):
        return "-" if x is None else str(x) if decimals is None else f"{x:.{decimals}f}"
    ph = doc["phases"]
    cells = [[f(r[key], dec) for _, key, dec in TABLE_COLUMNS] for r in doc["slices"]]
    widths = [max([len(head)] + [len(row[j]) for row in cells]) for j, (head, _, _) in enumerate(TABLE_COLUMNS)]
    overall = ", ".join(f"{label} {'-' if v is None else f'{v:.2f}{unit}'}"
                        for k, v in doc["overall"].items() for label, unit in [OVERALL_LABELS.get(k, (k, ""))])
    lines = [f"{doc['study']}: ED = phase {ph['ed'] or '-'}, ES = phase {ph['es'] or '-'}; "
             f"{doc['orientation']['source']}",
             "  ".join(head.rjust(w) for (head, _, _), w in zip(TABLE_COLUMNS, widths)),
             *("  ".join(c.rjust(w) for c, w in zip(row, widths)) for row in cells),
             f"overall: {overall}",
             *segment_table(doc),
             *(f"note: {n}" for n in doc["notes"])]
    return "\n".join(lines)


SEGMENT_COLUMNS = (("ED thickness mm", "ed_thickness_mm", 2), ("thickening mm", "thickening_mm", 2),
                   ("thickening %", "thickening_percent", 1), ("MMT phases", "mmt_phases", 2),
                   ("MMT ms", "mmt_ms", 0), ("speed mm/phase", "speed_mm_per_phase", 2),
                   ("strain %", "circumferential_strain_percent", 1))


def segment_table(doc: dict) -> list:
    """The AHA 17-segment means as lines of text (a column only where some segment has a
    value; '-' where a segment has none)."""
    aha = doc.get("aha") or {}
    if not aha:
        return []
    cols = [c for c in SEGMENT_COLUMNS if any(seg.get(c[1]) is not None for seg in aha.values())]
    rows = [[n, seg.get("name", "")] + ["-" if seg.get(k) is None else f"{seg[k]:.{d}f}" for _, k, d in cols]
            for n, seg in sorted(aha.items(), key=lambda kv: int(kv[0]))]
    heads = ["segment", "name"] + [h for h, _, _ in cols]
    widths = [max(len(str(r[j])) for r in rows + [heads]) for j in range(len(heads))]
    def line(cells):
        return "  ".join(str(c).ljust(w) if j < 2 else str(c).rjust(w) for j, (c, w) in enumerate(zip(cells, widths)))
    return ["AHA segments (means; MMT: moment of maximum thickness from the median):", line(heads),
            *(line(r) for r in rows)]
