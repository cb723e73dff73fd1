"""A cardiac study: per stress level, per phase and per short-axis slice, a closed
endocardial and epicardial contour, plus each slice's plane in patient millimetres.

Contours are kept in 2D slice-plane millimetres (x along the plane's ``u`` axis, y along
``v``); ``planes[s]`` holds the plane's origin, u and v (unit vectors) in patient LPS mm, so
a contour point (x, y) sits at origin + x u + y v. Slices are ordered from base to apex.
A missing contour is None (Sunnybrook has epicardia at end-diastole only).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import ParameterError
from .contours import check_contour, inside


@dataclass
class CardiacStudy:
    """Short-axis contours of a cardiac study, per stress level, phase and slice, with the slice planes."""
    endo: list                    # [level][phase][slice] -> (n, 2) mm or None
    epi: list
    planes: np.ndarray            # (slices, 3, 3): origin, u, v per slice (patient mm)
    times: np.ndarray | None = None   # (phases,) ms from the R wave
    name: str = "cardiac study"
    meta: dict = field(default_factory=dict)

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

    def validate(self) -> CardiacStudy:
        """Check every contour (closed, simple, >= 8 points, finite) and that each
        endocardium lies inside its epicardium; raises with the slice and phase."""
        for lv in range(self.levels):
            for ph in range(self.phases):
                for s in range(self.slices):
                    where = f"level {lv + 1}, phase {ph + 1}, slice {s + 1}"
                    endo, epi = self.endo[lv][ph][s], self.epi[lv][ph][s]
                    if endo is not None:
                        self.endo[lv][ph][s] = endo = check_contour(endo, f"endocardium at {where}")
                    if epi is not None:
                        self.epi[lv][ph][s] = epi = check_contour(epi, f"epicardium at {where}")
                    if endo is not None and epi is not None and not np.all(inside(endo, epi)):
                        raise ParameterError(f"the endocardium at {where} is not inside the "
                                             "epicardium; check that the two contours are not swapped")
        return self
