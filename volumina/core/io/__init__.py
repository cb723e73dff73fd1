"""Readers: every one returns a :class:`core.volume.Volume`.

:func:`read_volume` picks the reader from the path; the per-format functions take the
format's own options.
"""
from __future__ import annotations

from .arrays import read_numpy, read_raw, write_npz
from .dicom import list_series, read_dicom
from .inv3 import read_inv3
from .labels import attach_label_map
from .nifti import read_nifti, write_nifti
from .nrrd_io import read_nrrd
from .phantom import ct_head_phantom
from .read import SUPPORTED_EXTENSIONS, read_volume

__all__ = ["read_volume", "attach_label_map", "read_dicom", "list_series", "read_nifti", "write_nifti", "read_nrrd",
           "read_inv3", "read_numpy", "write_npz", "read_raw", "ct_head_phantom",
           "SUPPORTED_EXTENSIONS"]
