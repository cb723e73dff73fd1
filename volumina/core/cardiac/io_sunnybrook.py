"""Sunnybrook Cardiac Data contours (``IM-0001-NNNN-icontour-manual.txt`` / ``ocontour``: one
``x y`` pixel pair per line, column and row of DICOM image NNNN = InstanceNumber, implicitly
closed), placed through the matching image's geometry.

Slices are the distinct ImagePositionPatient planes of the series, ordered along the slice
normal from base to apex (the side with the larger cavity is the base), phases by
TriggerTime. Contour points become slice-plane mm: x = column * column spacing along the
image's row direction, y = row * row spacing along its column direction; ``planes`` maps
them to patient space (origin = ImagePositionPatient of the slice).
"""
from __future__ import annotations

import glob
import os
import re

import numpy as np

from ..errors import VolumeReadError
from ..io.dicom import field_of, position_of, trigger_time, unit_axes
from ..io.header_values import number, numbers
from ..lazy import lazy_module
from .contours import signed_area
from .study import CardiacStudy

pydicom = lazy_module("pydicom")

_NAME = re.compile(r"IM-\d+-(\d+)-([io])contour-manual\.txt$")
MAX_CONTOUR_BYTES = 4 << 20


def read_contour_file(path: str) -> np.ndarray:
    """One Sunnybrook contour file: (n, 2) points (column, row in pixels)."""
    try:
        with open(path, "rb") as f:
            raw = f.read(MAX_CONTOUR_BYTES + 1)
    except OSError as err:
        raise VolumeReadError(f"cannot read contour file {path}: {err.strerror}") from err
    if len(raw) > MAX_CONTOUR_BYTES:
        raise VolumeReadError(f"{path} is larger than a contour file can be ({MAX_CONTOUR_BYTES >> 20} MB)")
    if not raw.strip():
        raise VolumeReadError(f"the contour file {path} is empty; it should hold one 'x y' pair per line")
    try:
        pts = np.loadtxt(raw.decode("ascii").splitlines(), dtype=float, ndmin=2)
    except (UnicodeDecodeError, ValueError) as err:
        raise VolumeReadError(f"{path} is not a contour file (one 'x y' pair of numbers per line): "
                              f"{str(err).splitlines()[0]}") from err
    if pts.shape[1] != 2:
        raise VolumeReadError(f"{path}: each line must hold two numbers (x y), found {pts.shape[1]}")
    return pts


def read_sunnybrook(folder: str) -> CardiacStudy:
    """A study from a Sunnybrook case folder holding ``dicom/``, ``i-contours/``, ``o-contours/``."""
    dicom_dir = os.path.join(folder, "dicom")
    files = sorted(glob.glob(os.path.join(dicom_dir, "*.dcm")))
    if not files:
        raise VolumeReadError(f"no DICOM files in {dicom_dir}")
    headers, times_of, spacing_of, positions = _read_headers(files)
    any_ds = next(iter(headers.values()))
    row_dir, col_dir = unit_axes(field_of(any_ds, "ImageOrientationPatient"), any_ds.filename)
    normal = np.cross(row_dir, col_dir)
    depth = {n: float(p @ normal) for n, p in positions.items()}
    levels = np.unique(np.round(list(depth.values()), 2))
    slice_of = {n: int(np.argmin(np.abs(levels - depth[n]))) for n in headers}
    # each slice is its own cine acquisition: the phase is the image's rank by TriggerTime
    # within its slice, and a phase's time the mean over the slices
    per_slice = {}
    for n, s in slice_of.items():
        per_slice.setdefault(s, []).append(n)
    counts = {len(v) for v in per_slice.values()}
    if len(counts) != 1:
        raise VolumeReadError(f"slices have differing phase counts ({sorted(counts)}) in {dicom_dir}")
    phase_of = {}
    for ns in per_slice.values():
        for rank, n in enumerate(sorted(ns, key=lambda n: times_of[n])):
            phase_of[n] = rank
    P, S = counts.pop(), len(levels)
    times = [float(np.mean([times_of[n] for n in headers if phase_of[n] == ph]))
             for ph in range(P)]
    endo, epi, files = _read_contours(folder, dicom_dir, headers, spacing_of, phase_of, slice_of, P, S)
    origins = [None] * S
    for n, s in slice_of.items():
        origins[s] = positions[n] - (positions[n] @ normal - levels[s]) * normal
    planes = np.array([[o, row_dir, col_dir] for o in origins])
    order = _base_to_apex(endo, S)
    endo = [[ph[s] for s in order] for ph in endo]
    epi = [[ph[s] for s in order] for ph in epi]
    planes = planes[order]
    rank = {s: i for i, s in enumerate(order)}
    sources = {(kind, 0, ph, rank[s]): name for (kind, ph, s), name in files.items()}
    return CardiacStudy(endo=[endo], epi=[epi], planes=planes, times=np.array(times),
                        name=os.path.basename(os.path.normpath(folder)),
                        meta={"source": "sunnybrook", "folder": folder, "modality": str(any_ds.get("Modality", "")),
                              "description": str(any_ds.get("SeriesDescription", "")
                                                 or any_ds.get("StudyDescription", "") or ""),
                              "patient": " ".join(str(v) for v in (any_ds.get("PatientName", ""),
                                                                  any_ds.get("PatientID", "")) if str(v)),
                              "slice_depth_mm": [float(levels[s]) for s in order]},
                        sources=sources).validate()


