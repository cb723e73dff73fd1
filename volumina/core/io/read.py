"""Reading a study from a path: the reader is picked from the file name (or the DICOM
magic number), each format's own options passed on."""
from __future__ import annotations

import os
import stat

import nibabel
import nrrd
import numpy as np

from ..errors import VolumeReadError, missing_file
from .arrays import read_numpy, read_raw
from .dicom import read_dicom
from .inv3 import read_inv3
from .limits import read_limit
from .nifti import read_nifti
from .nrrd_io import read_nrrd

SUPPORTED_EXTENSIONS = (".dcm", ".nii", ".nii.gz", ".nrrd", ".nhdr", ".inv3", ".npy", ".npz", ".raw")


def read_volume(path: str, series_uid: str | None = None, raw_shape=None, raw_dtype=None,
                spacing=None, progress=None, max_voxels: int | None = None):
    """Read a study from ``path``: a DICOM folder or file, NIfTI, NRRD, InVesalius project,
    NumPy file, or a raw file (which needs ``raw_shape``, ``raw_dtype`` and ``spacing``).
    What a file declares is checked against the file and against the read limit of the
    voxel budget ``max_voxels`` before anything is allocated (core/io/limits.py)."""
    path = os.path.expanduser(path)
    if not os.path.exists(path):
        raise missing_file(path)
    limit = read_limit(max_voxels)
    low = path.lower()
    if os.path.isdir(path) or low.endswith((".dcm", ".ima")):
        return read_dicom(path, series_uid=series_uid, progress=progress, limit=limit)
    if not stat.S_ISREG(os.stat(path).st_mode):
        raise VolumeReadError(f"'{path}' is not a regular file (a pipe or device?); give a study file")
    if low.endswith((".nii", ".nii.gz")):
        return read_nifti(path, limit=limit)
    if low.endswith((".nrrd", ".nhdr")):
        return read_nrrd(path, limit=limit)
    if low.endswith(".inv3"):
        return read_inv3(path, limit=limit)
    if low.endswith((".npy", ".npz")):
        return read_numpy(path, spacing=spacing, limit=limit)
    if raw_shape is not None:
        return read_raw(path, raw_shape, raw_dtype or "int16", spacing or (1.0, 1.0, 1.0), limit=limit)
    if _looks_like_dicom(path):
        return read_dicom(path, series_uid=series_uid, progress=progress, limit=limit)
    raise VolumeReadError(
        f"'{path}': unknown file type; Volumina reads DICOM folders/files, .nii(.gz), .nrrd, "
        ".inv3, .npy/.npz, and raw files given their shape, dtype and spacing")


def study_format(path: str) -> str:
    """Which reader ``read_volume`` would pick for ``path``, from its name (and the DICOM
    magic number): 'dicom', 'nifti', 'nrrd', 'inv3', 'numpy' or 'raw' (anything else: its
    shape, dtype and spacing are needed)."""
    low = path.lower()
    if os.path.isdir(path) or low.endswith((".dcm", ".ima")):
        return "dicom"
    for fmt, ext in (("nifti", (".nii", ".nii.gz")), ("nrrd", (".nrrd", ".nhdr")), ("inv3", (".inv3",)),
                     ("numpy", (".npy", ".npz"))):
        if low.endswith(ext):
            return fmt
    try:
        if os.path.isfile(path) and _looks_like_dicom(path):
            return "dicom"
    except OSError:           # unreadable here: the reader says why when the import runs
        pass
    return "raw"


def declared_shape(path: str) -> tuple | None:
    """The array shape, (z, y, x) or (t, z, y, x), a NIfTI, NRRD or .npy file declares in its
    header (nothing else is read); None for other formats or an unreadable header."""
    fmt = study_format(path)
    try:
        if fmt == "nifti":        # (the header only: nibabel reads the data lazily)
            dims = tuple(int(d) for d in nibabel.load(path).header.get_data_shape())
        elif fmt == "nrrd":
            dims = tuple(int(d) for d in nrrd.read_header(path)["sizes"])
        elif fmt == "numpy" and path.lower().endswith(".npy"):
            return tuple(int(d) for d in np.load(path, mmap_mode="r").shape)
        else:
            return None
    except Exception:          # (any header a reader refuses: the import says why)
        return None
    spatial, extra = dims[:3], dims[3:]          # files store x fastest: arrays are (z, y, x)
    frames = 1
    for d in extra:
        frames *= d
    return (frames, *spatial[::-1]) if frames > 1 else tuple(spatial[::-1])


def _looks_like_dicom(path: str) -> bool:
    with open(path, "rb") as f:
        f.seek(128)
        return f.read(4) == b"DICM"
