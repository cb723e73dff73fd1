"""Left-ventricle wall parameters of thesis 4.2: wall thickness on the iterative centerline
(4.2.1), thickening (Eq. 4.1), moment of maximum thickness (4.2.3), wall speed (Eq. 4.2).

Correspondence across phases and slices: every contour is resampled to ``points`` equally
spaced points, counter-clockwise in the slice plane, starting where the ray from the LV
centre (the endocardium's centroid in that phase) at ``reference_angle`` crosses it. Point k
is therefore the same wall position (the same fraction of the way round from the reference
direction, e.g. the anterior RV insertion) in every phase, and parameters are arrays
(level, [phase,] slice, point).

Centerline (4.2.1): C1 = means of each epicardial point and its nearest endocardial point,
C2 = the same from the endocardium, each a periodic cubic spline resampled as above; then
again with C1 and C2 as the contours, until C1 and C2 are within ``tolerance`` mm of each
other (the iterations used are returned; the thesis found 3 enough). Thickness is the
distance between the crossings of the centerline normal with the epi- and endocardium.

Real walls touch, bend and fold, so the crossings are searched locally: only the contour
edges near the corresponding point (``NORMAL_WINDOW`` either side), and a crossing pair
counts only if the thickness it gives is at most ``FALLBACK_FACTOR`` times the nearest-point
thickness there plus ``FALLBACK_MARGIN_MM`` (an oblique normal is longer than the wall, a far-wall hit far
longer). Where no such pair is found the point takes its nearest-point thickness and is
counted (``fallback``; the notes say how many). The nearest-point thickness is symmetric:
the mean, per centerline point, of the epicardial point's distance to the endocardium and
the endocardial point's distance to the epicardium.

The reference direction (point 0, where AHA segment 1 begins: the anterior RV insertion)
comes per slice from core/cardiac/orientation.py unless ``reference_angle`` is given.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import ParameterError
from ..parallel import on_every_core
from ..vocabulary import Term, Vocabulary
from . import contours as contour_math
from .orientation import orientation_of
from .phases import ed_es
from .strain import circumferential_strain
from .study import CardiacStudy

BATCH = 32          # contour pairs per vectorised step (keeps the n x n temporaries small)
NORMAL_WINDOW = 16  # fine-contour edges (of 2 x points) tried either side of the corresponding one
FALLBACK_FACTOR, FALLBACK_MARGIN_MM = 1.5, 1.0

# The parameters a person can show: label (a figure's title), description and unit.
PARAMETERS = Vocabulary("cardiac parameter", [
    Term("thickness", "Wall thickness", "Wall thickness on the centerline normal (thesis 4.2.1)", "mm"),
    Term("percent", "Systolic wall thickening", "(WT_ES - WT_ED) / WT_ED x 100 at each wall point; per AHA segment "
         "the ratio of its means", "%"),
    Term("thickening", "Wall thickening", "Maximum minus minimum thickness over the cycle (Eq. 4.1)", "mm"),
    Term("mmt", "Moment of maximum thickness", "Phases from the median phase of maximum thickness (4.2.3)",
         "phases"),
    Term("speed", "Wall speed", "Centerline distance travelled per phase over the cycle (Eq. 4.2)", "mm/phase"),
    Term("strain", "Circumferential strain", "Mid-wall length change, ED to ES: (L_ES - L_ED) / L_ED x 100 of each "
         "point's share of the centerline (strain.py); per AHA segment and overall of the summed lengths", "%"),
])

# Fixed scales (lo, hi in the parameter's unit) that make figures of different patients
# comparable: a color means the same value on every figure drawn with them (`--scale
# clinical`). Normal LV walls: 6-12 mm thick at end-diastole, thickening by 30-60 % (a
# dyskinetic wall thins: below 0), a few mm of absolute thickening, moments within a few
# phases of the median, speeds of a few mm per phase.
CLINICAL_SCALES = {"thickness": (0.0, 20.0), "percent": (-20.0, 80.0), "thickening": (0.0, 10.0),
                   "mmt": (-5.0, 5.0), "speed": (0.0, 5.0), "strain": (-30.0, 10.0)}


@dataclass
class WallParameters:
    """Every wall parameter of a study, per stress level, phase, slice and contour point."""
    points: int
    thickness: np.ndarray            # (L, P, S, N) mm on the centerline normal; NaN: no contours
    thickness_nearest: np.ndarray    # (L, P, S, N) mm, epicardial point to nearest endocardium
    centerline: np.ndarray           # (L, P, S, N, 3) patient mm
    epi_points: np.ndarray           # (L, P, S, N, 3) the resampled epicardium (mesh vertices)
    endo_points: np.ndarray          # (L, P, S, N, 3) the resampled endocardium
    iterations: np.ndarray           # (L, P, S) centerline iterations (0: not computed)
    thickening: np.ndarray           # (L, S, N) mm, Eq. 4.1
    max_phase: np.ndarray            # (L, S, N) phase index of maximum thickness
    mmt: np.ndarray                  # (L, S, N) phases from the median phase of maximum thickness
    speed: np.ndarray                # (L, S, N) mm per phase, Eq. 4.2
    percent: np.ndarray | None = None    # (L, S, N) % systolic thickening, ED to ES (report.ed_es)
    strain: np.ndarray | None = None     # (L, S, N) % mid-wall circumferential strain, ED to ES (strain.py)
    fallback: np.ndarray | None = None   # (L, P, S) points that took the nearest-point thickness
    reference: np.ndarray | None = None  # (S,) reference angle per slice (radians, slice plane)
    septum_sign: int = 1                 # +1: the septum lies counter-clockwise of the reference
    notes: list = field(default_factory=list)   # what could not be computed, and why


def centerline_pairs(epi: np.ndarray, endo: np.ndarray, centre: np.ndarray, angle: float,
                     tolerance: float = 1e-2, max_iterations: int = 20):
    """The iterative centerline of (B, N, 2) resampled epi/endo contour pairs; returns
    (centerline (B, N, 2), iterations (B,), final gap (B,) mm)."""
    c1, c2 = epi, endo
    n = epi.shape[-2]
    window = None                 # nearest vertices by one matrix product over all points
    iters = np.zeros(len(epi), int)
    gap = np.full(len(epi), np.inf)
    active = np.ones(len(epi), bool)
    for it in range(1, max_iterations + 1):
        a = np.nonzero(active)[0]
        if a.size == 0:
            break
        m1 = 0.5 * (c1[a] + contour_math.nearest_points(c1[a], c2[a], window))
        m2 = 0.5 * (c2[a] + contour_math.nearest_points(c2[a], c1[a], window))
        ang = np.broadcast_to(np.asarray(angle, float), (len(epi),))[a]
        new1 = _respline(m1, n, centre[a], ang)
        new2 = _respline(m2, n, centre[a], ang)
        # C1 and C2 are resampled from the same reference ray with the same count: at
        # convergence their points pair up, so the pointwise gap bounds the distance
        g = np.linalg.norm(new1 - new2, axis=-1).max(axis=-1)
        c1[a], c2[a] = new1, new2
        gap[a], iters[a] = g, it
        active[a] = g > tolerance
    return 0.5 * (c1 + c2), iters, gap


def _direction(angle):
    """Unit direction(s) (..., 2) of angle(s) in the slice plane."""
    a = np.asarray(angle, float)
    return np.stack([np.cos(a), np.sin(a)], axis=-1)


def _respline(points, n, centre, angle):
    """A periodic cubic spline through the means, resampled from the reference ray."""
    fine = contour_math.periodic_spline(points, n * 4)
    start = contour_math.ray_hit(fine, centre, _direction(angle))
    return contour_math.arc_resample(fine, start, n)


def normal_thickness(centre_line, epi_fine, endo_fine, nearest):
    """Distance between the local crossings of each centerline normal with the epicardium
    (outward) and the endocardium (inward), (B, N); where none is found, or the pair is
    implausibly long for the wall (see the module docstring), ``nearest`` (B, N) instead.
    Returns (thickness, fell back (B, N) bool)."""
    normals = contour_math.outward_normals(centre_line)
    out = contour_math.line_hits(centre_line, normals, epi_fine, window=NORMAL_WINDOW, side=0,
                                 everywhere=False)[..., 0]
    inn = contour_math.line_hits(centre_line, normals, endo_fine, window=NORMAL_WINDOW, side=1,
                                 everywhere=False)[..., 1]
    t = out - inn
    with np.errstate(invalid="ignore"):
        bad = ~np.isfinite(t) | (t > FALLBACK_FACTOR * nearest + FALLBACK_MARGIN_MM)
    return np.where(bad, nearest, t), bad


def symmetric_nearest_thickness(epi, endo):
    """Per corresponding point pair (..., N, 2): the mean of the epicardial point's distance
    to the endocardium and the endocardial point's distance to the epicardium."""
    d1 = np.linalg.norm(epi - contour_math.nearest_points(epi, endo), axis=-1)
    d2 = np.linalg.norm(endo - contour_math.nearest_points(endo, epi), axis=-1)
    return 0.5 * (d1 + d2)


