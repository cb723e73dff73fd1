"""A synthetic left ventricle over phases, slices and stress levels (4D/5D) whose wall
parameters are known, with configurable regional abnormalities.

Each slice (base at z = 0, apex at z = -(slices - 1) * spacing) has a circular endocardium
around the z axis whose radius shrinks towards the apex and during systole, and an
epicardium at endocardium + wall thickness. With the contraction c(phi) = (1 - cos 2 pi phi) / 2
(0 at end-diastole, 1 at end-systole, phase phi = i / P), at wall angle theta:

    thickness   T = T0 + dT(theta, z) * c(phi - delay(theta, z))
    endo radius r = r0(z) (1 - 0.3 c(phi)) + wobble(theta, z) * sin(2 pi 3 phi)

- hypokinetic region: dT is reduced (``hypo_thickening`` instead of ``thickening``);
- dyssynchronous region: the thickening peaks ``delay`` phases late;
- abnormal-speed region: the wall (both contours together) oscillates with amplitude
  ``wobble`` at three times the heart rate, so its centerline travels further per cycle
  with no change in thickness.
Regions are sectors of the wall (centre angle, width, first/last slice) with a raised-cosine
edge, so contours stay smooth. Stress level l multiplies normal thickening by
(1 + stress_gain * l) and hypokinetic thickening by (1 - stress_loss * l) (ischaemia shows
under stress). :func:`lv_phantom` returns the study and the true per-point values.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import ParameterError
from .orientation import Orientation
from .study import CardiacStudy


@dataclass
class Region:
    """A region of the phantom's wall: an angular sector over a range of slices."""
    centre_deg: float
    width_deg: float
    slices: tuple = (0, 10 ** 6)      # first and last slice index (inclusive)

    def weight(self, theta, s):
        """How much of the region's effect applies at wall angle ``theta`` on slice ``s`` (0 to 1)."""
        d = np.angle(np.exp(1j * (theta - np.radians(self.centre_deg))))
        half = np.radians(self.width_deg) / 2
        w = np.where(np.abs(d) < half, 0.5 * (1 + np.cos(np.pi * d / half)), 0.0)
        return w * (self.slices[0] <= s <= self.slices[1])


@dataclass
class PhantomSpec:
    """The phantom's shape and motion: phases, slices, stress levels and its special regions."""
    phases: int = 20
    slices: int = 10
    levels: int = 1
    points: int = 256                  # points per drawn contour
    spacing_mm: float = 8.0
    base_radius_mm: float = 25.0
    thickness_mm: float = 8.0
    thickening_mm: float = 4.0
    hypo_thickening_mm: float = 1.0
    delay_phases: int = 4
    wobble_mm: float = 2.0
    stress_gain: float = 0.2
    stress_loss: float = 0.3
    hypokinetic: Region | None = field(default_factory=lambda: Region(90, 80, (2, 6)))
    dyssynchronous: Region | None = field(default_factory=lambda: Region(250, 70, (3, 8)))
    fast: Region | None = field(default_factory=lambda: Region(0, 60, (6, 9)))
    period_ms: float = 800.0


