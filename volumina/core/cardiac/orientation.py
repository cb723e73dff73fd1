"""Anatomical orientation of the short-axis slices (AHA, Cerqueira et al. 2002): AHA segment 1
begins at the anterior right-ventricular insertion, and the septum lies between the two RV
insertions. Volumina puts contour point 0 on the anterior insertion's direction (from the LV
centre) and numbers the segments from there towards the septum.

Where it comes from, in this order:
- a label map with a right-ventricle label (ACDC, M&Ms): the insertions found per slice
  where the RV touches the epicardium (``from_rv_contact``), stored by the reader in
  ``study.meta["orientation"]``;
- a septum direction a person gives (``--septum-angle``, the panel, ``septum_angle_deg`` in
  Volumina's contour files): degrees counter-clockwise from the image's +x axis as the image
  is displayed (x to the right, y down: the slice plane's u and v), e.g. 180 = image left;
- otherwise the standard short-axis view is assumed: septum at the image's left (180).
The anterior insertion is 60 degrees from the septum's centre, on the side that points to
the patient's anterior (LPS -y); a figure says which of the three was used.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError

DEFAULT_SEPTUM_DEG = 180.0       # standard short-axis view: the RV on the image's left
INSERTION_FROM_SEPTUM_DEG = 60.0


@dataclass
class Orientation:
    """Point 0's direction per slice (``reference``, radians in the slice plane's x-y
    axes, from the LV centre: the anterior RV insertion), which way the septum lies from it
    (``septum_sign`` +1: counter-clockwise in x-y), and a sentence saying how it was found."""
    reference: np.ndarray
    septum_sign: int
    source: str


def _screen_to_plane(deg):
    """Displayed-image degrees (counter-clockwise, y down) -> slice-plane radians in x-y."""
    return -np.radians(deg)


def from_septum_angle(planes: np.ndarray, septum_deg: float, source: str) -> Orientation:
    """The orientation of slices ``planes`` (S, 3, 3) whose septum lies at ``septum_deg``."""
    if not np.isfinite(septum_deg):
        raise ParameterError(f"the septum angle must be a number of degrees, got {septum_deg}")
    s = _screen_to_plane(septum_deg)
    half = np.radians(INSERTION_FROM_SEPTUM_DEG)
    refs, signs = [], []
    for _, u, v in np.asarray(planes, float):
        # of the two insertions, the anterior one points to the patient's front (LPS -y)
        cand = [(s - half, +1), (s + half, -1)]
        ys = [(np.cos(a) * u + np.sin(a) * v)[1] for a, _ in cand]
        a, sign = cand[int(np.argmin(ys))]
        refs.append(a)
        signs.append(sign)
    sign = 1 if sum(signs) >= 0 else -1
    return Orientation(np.asarray(refs), sign, source)


def from_rv_contact(epi_by_slice, rv_near_by_slice, planes, centres) -> Orientation | None:
    """From the RV's contact with the epicardium: per slice, ``epi_by_slice[s]`` (n, 2)
    epicardial points (mm), ``rv_near_by_slice[s]`` (n,) bool: is the RV next to that point;
    ``centres[s]`` the LV centre. The longest run of contact points round the wall spans
    the septum; its ends are the insertions. Slices without contact take the others'
    circular mean. None when no slice touches the RV."""
    S = len(planes)
    refs = np.full(S, np.nan)
    signs = []
    for s in range(S):
        pts, near = epi_by_slice[s], rv_near_by_slice[s]
        if pts is None or near is None or not np.any(near) or np.all(near):
            continue
        n = len(near)
        start = int(np.argmin(near))                   # a point off the RV: runs cannot wrap
        rolled = np.roll(near, -start)
        best, run = (0, 0), None
        for i, on in enumerate(np.append(rolled, False)):
            if on and run is None:
                run = i
            elif not on and run is not None:
                if i - run > best[1] - best[0]:
                    best = (run, i)
                run = None
        ends = [(best[0] + start) % n, (best[1] - 1 + start) % n]
        mid = (best[0] + (best[1] - best[0]) // 2 + start) % n
        ang = [np.arctan2(*(pts[k] - centres[s])[::-1]) for k in (*ends, mid)]
        _, u, v = planes[s]
        ys = [(np.cos(a) * u + np.sin(a) * v)[1] for a in ang[:2]]
        anterior = int(np.argmin(ys))
        refs[s] = ang[anterior]
        signs.append(1 if np.angle(np.exp(1j * (ang[2] - ang[anterior]))) > 0 else -1)
    if not signs:
        return None
    known = np.isfinite(refs)
    refs[~known] = np.angle(np.exp(1j * refs[known]).mean())
    return Orientation(refs, 1 if sum(signs) >= 0 else -1,
                       f"segment 1 from the anterior RV insertion, found on {known.sum()} of {S} slices")


def orientation_of(study, septum_deg: float | None = None) -> Orientation:
    """The study's orientation by the rules above (``septum_deg`` overrides a study's own
    septum angle, never a label map's RV insertions)."""
    found = study.meta.get("orientation")
    if isinstance(found, Orientation):
        return found
    if septum_deg is not None:
        return from_septum_angle(study.planes, septum_deg, f"septum at {septum_deg:g} degrees (as given)")
    if study.meta.get("septum_angle_deg") is not None:
        deg = float(study.meta["septum_angle_deg"])
        how = study.meta.get("septum_angle_from", "from the study file")
        return from_septum_angle(study.planes, deg, f"septum at {deg:g} degrees ({how})")
    return from_septum_angle(study.planes, DEFAULT_SEPTUM_DEG,
                             f"septum assumed at the image's left ({DEFAULT_SEPTUM_DEG:g} degrees); "
                             "give --septum-angle if it lies elsewhere")