def _resampled(contours, counts, centres, angles):
    """Resample a list of (n_i, 2) contours to each of ``counts`` points (one spline per
    contour, from its own reference angle); batched per point count."""
    outs = tuple(np.empty((len(contours), n, 2)) for n in counts)
    by_len = {}
    for i, c in enumerate(contours):
        by_len.setdefault(len(c), []).append(i)
    for _, idx in by_len.items():
        stack = np.stack([contours[i] for i in idx])
        for out, r in zip(outs, contour_math.resample(stack, tuple(counts), centre=centres[idx],
                                                      reference_angle=angles[idx])):
            out[idx] = r
    return outs


def wall_parameters(study: CardiacStudy, points: int = 128, reference_angle=None,
                    tolerance: float = 1e-2, max_iterations: int = 20) -> WallParameters:
    """All 4.2 parameters of ``study`` (validated contours). Thickening, moment of maximum
    thickness and speed need both contours in every phase; where a slice lacks them the
    values are NaN and ``notes`` says so. ``reference_angle`` (radians, one or one per
    slice): where point 0 lies; None takes the study's orientation (orientation.py)."""
    if isinstance(points, bool) or not isinstance(points, (int, np.integer)) or not 8 <= points <= 4096:
        raise ParameterError(f"use 8 to 4096 points per contour, not {points}")
    L, P, S, N = study.levels, study.phases, study.slices, int(points)
    orient = orientation_of(study)
    ref = orient.reference if reference_angle is None else np.broadcast_to(np.asarray(reference_angle, float), (S,))
    thick = np.full((L, P, S, N), np.nan)
    near = np.full((L, P, S, N), np.nan)
    centre3 = np.full((L, P, S, N, 3), np.nan)
    epi3, endo3 = centre3.copy(), centre3.copy()
    iters = np.zeros((L, P, S), int)
    fallback = np.zeros((L, P, S), int)
    keys = [(lv, ph, s) for lv in range(L) for ph in range(P) for s in range(S)
            if study.epi[lv][ph][s] is not None and study.endo[lv][ph][s] is not None]
    notes = list(study.notes)
    missing = [(lv, ph, s) for lv in range(L) for ph in range(P) for s in range(S)
               if study.epi[lv][ph][s] is None or study.endo[lv][ph][s] is None]
    if missing:
        notes.append(f"both contours are drawn in {L * P * S - len(missing)} of the {L * P * S} (level, phase, "
                     "slice) images: wall parameters are measured there only, blank (NaN) elsewhere; hand-drawn "
                     "studies often draw the epicardium at end-diastole only (Sunnybrook does)")
    def measure(chunk):
        endo = [study.endo[lv][ph][s] for lv, ph, s in chunk]
        epi = [study.epi[lv][ph][s] for lv, ph, s in chunk]
        angles = ref[[s for _, _, s in chunk]]
        centres = np.stack([contour_math.counter_clockwise(e).mean(axis=0) for e in endo])
        r_endo, fine_endo = _resampled(endo, (N, 2 * N), centres, angles)
        r_epi, fine_epi = _resampled(epi, (N, 2 * N), centres, angles)
        line, it, _ = centerline_pairs(r_epi.copy(), r_endo.copy(), centres, angles,
                                       tolerance, max_iterations)
        d = symmetric_nearest_thickness(r_epi, r_endo)
        t, fell = normal_thickness(line, fine_epi, fine_endo, d)
        return chunk, t, d, fell, it, line, r_epi, r_endo

    # NumPy releases the GIL in its array loops: batches run on every core
    results = on_every_core(measure, [keys[b0:b0 + BATCH] for b0 in range(0, len(keys), BATCH)])
    for chunk, t, d, fell, it, line, r_epi, r_endo in results:
        for j, (lv, ph, s) in enumerate(chunk):
            thick[lv, ph, s], near[lv, ph, s], iters[lv, ph, s] = t[j], d[j], it[j]
            fallback[lv, ph, s] = int(fell[j].sum())
            centre3[lv, ph, s] = study.to_patient(s, line[j])
            epi3[lv, ph, s] = study.to_patient(s, r_epi[j])
            endo3[lv, ph, s] = study.to_patient(s, r_endo[j])
    complete = ~np.isnan(thick).any(axis=(1, 3))            # (L, S): every phase measured
    if P < 2:
        notes.append("one phase only: thickening, moment of maximum thickness and speed need a cycle")
    elif not complete.all():
        bad = [f"level {lv + 1} slice {s + 1}" for lv, s in zip(*np.nonzero(~complete))]
        notes.append("thickening, moment of maximum thickness and speed need both contours in "
                     f"every phase; not computed for {len(bad)} slice(s): {', '.join(bad[:6])}"
                     + (" ..." if len(bad) > 6 else ""))
    with np.errstate(invalid="ignore"):
        thickening = wall_thickening(thick)
        max_phase, mmt = moment_of_maximum_thickness(thick)
        speed = wall_speed(centre3)
    if P < 2:
        thickening[:] = mmt[:] = speed[:] = np.nan
    if fallback.any():
        worst = sorted(((int(fallback[k]), k) for k in zip(*np.nonzero(fallback))), reverse=True)
        notes.append(f"{int(fallback.sum())} point(s) took the nearest-point thickness (no local crossing "
                     "of the centerline normal): " + ", ".join(f"{n} at {study.where(*k)}" for n, k in worst[:4])
                     + (" ..." if len(worst) > 4 else ""))
    percent, strain = systolic_changes(study, thick, centre3)
    return WallParameters(points=N, thickness=thick, thickness_nearest=near, centerline=centre3,
                          epi_points=epi3, endo_points=endo3, percent=percent, strain=strain,
                          iterations=iters, thickening=thickening, max_phase=max_phase, mmt=mmt,
                          speed=speed, fallback=fallback, reference=ref, septum_sign=orient.septum_sign,
                          notes=notes)


