"""Studies read slice by slice: a :class:`SliceStream` knows a study's geometry and value
type from its header and hands out its slices in order, so a study larger than its voxel
budget is downsampled as it is read (core/resample.py ``stream_to_shape``) and never held
whole: peak memory is the output grid in float32 plus one slice and its resampled plane.

Streams exist for the slice-wise formats: uncompressed NIfTI and raw files (a slice is a
contiguous run of bytes, read with one seek), gzip-compressed NIfTI (inflated forward, a
slice at a time), single-phase DICOM series (a file per slice, in position order) and image
stacks (a file per slice). Other formats (and 4D
studies) are read whole, within the read limit (core/io/limits.py).
"""
from __future__ import annotations

import gzip
import math
import os

import numpy as np

from ..errors import VolumeReadError
from ..lazy import lazy_module
from ..volume import AXIAL
from .arrays import raw_dtype
from .dicom import dicom_stream
from .limits import read_into
from .nifti import checked_header, nifti_geometry
from .slice_stream import SliceStream
from .stacks import stack_stream

nib = lazy_module("nibabel")


def nifti_stream(path: str) -> SliceStream | None:
    """The slices of a 3D NIfTI (.nii or .nii.gz) with its geometry; None for what is not
    one (a 4D file, a NIfTI pair): it is read whole."""
    try:
        img = nib.load(path)
    except (OSError, ValueError, nib.filebasedimages.ImageFileError):
        return None                       # (read_nifti says what is wrong with it)
    header = img.header
    shape, slope, inter = checked_header(img, path)      # (a bad field is the read's one error)
    if len(shape) != 3 or not hasattr(header, "get_xyzt_units"):
        return None
    data_file = img.file_map["image"].filename or path
    if data_file != path:
        return None
    dtype = header.get_data_dtype()
    if dtype.kind not in "biuf":
        return None
    nx, ny, nz = shape
    scaled = slope != 1.0 or inter != 0.0
    offset = int(img.dataobj.offset)
    size = nx * ny * dtype.itemsize
    gz = path.lower().endswith(".gz")
    if not gz and os.path.getsize(path) - offset < size * nz:
        return None                       # truncated: read_nifti says so
    f = gzip.open(path, "rb") if gz else open(path, "rb")
    f.seek(offset)
    at = [0]

    def read(z: int) -> np.ndarray:
        if z != at[0]:
            if gz:
                raise VolumeReadError(f"'{path}': a compressed file's slices are read in order")
            f.seek(offset + z * size)
        at[0] = z + 1
        sl = read_into(f, dtype, nx * ny, path).reshape(ny, nx)     # x fastest: a (y, x) slice
        if scaled:
            sl = sl.astype(np.float32) * np.float32(slope) + np.float32(inter)
        return sl
    spacing, origin, direction, notes = nifti_geometry(img, path)
    return SliceStream((nz, ny, nx), np.dtype(np.float32) if scaled else dtype.newbyteorder("="), spacing, origin,
                       direction, read, f.close, name=_stem(path), meta={"source": "nifti", "notes": notes}, path=path)


def raw_stream(path: str, shape, dtype, spacing) -> SliceStream:
    """The slices of a raw file of ``shape`` (z, y, x) and ``dtype``."""
    dt, notes = raw_dtype(dtype)
    nz, ny, nx = (int(s) for s in shape)
    if os.path.getsize(path) != nz * ny * nx * dt.itemsize:
        raise VolumeReadError(f"'{path}' holds {os.path.getsize(path)} bytes, but shape {tuple(shape)} of {dt.name} "
                              f"needs {nz * ny * nx * dt.itemsize}; check the shape, dtype and header size")
    f = open(path, "rb")

    def read(z: int) -> np.ndarray:
        f.seek(z * ny * nx * dt.itemsize)
        return read_into(f, dt, ny * nx, path).reshape(ny, nx).astype(dt.newbyteorder("="), copy=False)
    return SliceStream((nz, ny, nx), dt.newbyteorder("="), tuple(float(s) for s in spacing), np.zeros(3),
                       AXIAL.copy(), read, f.close, name=os.path.splitext(os.path.basename(path))[0],
                       meta={"source": "raw", "notes": notes}, path=path)


def open_stream(path: str, fmt: str, raw_shape=None, raw_dtype=None, spacing=None,
                series_uid: str | None = None) -> SliceStream | None:
    """The SliceStream of a study of format ``fmt`` (core/io/read.py FORMATS), or None when
    the format or this file is read whole. A header a stream cannot make sense of gives None
    too: the whole-file reader then says what is wrong with it, in the words it has for it."""
    try:
        return _open_stream(path, fmt, raw_shape, raw_dtype, spacing, series_uid)
    except VolumeReadError:
        raise
    except Exception:                      # noqa: BLE001 (corrupt headers: the reader reports them)
        return None


def _open_stream(path, fmt, raw_shape, raw_dtype, spacing, series_uid):
    if fmt == "nifti" and spacing is None:
        return nifti_stream(path)
    if fmt == "raw" and raw_shape is not None:
        return raw_stream(path, raw_shape, raw_dtype or "int16", spacing or (1.0, 1.0, 1.0))
    if fmt in ("image-stack", "tiff"):
        return stack_stream(path, spacing)
    if fmt == "dicom" and spacing is None:
        return dicom_stream(path, series_uid)
    return None


def stream_voxels(stream: SliceStream) -> int:
    """The stream's voxel count."""
    return math.prod(stream.shape)


def _stem(path: str) -> str:
    name = os.path.basename(path)
    for ext in (".nii.gz", ".nii"):
        if name.lower().endswith(ext):
            return name[:-len(ext)]
    return name

