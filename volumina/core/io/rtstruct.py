"""DICOM RT Structure Sets (RTSTRUCT): each ROI's closed planar contours filled onto the
study's grid slice by slice, with the ROI's name and display color.

A contour (ContourData: x, y, z triples in patient mm) is taken to the study's index space
and onto the slice nearest its plane; a pixel is inside when its centre lies inside the
contours of its slice by the even-odd rule, so a contour inside another (a hole, or an island
in the hole) needs no orientation or flag. ROIs are filled in the order of their numbers; a
voxel two ROIs claim goes to the later, said in a note. Contours that are not closed planar
(POINT, OPEN_PLANAR) and contours not parallel to the study's slices are left out, said too.
"""
from __future__ import annotations

import numpy as np

from ..errors import VolumeReadError
from ..labels import LabelEntry
from ..lazy import lazy_module
from ..volume import Volume
from .dicom_pixels import field_of
from .header_values import number as header_number
from .label_tables import srgb_to_linear

pydicom = lazy_module("pydicom")

RTSTRUCT_SOP_CLASS = "1.2.840.10008.5.1.4.1.1.481.3"
MAX_COORDINATE_MM = 1e5      # 100 m from the origin: no contour point of a body lies there
PLANE_TOL = 0.25             # slices: a contour's points within this of its mean plane are one plane


def is_rtstruct(ds) -> bool:
    """Whether a dataset (header enough) is an RT Structure Set."""
    return str(ds.get("SOPClassUID", "")) == RTSTRUCT_SOP_CLASS or str(ds.get("Modality", "")) == "RTSTRUCT"


def fill_even_odd(polygons, shape) -> np.ndarray:
    """(rows, cols) bool: pixels whose centres (row r, column c at integer positions) lie
    inside ``polygons`` (each an (n, 2) array of (row, col) vertices, closed implicitly) by
    the even-odd rule over all of them together. Centres on an edge count as inside on the
    top and left edges, outside on the bottom and right (a square of side 4 fills 16)."""
    rows, cols = shape
    toggle = np.zeros((rows, cols + 1), np.int32)
    for poly in polygons:
        p = np.asarray(poly, float)
        if len(p) < 3:
            continue
        y0, x0 = p[:, 0], p[:, 1]
        y1, x1 = np.roll(y0, -1), np.roll(x0, -1)
        lo, hi = np.minimum(y0, y1), np.maximum(y0, y1)
        # rows whose centre line r crosses the edge: lo <= r < hi (half-open: a vertex counts once)
        first = np.ceil(lo).astype(np.int64)
        last = np.ceil(hi).astype(np.int64) - 1
        first, last = np.maximum(first, 0), np.minimum(last, rows - 1)
        count = np.maximum(last - first + 1, 0)
        if not count.any():
            continue
        edge = np.repeat(np.arange(len(p)), count)
        r = np.concatenate([np.arange(a, b + 1) for a, b in zip(first[count > 0], last[count > 0])])
        t = (r - y0[edge]) / (y1[edge] - y0[edge])
        x = x0[edge] + t * (x1[edge] - x0[edge])
        c = np.clip(np.ceil(x).astype(np.int64), 0, cols)           # first column centre at or right of it
        np.add.at(toggle, (r, c), 1)
    return (np.cumsum(toggle, axis=1)[:, :cols] % 2).astype(bool)