def systolic_changes(study, thick: np.ndarray, centre3: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """((L, S, N) percent systolic thickening, (L, S, N) mid-wall circumferential strain),
    end-diastole to end-systole of each stress level (NaN where ED/ES is unknown)."""
    L, _, S, N = thick.shape
    percent = np.full((L, S, N), np.nan)
    strain = np.full((L, S, N), np.nan)
    for lv in range(L):
        ed, es, _ = ed_es(study, lv)
        if ed is not None and es is not None and ed != es:
            with np.errstate(invalid="ignore", divide="ignore"):
                percent[lv] = np.where(thick[lv, ed] > 0, (thick[lv, es] - thick[lv, ed]) / thick[lv, ed] * 100.0,
                                       np.nan)
            strain[lv] = circumferential_strain(centre3[lv:lv + 1], ed, es)[0]
    return percent, strain


def wall_thickening(thickness: np.ndarray) -> np.ndarray:
    """Eq. 4.1: max_i WT_i - min_i WT_i over the phases (axis 1 of (L, P, S, N))."""
    return np.max(thickness, axis=1) - np.min(thickness, axis=1)


def moment_of_maximum_thickness(thickness: np.ndarray):
    """4.2.3: the phase of maximum thickness per point, and its deviation from the median
    of those phases over the whole data set (per stress level), in phases. The phases form
    a cycle, so the deviation is taken round it, in (-P/2, P/2]: a point peaking in the
    first phase while the wall peaks in the last is one phase late, not P - 1 early."""
    P = thickness.shape[1]
    t = np.where(np.isnan(thickness), -np.inf, thickness)
    phase = np.argmax(t, axis=1).astype(float)                 # (L, S, N)
    phase[np.isnan(thickness).any(axis=1)] = np.nan
    flat = phase.reshape(phase.shape[0], -1)
    median = np.array([np.median(r[~np.isnan(r)]) if np.any(~np.isnan(r)) else np.nan for r in flat])
    dev = phase - median[:, None, None]
    dev = -(np.mod(-dev + P / 2.0, P) - P / 2.0)               # into (-P/2, P/2]
    return phase, dev


def wall_speed(centerline: np.ndarray) -> np.ndarray:
    """Eq. 4.2: the distance a centerline point travels over the cycle (the last phase
    back to the first closes it) divided by the number of phases; (L, P, S, N, 3) ->
    (L, S, N) mm per phase."""
    step = np.roll(centerline, -1, axis=1) - centerline
    return np.linalg.norm(step, axis=-1).sum(axis=1) / centerline.shape[1]


def index_thickness(epi: np.ndarray, endo: np.ndarray) -> np.ndarray:
    """The naive method 4.2.1 warns against: distance between points of equal index."""
    return np.linalg.norm(epi - endo, axis=-1)
