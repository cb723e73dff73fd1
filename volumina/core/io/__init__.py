"""Readers: every one returns a :class:`core.volume.Volume`.

:func:`read_volume` picks the reader from the path; the per-format functions take the
format's own options.
"""
from __future__ import annotations

import os

from ..errors import VolumeReadError
from .arrays import read_numpy, read_raw, write_npz
from .dicom import list_series, read_dicom
from .inv3 import read_inv3
from .labels import attach_label_map
from .nifti import read_nifti, write_nifti
from .nrrd_io import read_nrrd
from .phantom import ct_head_phantom

__all__ = ["read_volume", "attach_label_map", "read_dicom", "list_series", "read_nifti", "write_nifti", "read_nrrd",
           "read_inv3", "read_numpy", "write_npz", "read_raw", "ct_head_phantom",
           "SUPPORTED_EXTENSIONS"]

SUPPORTED_EXTENSIONS = (".dcm", ".nii", ".nii.gz", ".nrrd", ".nhdr", ".inv3", ".npy", ".npz", ".raw")


def read_volume(path: str, series_uid: str | None = None, raw_shape=None, raw_dtype=None,
                spacing=None, progress=None):
    """Read a study from ``path``: a DICOM folder or file, NIfTI, NRRD, InVesalius project,
    NumPy file, or a raw file (which needs ``raw_shape``, ``raw_dtype`` and ``spacing``)."""
    path = os.path.expanduser(path)
    if not os.path.exists(path):
        raise VolumeReadError(f"'{path}' does not exist")
    low = path.lower()
    if os.path.isdir(path) or low.endswith((".dcm", ".ima")):
        return read_dicom(path, series_uid=series_uid, progress=progress)
    if low.endswith((".nii", ".nii.gz")):
        return read_nifti(path)
    if low.endswith((".nrrd", ".nhdr")):
        return read_nrrd(path)
    if low.endswith(".inv3"):
        return read_inv3(path)
    if low.endswith((".npy", ".npz")):
        return read_numpy(path, spacing=spacing)
    if raw_shape is not None:
        return read_raw(path, raw_shape, raw_dtype or "int16", spacing or (1.0, 1.0, 1.0))
    if _looks_like_dicom(path):
        return read_dicom(path, series_uid=series_uid, progress=progress)
    raise VolumeReadError(
        f"'{path}': unknown file type; Volumina reads DICOM folders/files, .nii(.gz), .nrrd, "
        ".inv3, .npy/.npz, and raw files given their shape, dtype and spacing")


def _looks_like_dicom(path: str) -> bool:
    with open(path, "rb") as f:
        f.seek(128)
        return f.read(4) == b"DICM"
