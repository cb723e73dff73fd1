"""Cardiac studies from label masks (NIfTI 3D or 4D, short-axis slices along the array's
slice axis), with a selectable label convention.

Per slice and time, the endocardium is the boundary of the LV cavity label and the
epicardium the boundary of cavity + myocardium, traced at the 0.5 level by marching squares
(edge midpoints of a binary mask: sub-pixel, half-pixel steps, smoothed later by the
contours' periodic spline); the largest closed loop is kept. A slice without myocardium (or
cavity) gets no contour there, and ``meta['missing']`` lists it (the parameters then say
what they could not compute).
"""
from __future__ import annotations

import numpy as np

from ..errors import ParameterError, VolumeReadError
from ..lazy import lazy_module
from ..vocabulary import Term, Vocabulary
from .orientation import from_rv_contact
from .study import CardiacStudy

nib = lazy_module("nibabel")

CONVENTIONS = Vocabulary("label convention", [
    Term("acdc", "ACDC", "1 right ventricle, 2 myocardium, 3 left-ventricle cavity",
         value={"rv": 1, "myocardium": 2, "lv": 3}),
    Term("mnms", "M&Ms / UK Biobank", "1 left-ventricle cavity, 2 myocardium, 3 right ventricle",
         value={"lv": 1, "myocardium": 2, "rv": 3}),
])

# marching squares: corner bits (top-left 1, top-right 2, bottom-right 4, bottom-left 8);
# edges 0 top, 1 right, 2 bottom, 3 left. Saddles (5, 10) are split so that the inside
# corners stay connected (mask is 1 inside).
_SEGMENTS = {1: [(3, 0)], 2: [(0, 1)], 3: [(3, 1)], 4: [(1, 2)], 5: [(3, 2), (1, 0)], 6: [(0, 2)],
             7: [(3, 2)], 8: [(2, 3)], 9: [(2, 0)], 10: [(0, 3), (2, 1)], 11: [(2, 1)], 12: [(1, 3)],
             13: [(1, 0)], 14: [(0, 3)]}


def _edge_point(i, j, e):
    """Midpoint of edge e of cell (row i, col j), as (row, col) in pixel units, doubled
    to stay integral."""
    return {0: (2 * i, 2 * j + 1), 1: (2 * i + 1, 2 * j + 2), 2: (2 * i + 2, 2 * j + 1),
            3: (2 * i + 1, 2 * j)}[e]


