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
import io
import json
import math
import os
import re
import zlib

import numpy as np

from ..channels import MAX_CHANNELS, RGB_NAMES, Channel, luma_of_channels
from ..errors import VolumeReadError, missing_file
from ..lazy import lazy_module
from ..volume import Volume
from .header_values import FLOAT32_SAFE, number, numbers
from .limits import check_declared, check_frame_count, read_into
from .units import mm_per

nib = lazy_module("nibabel")

RAS_TO_LPS = np.diag([-1.0, -1.0, 1.0, 1.0])
_TIME_TO_MS = {"sec": 1000.0, "msec": 1.0, "usec": 1e-3, "unknown": 1.0}


def read_nifti(path: str, limit: int | None = None) -> Volume:
    """Read a NIfTI study (.nii or .nii.gz), converting its RAS geometry to LPS. The
    header's size is checked against the file (uncompressed) and ``limit`` voxels before
    the data is read, so a damaged header or a gzip bomb allocates nothing."""
    try:
        img = nib.load(path)
        header = img.header
        if not hasattr(header, "get_data_shape") or 3000 <= int(_intent(header)) < 3100:
            raise VolumeReadError(f"'{path}' is a CIFTI-2 file (grayordinate data on surfaces and voxels), not a "
                                  "volume; Volumina reads volumes: give the volume it was made from")
        shape, _, _ = checked_header(img, path)
        need = check_declared(path, shape, header.get_data_dtype().itemsize, limit)
        data_file = img.file_map["image"].filename or path
        if not data_file.lower().endswith(".gz"):
            available = os.path.getsize(data_file) - int(img.dataobj.offset)
            if need > available:
                raise VolumeReadError(f"'{data_file}' is truncated: its header declares {need} bytes of data but "
                                      f"the file holds {max(available, 0)}")
            arr = np.asanyarray(img.dataobj)          # a memory map: pages are read as used
            arr = arr.reshape(shape, order="F") if arr.shape != shape else arr
        else:
            arr = _inflate(data_file, img.dataobj)
            arr = arr.reshape(shape, order="F") if arr.shape != shape else arr
    except FileNotFoundError as err:
        missing = str(err.filename or path)
        if os.path.abspath(missing) != os.path.abspath(path):        # the other half of a .hdr/.img pair
            raise VolumeReadError(f"'{path}' needs its data file '{missing}', which does not exist: keep the .hdr "
                                  "and .img of the image together") from err
        raise missing_file(path) from err
    except (nib.spatialimages.HeaderDataError, OverflowError) as err:   # nibabel refused (or choked on) a
        # field, e.g. an infinite vox_offset it turns into an int: name it from the raw header
        header = raw_header(path)
        if header is not None:
            checked_header(None, path, header)
        raise VolumeReadError(f"'{path}' has a damaged header: {_one_line(err)}") from err
    except (OSError, EOFError, ValueError, zlib.error, nib.filebasedimages.ImageFileError) as err:
        raise VolumeReadError(
            f"'{path}' is not a readable NIfTI file (truncated or damaged?): {_one_line(err)}") from err
    planes, color = [], False
    if arr.dtype.names:                               # RGB24 / RGBA32: a color per voxel
        color = all(n in arr.dtype.names for n in "RGB")
        if not color:
            raise VolumeReadError(f"'{path}' holds {arr.dtype} values; Volumina reads numbers or RGB colors")
        planes = [np.asarray(arr[n]) for n in "RGB"]
        arr = planes[0]
    elif arr.ndim == 5:                               # dim[4] 1, dim[5] the vector's values: channels
        planes = [arr[:, :, :, 0, k] for k in range(arr.shape[4])]
        arr = planes[0]
    if not np.issubdtype(arr.dtype, np.number) and arr.dtype != bool:
        raise VolumeReadError(f"'{path}' holds {arr.dtype} values; Volumina reads numeric volumes")
    if arr.ndim == 2:
        arr = arr[..., None]
        planes = [p[..., None] for p in planes]
    if arr.ndim > 4:
        raise VolumeReadError(f"'{path}' has {arr.ndim} dimensions; Volumina reads 3D and 4D")
    spacing, origin, direction, notes = nifti_geometry(img, path)

    def zyx(a):
        return np.ascontiguousarray(np.moveaxis(a, [0, 1, 2], [2, 1, 0]) if a.ndim == 3 else
                                    np.transpose(a, (3, 2, 1, 0)))
    data = zyx(arr)
    channels = [Channel(RGB_NAMES[k] if color else f"channel {k + 1}", data if k == 0 and not color else zyx(p))
                for k, p in enumerate(planes)]
    if color:
        data = luma_of_channels(channels)
        notes.append("a color image (RGB per voxel): shown in its own colors")
    elif channels:
        notes.append(f"{len(channels)} values per voxel (a vector): read as channels, each in its own color")
    times = None
    if data.ndim == 4:
        zooms = img.header.get_zooms()
        dt = float(zooms[3]) if len(zooms) > 3 and zooms[3] > 0 else 1.0
        unit = img.header.get_xyzt_units()[1] if hasattr(img.header, "get_xyzt_units") else "unknown"
        times = np.arange(data.shape[0]) * dt * _TIME_TO_MS.get(unit, 1.0)
    source = "nifti" if hasattr(header, "get_xyzt_units") else "analyze"
    return Volume(data=data, spacing=spacing, origin=origin, direction=direction, times=times, name=_stem(path),
                  modality=nifti_modality(path, img.header), meta={"source": source, "notes": notes},
                  channels=channels, true_color=color)


