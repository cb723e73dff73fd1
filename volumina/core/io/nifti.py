"""NIfTI and Analyze reader, NIfTI writer (nibabel).

NIfTI stores arrays as [i, j, k(, t)] with a RAS+ affine; Volumina uses (z, y, x) arrays in
LPS+ (see core/volume.py), so the axes are reversed and x, y negated here, once. Lengths are
in the header's spatial unit (mm unless it says meter or micron). Analyze 7.5 (``.hdr`` +
``.img``) stores no orientation: nibabel's convention is used (x runs from right to left,
radiological, about SPM's origin when the header sets one), and said in a note; a ``.hdr``
with NIfTI's magic is a NIfTI pair and read as NIfTI.
"""
from __future__ import annotations

import gzip
import json
import math
import os
import re
import zlib

import nibabel as nib
import numpy as np

from ..errors import VolumeReadError, missing_file
from ..volume import Volume
from .limits import check_declared, read_into
from .units import mm_per

RAS_TO_LPS = np.diag([-1.0, -1.0, 1.0, 1.0])
_TIME_TO_MS = {"sec": 1000.0, "msec": 1.0, "usec": 1e-3, "unknown": 1.0}


def read_nifti(path: str, limit: int | None = None) -> Volume:
    """Read a NIfTI study (.nii or .nii.gz), converting its RAS geometry to LPS. The
    header's size is checked against the file (uncompressed) and ``limit`` voxels before
    the data is read, so a damaged header or a gzip bomb allocates nothing."""
    try:
        img = nib.load(path)
        header = img.header
        need = check_declared(path, header.get_data_shape(), header.get_data_dtype().itemsize, limit)
        data_file = img.file_map["image"].filename or path
        if not data_file.lower().endswith(".gz"):
            available = os.path.getsize(data_file) - int(img.dataobj.offset)
            if need > available:
                raise VolumeReadError(f"'{data_file}' is truncated: its header declares {need} bytes of data but "
                                      f"the file holds {max(available, 0)}")
            arr = np.asanyarray(img.dataobj)          # a memory map: pages are read as used
        else:
            arr = _inflate(data_file, img.dataobj)
    except FileNotFoundError as err:
        raise missing_file(path) from err
    except (OSError, EOFError, ValueError, zlib.error, nib.filebasedimages.ImageFileError) as err:
        raise VolumeReadError(
            f"'{path}' is not a readable NIfTI file (truncated or damaged?): {_one_line(err)}") from err
    if not np.issubdtype(arr.dtype, np.number) and arr.dtype != bool:
        raise VolumeReadError(f"'{path}' holds {arr.dtype} values; Volumina reads numeric volumes")
    if arr.ndim == 2:
        arr = arr[..., None]
    if arr.ndim > 4:
        raise VolumeReadError(f"'{path}' has {arr.ndim} dimensions; Volumina reads 3D and 4D")
    spacing, origin, direction, notes = nifti_geometry(img, path)
    data = np.moveaxis(arr, [0, 1, 2], [2, 1, 0]) if arr.ndim == 3 else \
        np.transpose(arr, (3, 2, 1, 0))
    data = np.ascontiguousarray(data)
    times = None
    if data.ndim == 4:
        zooms = img.header.get_zooms()
        dt = float(zooms[3]) if len(zooms) > 3 and zooms[3] > 0 else 1.0
        unit = img.header.get_xyzt_units()[1] if hasattr(img.header, "get_xyzt_units") else "unknown"
        times = np.arange(data.shape[0]) * dt * _TIME_TO_MS.get(unit, 1.0)
    source = "nifti" if hasattr(header, "get_xyzt_units") else "analyze"
    return Volume(data=data, spacing=spacing, origin=origin, direction=direction, times=times, name=_stem(path),
                  modality=nifti_modality(path, img.header), meta={"source": source, "notes": notes})