def read_rtstruct(path: str, volume: Volume) -> tuple[np.ndarray, dict, list[str]]:
    """(label numbers on the study's grid, {number: LabelEntry}, notes) of the RTSTRUCT at
    ``path``; each ROI's number is its ROINumber."""
    try:
        ds = pydicom.dcmread(path, force=True)
    except (pydicom.errors.InvalidDicomError, OSError, EOFError, ValueError) as err:
        raise VolumeReadError(f"'{path}' is not a readable DICOM file: {err}") from err
    names = {_roi_number(r, "ROINumber", path): str(r.get("ROIName", "") or f"ROI {r.get('ROINumber')}")
             for r in ds.get("StructureSetROISequence", [])}
    to_index = np.linalg.inv(volume.index_to_world())
    nz, ny, nx = volume.shape
    ids = np.zeros(volume.shape, np.uint16)
    table, notes = {}, []
    skipped = {"not closed planar (or of fewer than 3 points)": 0, "not parallel to the slices": 0,
               "outside the study": 0}
    overlap, contours = 0, 0
    rois = [(_roi_number(r, "ReferencedROINumber", path), r) for r in ds.get("ROIContourSequence", [])]
    for number, roi in sorted(rois, key=lambda nr: nr[0]):
        by_slice: dict[int, list] = {}
        for contour in roi.get("ContourSequence", []):
            kind = str(contour.get("ContourGeometricType", "CLOSED_PLANAR"))
            try:
                pts = np.asarray([float(v) for v in contour.ContourData], float).reshape(-1, 3)
            except (AttributeError, TypeError, ValueError) as err:
                raise VolumeReadError(f"'{path}': a contour of ROI {number} has ContourData that is not x, y, z "
                                      "numbers") from err
            contours += 1
            if not np.all(np.isfinite(pts)):
                raise VolumeReadError(f"'{path}': a contour of ROI {number} has points that are not finite numbers")
            far = float(np.abs(pts).max()) if pts.size else 0.0
            if far > MAX_COORDINATE_MM:
                raise VolumeReadError(f"'{path}': a contour of ROI {number} has a point {far:.3g} mm from the "
                                      f"origin, outside any body (at most {MAX_COORDINATE_MM:g} mm); the file is "
                                      "damaged")
            if kind != "CLOSED_PLANAR" or len(pts) < 3:
                skipped["not closed planar (or of fewer than 3 points)"] += 1
                continue
            idx = (np.c_[pts, np.ones(len(pts))] @ to_index.T)[:, :3]
            z = float(np.mean(idx[:, 0]))
            if np.max(np.abs(idx[:, 0] - z)) > PLANE_TOL:
                skipped["not parallel to the slices"] += 1
                continue
            k = int(np.rint(z))
            if not 0 <= k < nz:
                skipped["outside the study"] += 1
                continue
            by_slice.setdefault(k, []).append(idx[:, 1:])
        if not by_slice:
            continue
        for k, polys in by_slice.items():
            inside = fill_even_odd(polys, (ny, nx))
            overlap += int(np.count_nonzero(inside & (ids[k] != 0)))
            ids[k][inside] = number
        color = roi.get("ROIDisplayColor")
        rgb = srgb_to_linear(np.asarray([float(c) for c in color][:3]) / 255.0) if color is not None \
            and len(color) >= 3 else None
        table[number] = LabelEntry(names.get(number, f"ROI {number}"), rgb)
    for why, count in skipped.items():
        if count:
            notes.append(f"{count} contour(s) of '{_name(path)}' are {why} and left out")
    if overlap:
        notes.append(f"{overlap} voxels lie in more than one ROI; each goes to the later ROI")
    present = set(int(v) for v in np.unique(ids) if v)
    if not present:
        if not contours:
            raise VolumeReadError(f"'{path}' holds no contour (its ROIs have no ContourData): nothing to fill")
        if skipped["outside the study"] == contours:
            raise VolumeReadError(f"no contour of '{path}' fills a voxel of the study: it was drawn on another scan "
                                  f"(all {contours} contours lie outside it)")
        why = "; ".join(f"{n} {what}" for what, n in skipped.items() if n)
        raise VolumeReadError(f"no contour of '{path}' fills a voxel of the study: of its {contours} contours, {why}")
    empty = [n for n in names if n not in present]
    if empty:
        notes.append(f"ROI(s) {', '.join(names[n] for n in empty)} fill no voxel of the study")
    return ids, {n: e for n, e in table.items() if n in present}, notes


def _roi_number(item, keyword: str, path: str) -> int:
    """An ROI's number (ROINumber, ReferencedROINumber) checked: a whole number 1 to 65535."""
    return int(header_number(field_of(item, keyword), keyword, path, whole=True, lo=1, hi=65535))


def _name(path: str) -> str:
    return path.replace("\\", "/").rsplit("/", 1)[-1]
