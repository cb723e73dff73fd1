"""A cardiac study: per stress level, per phase and per short-axis slice, a closed
endocardial and epicardial contour, plus each slice's plane in patient millimetres.

Contours are kept in 2D slice-plane millimetres (x along the plane's ``u`` axis, y along
``v``); ``planes[s]`` holds the plane's origin, u and v (unit vectors) in patient LPS mm, so
a contour point (x, y) sits at origin + x u + y v. Slices are ordered from base to apex.
A missing contour is None (Sunnybrook has epicardia at end-diastole only). ``sources``
names where each contour came from (a file, a JSON index, a label-map slice), so every
message can say it; people read levels, phases and slices numbered from 1.

Real contours are not tidy (:meth:`CardiacStudy.validate`): an endocardium touching its
epicardium is real anatomy (the wall is thin there); a few hand-drawn points just outside
the epicardium (by at most ``CROSSING_TOLERANCE_MM``, on at most ``CROSSING_SPAN`` of the
points) are moved onto it, i.e. treated as touching; a larger crossing (contours of
different slices paired, or swapped) leaves that slice of that phase out, with a note
naming its files, and the rest of the study is used.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import ParameterError
from ..io.header_values import number, numbers
from .contours import check_contour, inside, nearest_points

CROSSING_TOLERANCE_MM = 1.5   # about a pixel of cine MRI: hand-drawn points this far out touch
CROSSING_SPAN = 0.25          # ... on at most this share of the endocardium's points
AXIS_TOLERANCE = 1e-3         # a plane's axes: unit length and at right angles, to this


@dataclass
class CardiacStudy:
    """Short-axis contours of a cardiac study, per stress level, phase and slice, with the slice planes."""
    endo: list                    # [level][phase][slice] -> (n, 2) mm or None
    epi: list
    planes: np.ndarray            # (slices, 3, 3): origin, u, v per slice (patient mm)
    times: np.ndarray | None = None   # (phases,) ms from the R wave
    name: str = "cardiac study"
    meta: dict = field(default_factory=dict)
    sources: dict = field(default_factory=dict)   # ("endo" | "epi", level, phase, slice) -> str
    notes: list = field(default_factory=list)     # what reading and checking changed or left out
    left_out: dict = field(default_factory=dict)  # (level, phase, slice) -> where, for pairs that cross

    def __post_init__(self):
        self.planes = np.asarray(self.planes, float)
        if not self.endo or not self.endo[0]:
            raise ParameterError("a cardiac study needs at least one stress level and one phase")
        if len(self.epi) != len(self.endo):
            raise ParameterError("endocardial and epicardial contours have different stress levels")
        counts = {len(ph) for lev in (*self.endo, *self.epi) for ph in lev}
        slices = {len(ph) for lev in self.endo for ph in lev} | {len(ph) for lev in self.epi for ph in lev}
        if len({len(lev) for lev in (*self.endo, *self.epi)}) != 1:
            raise ParameterError("every stress level needs the same number of phases")
        if len(slices) != 1:
            raise ParameterError(f"phases have differing slice counts ({sorted(slices)}); every phase "
                                 "needs a contour entry (or None) for every slice")
        del counts
        if self.planes.shape != (self.slices, 3, 3):
            raise ParameterError(f"slice planes must be ({self.slices}, 3, 3), got {self.planes.shape}")
        if self.times is None:
            self.times = np.arange(self.phases, dtype=float)
        self.times = np.asarray(self.times, float)
        if self.times.shape != (self.phases,):
            raise ParameterError(f"{self.phases} phases but {self.times.size} phase times")
        self._check_values()

    def _check_values(self) -> None:
        """Every number the file gives besides the contours, as values: finite plane axes of
        length, finite times, phases that exist, a septum angle in degrees."""
        where = str(self.meta.get("file") or self.name or "the cardiac study")
        for s, (_, u, v) in enumerate(self.planes):
            numbers(self.planes[s].ravel(), f"planes[{s}] (origin, row and column axes)", where, 9)
            if not (np.linalg.norm(u) > 0 and np.linalg.norm(v) > 0):
                raise ParameterError(f"'{where}': planes[{s}] has an axis of length 0; every slice plane needs two "
                                     "axes")
            lengths = (float(np.linalg.norm(u)), float(np.linalg.norm(v)))
            if max(abs(n - 1.0) for n in lengths) > AXIS_TOLERANCE:
                raise ParameterError(f"'{where}': planes[{s}]'s row and column axes are {lengths[0]:.4g} and "
                                     f"{lengths[1]:.4g} long, not 1: a plane's axes are unit vectors (contour points "
                                     "are in mm along them); correct the file")
            if abs(float(np.dot(u, v))) > AXIS_TOLERANCE:
                raise ParameterError(f"'{where}': planes[{s}]'s row and column axes are not at right angles (their "
                                     f"dot product is {float(np.dot(u, v)):.3g}); correct the file")
        self.times = numbers(self.times, "times_ms", where, self.phases)
        for key in ("ed_phase", "es_phase"):
            if self.meta.get(key) is not None:
                self.meta[key] = number(self.meta[key], key, where, whole=True, lo=0, hi=self.phases - 1,
                                        fix=f"phases are numbered from 0 to {self.phases - 1} in this file")
        if self.meta.get("septum_angle_deg") is not None:
            self.meta["septum_angle_deg"] = number(self.meta["septum_angle_deg"], "septum_angle_deg", where,
                                                   lo=-360, hi=360, fix="give the septum's angle in degrees")

    @property
    def levels(self) -> int:
        """Number of stress levels."""
        return len(self.endo)

    @property
    def phases(self) -> int:
        """Number of phases of the cardiac cycle."""
        return len(self.endo[0])

    @property
    def slices(self) -> int:
        """Number of short-axis slices, base to apex."""
        return len(self.endo[0][0])

    def to_patient(self, s: int, points2d: np.ndarray) -> np.ndarray:
        """Slice-plane mm (..., 2) of slice ``s`` -> patient mm (..., 3)."""
        o, u, v = self.planes[s]
        p = np.asarray(points2d, float)
        return o + p[..., :1] * u + p[..., 1:2] * v

    def where(self, lv: int, ph: int, s: int, kind: str | None = None) -> str:
        """'phase 3, slice 2' (level too when there are several), with the contour files."""
        parts = ([f"level {lv + 1}"] if self.levels > 1 else []) + [f"phase {ph + 1}", f"slice {s + 1}"]
        files = [self.sources[(k, lv, ph, s)] for k in ((kind,) if kind else ("endo", "epi"))
                 if (k, lv, ph, s) in self.sources]
        return ", ".join(parts) + (f" ({', '.join(files)})" if files else "")

    def validate(self) -> CardiacStudy:
        """Check every contour (closed, simple, not touching itself, >= 8 points, finite;
        an error names its source) and how each endocardium lies in its epicardium (see the
        module's docstring: touching is kept, slight crossings become touching, real
        crossings leave the pair out with a note). Returns the study."""
        for lv in range(self.levels):
            for ph in range(self.phases):
                for s in range(self.slices):
                    endo, epi = self.endo[lv][ph][s], self.epi[lv][ph][s]
                    if endo is not None:
                        self.endo[lv][ph][s] = endo = check_contour(
                            endo, f"endocardium at {self.where(lv, ph, s, 'endo')}")
                    if epi is not None:
                        self.epi[lv][ph][s] = epi = check_contour(
                            epi, f"epicardium at {self.where(lv, ph, s, 'epi')}")
                    if endo is not None and epi is not None:
                        self._pair(lv, ph, s, endo, epi)
        return self

    def _pair(self, lv, ph, s, endo, epi) -> None:
        out = ~inside(endo, epi)
        if not out.any():
            return
        near = nearest_points(endo[out], epi)
        depth = np.linalg.norm(endo[out] - near, axis=1)
        on = depth < 1e-6                    # on the epicardium: touching, nothing to do
        idx = np.flatnonzero(out)[~on]
        out[np.flatnonzero(out)[on]] = False
        near, depth = near[~on], depth[~on]
        if not out.any():
            return
        if depth.max() <= CROSSING_TOLERANCE_MM and out.mean() <= CROSSING_SPAN:
            fixed = endo.copy()
            fixed[idx] = near
            self.endo[lv][ph][s] = fixed
            self.notes.append(f"{out.sum()} endocardial point(s) at {self.where(lv, ph, s)} lay outside the "
                              f"epicardium by up to {depth.max():.2f} mm; taken as touching it")
            return
        self.left_out[(lv, ph, s)] = self.where(lv, ph, s)
        self.endo[lv][ph][s] = self.epi[lv][ph][s] = None
        self.notes.append(f"left out {self.where(lv, ph, s)}: the endocardium crosses the epicardium "
                          f"({out.sum()} of {len(endo)} points outside, by up to {depth.max():.1f} mm); "
                          "are the two contours of the same slice and phase?")