def _intent(header) -> int:
    """A NIfTI header's intent code (CIFTI-2 uses 3000-3099), 0 for Analyze."""
    try:
        return int(header["intent_code"])
    except (KeyError, TypeError, ValueError):
        return 0


def raw_header(path: str):
    """The header of a single-file NIfTI as stored (nibabel's loaded image resets some fields,
    and refuses some bad ones before they can be named); None when it is not one."""
    try:
        with (gzip.open(path, "rb") if path.lower().endswith(".gz") else open(path, "rb")) as f:
            block = f.read(540)
    except (OSError, EOFError, zlib.error):
        return None
    for kind in (nib.Nifti1Header, nib.Nifti2Header):
        size = kind.template_dtype.itemsize          # sizeof_hdr: 348 or 540, in either byte order
        if len(block) >= size and size in (int.from_bytes(block[:4], "little"), int.from_bytes(block[:4], "big")):
            return kind.from_fileobj(io.BytesIO(block[:size]), check=False)
    return None


def checked_header(img, path: str, header=None):
    """(shape without trailing unit dimensions, slope, intercept) of a NIfTI or Analyze
    image, every header field the read depends on checked as a value first: dims (3D or
    4D once trailing 1s are dropped, frames bounded), scl_slope and scl_inter (finite;
    a slope of 0 or NaN means unscaled, as the standard says; scaled values within
    float32), vox_offset (past the header in a single file), and the geometry's pixdim or
    sform (finite, every axis a length)."""
    header = img.header if header is None else header
    shape = tuple(int(d) for d in header.get_data_shape())
    while len(shape) > 3 and shape[-1] == 1:
        shape = shape[:-1]
    if len(shape) == 5 and shape[3] == 1 and shape[4] <= MAX_CHANNELS:      # a vector per voxel (dim[5])
        return shape, *_scale_of(img, header, path)
    if len(shape) > 4:
        raise VolumeReadError(f"'{path}' has {len(shape)} dimensions {shape}; Volumina reads 3D and 4D")
    if len(shape) == 4:
        check_frame_count(path, shape[3], "dim[4]")
    return shape, *_scale_of(img, header, path)


