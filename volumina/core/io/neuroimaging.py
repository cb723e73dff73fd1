"""The neuroimaging formats nibabel reads besides NIfTI and Analyze: FreeSurfer MGH/MGZ,
MINC 1 (netCDF) and MINC 2 (HDF5, through h5py), Philips PAR/REC and AFNI BRIK/HEAD.

Each gives nibabel's voxel-to-RAS affine (FreeSurfer's scanner RAS, MINC's world
coordinates, PAR/REC's patient axes, AFNI's orientation codes), in mm; it is taken to LPS
here as for NIfTI (core/io/nifti.py nifti_geometry). A fourth axis is time (MGH's TR, MINC's
time step) or, for PAR/REC, the scan's dynamics, echoes or image types, said in a note.
Per-vertex surface data in an MGH file (FreeSurfer overlays: N x 1 x 1) is not a volume and
is refused in one line.
"""
from __future__ import annotations

import os

import numpy as np

from ..errors import VolumeReadError, missing_file
from ..lazy import lazy_module
from ..volume import Volume
from .limits import check_declared, check_frame_count
from .nifti import RAS_TO_LPS

nib = lazy_module("nibabel")

# format -> (suffixes, label for messages)
NEURO_SUFFIXES = {
    "mgh": (".mgz", ".mgh", ".mgh.gz"),
    "minc": (".mnc",),
    "parrec": (".par", ".rec"),
    "afni": (".head", ".brik", ".brik.gz"),
}
SURFACE_VERTICES = 10_000      # an MGH of N x 1 x 1 with more values than this is surface data


def read_neuroimaging(path: str, limit: int | None = None) -> Volume:
    """Read an MGH/MGZ, MINC, PAR/REC or AFNI image through nibabel: its shape and type are
    checked against ``limit`` before any voxel is read."""
    img = _load(path)
    shape = tuple(int(d) for d in img.shape)
    while len(shape) > 3 and shape[-1] == 1:
        shape = shape[:-1]
    if len(shape) == 3 and sorted(shape)[:2] == [1, 1] and max(shape) > SURFACE_VERTICES:
        raise VolumeReadError(f"'{path}' holds {max(shape)} values in a row: per-vertex surface data (a FreeSurfer "
                              "overlay), not a volume; Volumina reads volumes (load the surface's own volume)")
    if len(shape) not in (2, 3, 4):
        raise VolumeReadError(f"'{path}' has {len(shape)} dimensions {shape}; Volumina reads 3D and 4D images")
    if len(shape) == 4:
        check_frame_count(path, shape[3], "its fourth dimension")
    check_declared(path, shape, max(np.dtype(img.get_data_dtype()).itemsize, 4), limit)
    try:
        arr = np.asanyarray(img.dataobj)
    except (OSError, EOFError, ValueError, KeyError, IndexError) as err:
        raise VolumeReadError(f"'{path}' cannot be read: its data is truncated or damaged ({_line(err)})") from err
    arr = arr.reshape(shape if len(shape) > 2 else shape + (1,))
    if arr.dtype.kind not in "iufb":
        raise VolumeReadError(f"'{path}' holds {arr.dtype} values; Volumina reads numeric volumes")
    if arr.ndim == 4:
        arr = np.moveaxis(arr, _time_axis(img), -1)          # (i, j, k, t), the affine's i, j, k first
    if arr.dtype == np.float64:
        arr = arr.astype(np.float32)                         # (nibabel's scaling makes float64; half the memory)
    notes = []
    affine = RAS_TO_LPS @ np.asarray(img.affine, float)
    axes = affine[:3, :3]
    spacing_ijk = np.linalg.norm(axes, axis=0)
    if not np.all(np.isfinite(affine)) or not np.all(spacing_ijk > 0):
        raise VolumeReadError(f"'{path}': its voxel-to-world transform {np.round(affine[:3], 4).tolist()} has an "
                              "axis of no length; the header is damaged")
    data = np.ascontiguousarray(np.transpose(arr, (2, 1, 0)) if arr.ndim == 3 else np.transpose(arr, (3, 2, 1, 0)))
    times = None
    if data.ndim == 4:
        times, note = _frame_times(img, data.shape[0], path)
        notes += [note] if note else []
    return Volume(data=data, spacing=tuple(spacing_ijk[::-1]), origin=affine[:3, 3],
                  direction=(axes / spacing_ijk)[:, ::-1], times=times, name=_stem(path),
                  modality=_modality(img), meta={"source": _kind(path), "notes": notes})


def _time_axis(img) -> int:
    """The array axis of a 4D image's frames: the last, except in MINC, whose files name
    their dimensions (time usually first: 'time', 'zspace', 'yspace', 'xspace')."""
    names = getattr(getattr(getattr(img, "dataobj", None), "minc_file", None), "_dim_names", None)
    if names and len(names) == 4:
        spatial = [n for n in names if n.endswith("space")]
        others = [i for i, n in enumerate(names) if n not in spatial]
        if len(others) == 1:
            return others[0]
    return 3


def _kind(path: str) -> str:
    low = path.lower()
    return next(k for k, ends in NEURO_SUFFIXES.items() if low.endswith(ends))


def _load(path: str):
    """nibabel's image, its failures one line naming the file (a missing half named)."""
    try:
        return nib.load(path)
    except FileNotFoundError as err:
        missing = err.filename or path
        if os.path.abspath(str(missing)) != os.path.abspath(path):
            raise VolumeReadError(f"'{path}' needs its data file '{missing}', which does not exist: keep the two "
                                  "files of the image together") from err
        raise missing_file(path) from err
    except ModuleNotFoundError as err:          # (h5py for MINC 2, in every Volumina zip)
        raise VolumeReadError(f"'{path}' needs the Python module '{err.name}' to be read, which is not installed "
                              "here; install the Volumina zip built for your platform") from err
    except Exception as err:                    # nibabel's parsers raise many types for damaged headers
        raise VolumeReadError(f"'{path}' is not a readable {_label(path)} file: {_line(err)}") from err


def _frame_times(img, n: int, path: str):
    """(times in ms, a note) of a 4D image's frames."""
    zooms = img.header.get_zooms() if hasattr(img.header, "get_zooms") else ()
    step = float(zooms[3]) if len(zooms) > 3 and np.isfinite(zooms[3]) and zooms[3] > 0 else 0.0
    if _kind(path) == "parrec":
        return np.arange(n, dtype=float), (f"its {n} volumes (dynamics, echoes or image types, in the order of "
                                           "the REC file) are read as frames")
    if _kind(path) == "minc":
        step *= 1000.0                          # MINC's time axis is in seconds
    return np.arange(n) * (step or 1.0), None if step else f"the {n} frames give no time step: 1 ms apart"


def _modality(img) -> str:
    return "MR" if type(img).__name__ in ("PARRECImage",) else ""


def _label(path: str) -> str:
    return {"mgh": "FreeSurfer MGH", "minc": "MINC", "parrec": "PAR/REC", "afni": "AFNI"}[_kind(path)]


def _stem(path: str) -> str:
    name = os.path.basename(path)
    low = name.lower()
    for ext in sorted((e for ends in NEURO_SUFFIXES.values() for e in ends), key=len, reverse=True):
        if low.endswith(ext):
            return name[:-len(ext)]
    return name


def _line(err) -> str:
    return " ".join(str(err).split())[:200]