def lv_phantom(spec: PhantomSpec | None = None):
    """(CardiacStudy, truth) with truth = {'thickening', 'delay', 'peak_deviation', 'speed',
    'hypokinetic', 'dyssynchronous', 'fast'} as (L, S, N) arrays at the study's own point
    angles theta_k = 2 pi k / N (reference angle 0); 'peak_deviation' is the moment of
    maximum thickness the sampled phases show (equal to 'delay' in whole phases when the
    phase count is even and the delay whole)."""
    sp = spec or PhantomSpec()
    P, S, L, n = sp.phases, sp.slices, sp.levels, sp.points
    if P < 2 or S < 1 or L < 1 or n < 8:
        raise ParameterError("the phantom needs at least 2 phases, 1 slice, 1 level and 8 points")
    theta = 2 * np.pi * np.arange(n) / n
    z = -np.arange(S) * sp.spacing_mm
    depth = np.arange(S) / max(S - 1, 1)                   # 0 at the base, 1 at the apex slice
    r0 = sp.base_radius_mm * np.sqrt(1 - 0.75 * depth ** 2)
    phi = np.arange(P) / P

    def contraction(x):
        return 0.5 * (1 - np.cos(2 * np.pi * x))

    endo = [[[None] * S for _ in range(P)] for _ in range(L)]
    epi = [[[None] * S for _ in range(P)] for _ in range(L)]
    truth = {k: np.zeros((L, S, n)) for k in ("thickening", "delay", "speed", "hypokinetic",
                                               "dyssynchronous", "fast")}
    for lv in range(L):
        for s in range(S):
            w_h = sp.hypokinetic.weight(theta, s) if sp.hypokinetic else np.zeros(n)
            w_d = sp.dyssynchronous.weight(theta, s) if sp.dyssynchronous else np.zeros(n)
            w_f = sp.fast.weight(theta, s) if sp.fast else np.zeros(n)
            normal = sp.thickening_mm * (1 + sp.stress_gain * lv)
            hypo = sp.hypo_thickening_mm * max(0.0, 1 - sp.stress_loss * lv)
            dT = normal + (hypo - normal) * w_h
            delay = sp.delay_phases * w_d                   # phases (fractional at the edges)
            wobble = sp.wobble_mm * w_f
            mid = np.empty((P, n))
            for ph in range(P):
                c = contraction(phi[ph])
                t = sp.thickness_mm + dT * contraction(phi[ph] - delay / P)
                r = r0[s] * (1 - 0.3 * c) + wobble * np.sin(2 * np.pi * 3 * phi[ph])
                ring = np.stack([np.cos(theta), np.sin(theta)], axis=1)
                endo[lv][ph][s] = ring * r[..., None] if np.ndim(r) else ring * r
                epi[lv][ph][s] = ring * (r + t)[:, None]
                mid[ph] = r + t / 2
            truth["thickening"][lv, s] = _discrete_range(sp, dT, delay, contraction)
            truth["delay"][lv, s] = delay                     # phases; see the discrete peak below
            truth["speed"][lv, s] = np.abs(np.roll(mid, -1, axis=0) - mid).sum(axis=0) / P
            truth["hypokinetic"][lv, s] = w_h
            truth["dyssynchronous"][lv, s] = w_d
            truth["fast"][lv, s] = w_f
    # the moment of maximum thickness as the sampled phases show it (for an odd phase count
    # end-systole falls between phases): the phase of the largest sampled thickness, from
    # the median such phase, round the cycle
    peak = np.zeros((L, S, n))
    for lv in range(L):
        for s in range(S):
            t = np.stack([np.linalg.norm(epi[lv][ph][s], axis=1) - np.linalg.norm(endo[lv][ph][s], axis=1)
                          for ph in range(P)])
            peak[lv, s] = np.argmax(t, axis=0)
    med = np.median(peak.reshape(L, -1), axis=1)[:, None, None]
    truth["peak_deviation"] = -(np.mod(-(peak - med) + P / 2.0, P) - P / 2.0)
    # the slices' second in-plane axis points to -y: the heart is placed as a real one is (the
    # septum at the viewer's left in the figure's anterior view), while every in-plane
    # coordinate, angle and parameter stays as defined above
    planes = np.array([[[0.0, 0.0, zz], [1.0, 0.0, 0.0], [0.0, -1.0, 0.0]] for zz in z])
    orientation = Orientation(np.zeros(S), 1, "the phantom's reference direction (where segment 1 begins)")
    study = CardiacStudy(endo=endo, epi=epi, planes=planes, times=phi * sp.period_ms,
                         name="LV phantom", meta={"source": "phantom", "spec": sp, "orientation": orientation})
    return study, truth


def _discrete_range(sp, dT, delay, contraction):
    """max - min of the thickness over the sampled phases (Eq. 4.1 on the truth)."""
    phi = np.arange(sp.phases)[:, None] / sp.phases
    t = dT * contraction(phi - delay / sp.phases)
    return t.max(axis=0) - t.min(axis=0)