def _scale_of(img, header, path: str) -> tuple[float, float]:
    """(slope, intercept) of a NIfTI or Analyze image, with its offset and geometry fields
    checked (see checked_header)."""
    slope, inter = 1.0, 0.0
    stored = header if img is None else raw_header(path)   # (a loaded image's header has its scale moved out)
    if stored is not None and "scl_slope" in stored.keys():
        raw, raw_inter = float(stored["scl_slope"]), float(stored["scl_inter"])
    elif img is not None and getattr(img.dataobj, "slope", None) is not None:
        raw, raw_inter = float(img.dataobj.slope), float(img.dataobj.inter)
    else:
        raw, raw_inter = 0.0, 0.0
    if raw != 0 and not math.isnan(raw):
        slope = number(raw, "scl_slope", path, lo=-FLOAT32_SAFE, hi=FLOAT32_SAFE)
        inter = number(raw_inter, "scl_inter", path, lo=-FLOAT32_SAFE, hi=FLOAT32_SAFE)
        dtype = header.get_data_dtype()
        top = float(max(abs(np.iinfo(dtype).min), np.iinfo(dtype).max)) if dtype.kind in "iu" else 0.0
        if abs(slope) * top + abs(inter) > float(np.finfo(np.float32).max):      # (integer data: its range known)
            raise VolumeReadError(f"'{path}': scl_slope is {slope:g}, so the scaled values of its {dtype} data "
                                  "overflow float32; the header's scale is damaged: correct scl_slope")
    single = (img.file_map["image"].filename in (None, path) if img is not None
              else not path.lower().endswith((".hdr", ".hdr.gz")))          # (the data in the same file)
    if hasattr(header, "get_xyzt_units") and single:
        first = int(header.sizeof_hdr) + 4               # (the header and its extension flag)
        offset = float(img.dataobj.offset) if img is not None else float(header["vox_offset"])
        number(offset, "vox_offset", path, lo=first,
               fix=f"a single-file NIfTI's data starts after its {first}-byte header: correct vox_offset")
    nifti = hasattr(header, "get_xyzt_units")
    if nifti and int(header["sform_code"]) > 0:           # the geometry is the sform's
        srows = np.stack([header["srow_x"], header["srow_y"], header["srow_z"]]).astype(float)
        numbers(srows.ravel(), "the sform (srow_x, srow_y, srow_z)", path, 12)
        for k, col in enumerate(srows[:, :3].T):
            if not np.linalg.norm(col) > 0:
                raise VolumeReadError(f"'{path}': the sform's column {k + 1} (srow_x/y/z[{k}]) is zero, so voxel "
                                      f"axis {'ijk'[k]} has no length; correct the sform, or set sform_code to 0 "
                                      "to use the qform")
    else:                                                 # the qform's, or pixdim's alone: both scale by pixdim
        zooms = numbers(header["pixdim"][1:4], "pixdim[1:4]", path, 3)
        if not np.all(zooms != 0):
            raise VolumeReadError(f"'{path}': pixdim[1:4] is {zooms.tolist()}, a voxel size of 0; correct pixdim")
        if nifti and int(header["qform_code"]) > 0:
            numbers([header[k] for k in ("quatern_b", "quatern_c", "quatern_d", "qoffset_x", "qoffset_y",
                                         "qoffset_z")], "the qform (quatern_*, qoffset_*)", path, 6)
    return slope, inter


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
        note = _sform_qform_note(header)
        notes += [note] if note else []
    else:
        notes.append("Analyze 7.5 stores no orientation: nibabel's convention is used (x from right to left, "
                     "radiological)")
    axes = affine[:3, :3]
    spacing_ijk = np.linalg.norm(axes, axis=0)
    direction_ijk = axes / spacing_ijk
    return tuple(spacing_ijk[::-1]), affine[:3, 3], direction_ijk[:, ::-1], notes


def _sform_qform_note(header) -> str | None:
    """A note when a NIfTI's sform and qform both hold and place its corners more than
    0.01 mm apart: the sform is used (as nibabel, ITK and 3D Slicer do) and by how much
    they differ."""
    try:
        if int(header["sform_code"]) <= 0 or int(header["qform_code"]) <= 0:
            return None
        sform, qform = header.get_sform(), header.get_qform()
    except (KeyError, TypeError, ValueError, np.linalg.LinAlgError):
        return None
    dims = [max(int(d), 1) for d in header.get_data_shape()[:3]]
    corners = np.array([[i, j, k, 1.0] for i in (0, dims[0] - 1) for j in (0, dims[1] - 1) for k in (0, dims[2] - 1)])
    apart = float(np.max(np.linalg.norm((corners @ (sform - qform).T)[:, :3], axis=1)))
    if not np.isfinite(apart) or apart <= 0.01:
        return None
    return (f"the header's sform and qform disagree (they place its corners up to {apart:.3g} mm apart); the "
            "sform is used, as nibabel, ITK and 3D Slicer do")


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