def largest_contour(mask: np.ndarray) -> np.ndarray | None:
    """The largest closed boundary of a 2D boolean mask as (n, 2) (col, row) pixel
    coordinates (pixel centres at whole numbers), or None when the mask is empty."""
    m = np.pad(np.asarray(mask, bool), 1)
    if not m.any():
        return None
    tl, tr, br, bl = m[:-1, :-1], m[:-1, 1:], m[1:, 1:], m[1:, :-1]
    case = tl * 1 + tr * 2 + br * 4 + bl * 8
    nxt = {}
    for i, j in zip(*np.nonzero((case > 0) & (case < 15))):
        for a, b in _SEGMENTS[int(case[i, j])]:
            nxt[_edge_point(i, j, a)] = _edge_point(i, j, b)
    loops, seen = [], set()
    for start in list(nxt):
        if start in seen:
            continue
        loop, p = [], start
        while p not in seen and p in nxt:
            seen.add(p)
            loop.append(p)
            p = nxt[p]
        if len(loop) >= 3 and p == start:
            loops.append(np.array(loop, float) / 2.0 - 1.0)    # undo doubling and padding offset
    if not loops:
        return None

    def area(lp):
        y, x = lp[:, 0], lp[:, 1]
        return abs(0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
    best = max(loops, key=area)      # (row, col), cell corners being pixel centres
    return np.stack([best[:, 1], best[:, 0]], axis=1)


def study_from_labels(labels: np.ndarray, spacing, planes: np.ndarray, times=None,
                      convention: str = "acdc", name: str = "label masks") -> CardiacStudy:
    """``labels`` (t, z, y, x) or (z, y, x) integers; ``spacing`` (row mm, col mm);
    ``planes`` (z, 3, 3) slice origin, u (along columns), v (along rows)."""
    if convention not in CONVENTIONS:
        raise ParameterError(f"unknown label convention '{convention}'; choose {', '.join(CONVENTIONS)}")
    lab = np.asarray(labels)
    if lab.ndim == 3:
        lab = lab[None]
    if lab.ndim != 4:
        raise ParameterError(f"a label map must be 3D or 4D, got {lab.ndim}D")
    c = CONVENTIONS.value(convention)
    if not np.any(lab == c["lv"]) or not np.any(lab == c["myocardium"]):
        raise ParameterError(f"no LV cavity ({c['lv']}) or myocardium ({c['myocardium']}) label under the "
                             f"'{convention}' convention; is it the other one ({', '.join(CONVENTIONS)})?")
    row_mm, col_mm = (float(s) for s in spacing)
    T, Z = lab.shape[:2]
    endo = [[None] * Z for _ in range(T)]
    epi = [[None] * Z for _ in range(T)]
    missing = []
    for t in range(T):
        for z in range(Z):
            cav = lab[t, z] == c["lv"]
            wall = cav | (lab[t, z] == c["myocardium"])
            if not (lab[t, z] == c["myocardium"]).any() or not cav.any():
                missing.append((t, z))
                continue
            for target, mask in ((endo, cav), (epi, wall)):
                px = largest_contour(mask)
                target[t][z] = np.stack([px[:, 0] * col_mm, px[:, 1] * row_mm], axis=1)
    sources = {(k, 0, t, z): f"{name} frame {t + 1} slice {z + 1}" for t in range(T) for z in range(Z)
               for k in ("endo", "epi")}
    orientation = _rv_orientation(lab, c, endo, epi, (row_mm, col_mm), planes)
    study = CardiacStudy(endo=[endo], epi=[epi], planes=planes, times=times, name=name,
                         meta={"source": "labels", "convention": convention, "missing": missing,
                               **({"orientation": orientation} if orientation else {})},
                         sources=sources)
    return study.validate()


RV_CONTACT_PX = 2      # the RV counts as touching an epicardial point within this many pixels


def _dilate(mask: np.ndarray, r: int) -> np.ndarray:
    out = mask.copy()
    p = np.pad(mask, r)
    for dy in range(-r, r + 1):
        for dx in range(-r, r + 1):
            out |= p[r + dy:r + dy + mask.shape[0], r + dx:r + dx + mask.shape[1]]
    return out


def _rv_orientation(lab, c, endo, epi, spacing, planes):
    """The anterior RV insertion per slice (orientation.from_rv_contact) from the frame
    with the largest LV cavity, or None without an RV label."""
    rv = lab == c["rv"]
    if not rv.any():
        return None
    row_mm, col_mm = spacing
    t = int(np.argmax((lab == c["lv"]).sum(axis=(1, 2, 3))))
    pts, near, centres = [], [], []
    for z in range(lab.shape[1]):
        e, n = epi[t][z], endo[t][z]
        if e is None or n is None or not rv[t, z].any():
            pts.append(None), near.append(None), centres.append(None)
            continue
        grown = _dilate(rv[t, z], RV_CONTACT_PX)
        col = np.clip(np.rint(e[:, 0] / col_mm).astype(int), 0, grown.shape[1] - 1)
        row = np.clip(np.rint(e[:, 1] / row_mm).astype(int), 0, grown.shape[0] - 1)
        pts.append(e)
        near.append(grown[row, col])
        centres.append(n.mean(axis=0))
    return from_rv_contact(pts, near, planes, centres)


def read_label_nifti(path: str, convention: str = "acdc") -> CardiacStudy:
    """A NIfTI label map (x, y, z[, t]) as a cardiac study (slices along z, base first as
    stored)."""
    try:
        img = nib.load(path)
        data = np.asarray(img.dataobj)
    except (OSError, ValueError, nib.filebasedimages.ImageFileError) as err:
        raise VolumeReadError(f"cannot read label map {path}: {err}") from err
    if data.ndim not in (3, 4):
        raise VolumeReadError(f"{path}: a label map must be 3D or 4D, got {data.ndim}D")
    if not np.issubdtype(data.dtype, np.integer) and not np.allclose(data, np.rint(data)):
        raise VolumeReadError(f"{path}: labels must be whole numbers")
    aff = img.affine
    ras_to_lps = np.diag([-1.0, -1.0, 1.0])
    cols = ras_to_lps @ aff[:3, :3]                 # world step per index (i, j, k) = (x, y, z)
    sx, sy = np.linalg.norm(cols[:, 0]), np.linalg.norm(cols[:, 1])
    u, v = cols[:, 0] / sx, cols[:, 1] / sy
    planes = np.array([[ras_to_lps @ (aff[:3, 3] + aff[:3, 2] * k), u, v] for k in range(data.shape[2])])
    # (x, y, z[, t]) -> (t, z, y, x): rows are y (v), columns x (u)
    arr = np.moveaxis(data, (2, 1, 0), (-3, -2, -1)) if data.ndim == 3 else \
        np.transpose(data, (3, 2, 1, 0))
    zooms = img.header.get_zooms()
    times = np.arange(arr.shape[0] if arr.ndim == 4 else 1) * (float(zooms[3]) if len(zooms) > 3 else 1.0)
    return study_from_labels(np.rint(arr).astype(int), (sy, sx), planes, times, convention,
                             name=path.rsplit("/", 1)[-1])