def nifti_geometry(img, path: str):
    """(spacing (z, y, x) mm, origin, direction (z, y, x columns), notes) of a NIfTI or
    Analyze image, its RAS affine taken to LPS and its spatial unit to mm."""
    notes = []
    header = img.header
    affine = RAS_TO_LPS @ img.affine  # (i, j, k) -> LPS
    if hasattr(header, "get_xyzt_units"):
        unit = header.get_xyzt_units()[0]
        per = mm_per(unit, path, default="mm")
        if per != 1.0:
            affine = affine.copy()
            affine[:3, :] *= per                      # lengths in mm
            notes.append(f"lengths in the header are in {unit}s, read as mm")
    else:
        notes.append("Analyze 7.5 stores no orientation: nibabel's convention is used (x from right to left, "
                     "radiological)")
    axes = affine[:3, :3]
    spacing_ijk = np.linalg.norm(axes, axis=0)
    direction_ijk = axes / spacing_ijk
    return tuple(spacing_ijk[::-1]), affine[:3, 3], direction_ijk[:, ::-1], notes


_MODALITY_WORDS = {"CT": "CT", "MR": "MR", "MRI": "MR", "PET": "PT", "PT": "PT", "US": "US"}


def _inflate(path: str, proxy) -> np.ndarray:
    """The data of a .nii.gz (nibabel's array proxy ``proxy`` says where and how it is
    stored), inflated straight into its array (nibabel's own read holds the bytes twice),
    then scaled by the slope and intercept slab by slab."""
    shape = tuple(proxy.shape)
    with gzip.open(path, "rb") as f:
        f.seek(int(proxy.offset))
        raw = read_into(f, proxy.dtype, math.prod(shape), path).reshape(shape, order="F")
    slope, inter = float(proxy.slope), float(proxy.inter)
    if slope == 1 and inter == 0:
        return raw
    out = np.empty(shape, np.float32, order="F")
    planes = math.prod(shape[2:])                      # k (and t) planes, each i x j
    raw_planes, out_planes = raw.reshape(*shape[:2], planes, order="F"), out.reshape(*shape[:2], planes, order="F")
    step = max(1, (1 << 24) // max(1, shape[0] * shape[1]))
    for p in range(0, planes, step):
        out_planes[:, :, p:p + step] = raw_planes[:, :, p:p + step] * np.float32(slope) + np.float32(inter)
    return out


def nifti_modality(path: str, header) -> str:
    """NIfTI has no modality field: a BIDS sidecar (``name.json`` beside the image, its
    "Modality") says it, else a modality word in the header's description ("CT", "MRI")."""
    sidecar = os.path.join(os.path.dirname(path), _stem(path) + ".json")
    if os.path.isfile(sidecar):
        try:
            with open(sidecar, encoding="utf-8") as f:
                doc = json.load(f)
            if isinstance(doc, dict) and isinstance(doc.get("Modality"), str):
                return _MODALITY_WORDS.get(doc["Modality"].strip().upper(), doc["Modality"].strip().upper())
        except (OSError, ValueError):
            pass       # an unreadable sidecar says nothing; the image itself is fine
    try:
        descrip = bytes(header["descrip"]).decode("latin-1", "replace")
    except (KeyError, TypeError, ValueError):
        return ""
    for word in re.findall(r"[A-Za-z]+", descrip):
        if word.upper() in _MODALITY_WORDS:
            return _MODALITY_WORDS[word.upper()]
    return ""


def write_nifti(volume: Volume, path: str) -> None:
    """Write a Volume as NIfTI (RAS+ affine), the inverse of :func:`read_nifti`."""
    m = volume.index_to_world()            # (z, y, x) -> LPS
    affine = np.eye(4)
    affine[:3, :3] = m[:3, :3][:, ::-1]    # (i, j, k) = (x, y, z)
    affine[:3, 3] = m[:3, 3]
    affine = RAS_TO_LPS @ affine           # diag(-1,-1,1) is its own inverse
    data = volume.data
    arr = np.transpose(data, (2, 1, 0)) if data.ndim == 3 else np.transpose(data, (3, 2, 1, 0))
    nib.save(nib.Nifti1Image(np.asarray(arr), affine), path)


def _one_line(err) -> str:
    text = " ".join(str(err).split())
    return text[:200] + ("..." if len(text) > 200 else "")


def _stem(path: str) -> str:
    name = os.path.basename(path)
    for ext in (".nii.gz", ".nii", ".nrrd", ".nhdr", ".hdr.gz", ".img.gz", ".hdr", ".img"):
        if name.endswith(ext):
            return name[: -len(ext)]
    return name