def _read_headers(files):
    """{InstanceNumber: header}, and per image its trigger time, pixel spacing and position
    (each number checked), from the case's DICOM files; an image's number is unique."""
    headers, times_of, spacing_of, positions = {}, {}, {}, {}
    for f in files:
        try:
            ds = pydicom.dcmread(f, stop_before_pixels=True)
        except (pydicom.errors.InvalidDicomError, AttributeError, OSError, ValueError, TypeError) as err:
            raise VolumeReadError(f"{f} is not a usable cine MRI image ({type(err).__name__}: "
                                  f"{str(err).splitlines()[0] if str(err) else 'missing header'}); "
                                  "a Sunnybrook case folder holds the series' DICOM files only") from err
        n = number(field_of(ds, "InstanceNumber"), "InstanceNumber", f, whole=True)
        if n in headers:               # the contour files name images by it: two images cannot share it
            raise VolumeReadError(f"'{f}': InstanceNumber {n} is also that of '{headers[n].filename}', so a "
                                  "contour file naming it could belong to either; a case folder needs each "
                                  "image's own number")
        headers[n] = ds
        times_of[n] = trigger_time(ds)
        positions[n] = position_of(ds, f)
        spacing_of[n] = tuple(numbers(field_of(ds, "PixelSpacing"), "PixelSpacing", f, 2, positive=True))
    return headers, times_of, spacing_of, positions


def _read_contours(folder, dicom_dir, headers, spacing_of, phase_of, slice_of, P, S):
    """The manual contours (i-contours: endocardium, o-contours: epicardium) in mm of their
    image, as [phase][slice] lists, and which file gave each."""
    endo = [[None] * S for _ in range(P)]
    epi = [[None] * S for _ in range(P)]
    files = {}
    found = 0
    for kind, sub in (("i", "i-contours"), ("o", "o-contours")):
        for path in sorted(glob.glob(os.path.join(folder, sub, "*.txt"))):
            m = _NAME.search(os.path.basename(path))
            if not m:
                continue
            inst = int(m.group(1))
            if inst not in headers:
                raise VolumeReadError(f"{path} refers to image {inst}, which is not in {dicom_dir}")
            row_mm, col_mm = spacing_of[inst]     # between rows, between columns
            px = read_contour_file(path)
            mm = np.stack([px[:, 0] * col_mm, px[:, 1] * row_mm], axis=1)
            target = endo if kind == "i" else epi
            target[phase_of[inst]][slice_of[inst]] = mm
            files[("endo" if kind == "i" else "epi", phase_of[inst], slice_of[inst])] = os.path.basename(path)
            found += 1
    if not found:
        raise VolumeReadError(f"no contour files (IM-...-icontour-manual.txt) under {folder}")
    return endo, epi, files


def _base_to_apex(endo, S):
    """Slice order from base to apex: the end with the larger contoured cavity first."""
    areas = np.full(S, np.nan)
    for s in range(S):
        a = [abs(signed_area(ph[s])) for ph in endo if ph[s] is not None]
        if a:
            areas[s] = max(a)
    idx = np.arange(S)
    known = ~np.isnan(areas)
    if known.sum() >= 2 and np.polyfit(idx[known], areas[known], 1)[0] > 0:
        return list(idx[::-1])
    return list(idx)
