"""NRRD reader (pynrrd), with its 'space' converted to Volumina's LPS+."""
from __future__ import annotations

import os
import zlib

import numpy as np

from ..channels import MAX_CHANNELS, RGB_NAMES, Channel, luma_of_channels
from ..errors import VolumeReadError, missing_file
from ..lazy import lazy_module
from ..volume import Volume
from .header_values import numbers
from .limits import check_declared, check_frame_count

nrrd = lazy_module("nrrd")

CHANNEL_KINDS = ("vector", "RGB-color", "RGBA-color", "3-vector", "4-vector", "2-vector", "list", "3-color",
                 "4-color")             # an axis of these kinds holds channels, not frames
NON_SPATIAL_KINDS = ("time", "vector", "RGB-color", "RGBA-color", "3-vector", "list", "point", "complex",
                     "2-vector", "4-vector", "covariant-vector", "normal", "quaternion")

# Sign flips from each NRRD space to LPS.
_SPACE_TO_LPS = {
    "left-posterior-superior": (1, 1, 1), "LPS": (1, 1, 1),
    "right-anterior-superior": (-1, -1, 1), "RAS": (-1, -1, 1),
    "left-anterior-superior": (1, -1, 1), "LAS": (1, -1, 1),
    "scanner-xyz": (1, 1, 1), "3D-right-handed": (1, 1, 1),
}


def read_nrrd(path: str, limit: int | None = None) -> Volume:
    """Read a NRRD study (.nrrd or .nhdr), converting its space to LPS; the header's sizes
    are checked against ``limit`` voxels before the data is read."""
    arr, header = _read_checked(path, limit)
    flips = np.asarray(_SPACE_TO_LPS.get(header.get("space", "LPS"), (1, 1, 1)), dtype=float)
    kinds = header.get("kinds", ["domain"] * arr.ndim)
    if len(kinds) != arr.ndim:
        raise VolumeReadError(f"'{path}': kinds lists {len(kinds)} axes ({' '.join(map(str, kinds))}), not the "
                              f"{arr.ndim} its sizes give; correct the header's kinds")
    dirs = header.get("space directions")
    if dirs is not None:
        dirs = _directions(dirs, arr.ndim, path)
        spatial = [k for k, d in enumerate(dirs) if d is not None]  # file order: fastest first
    else:
        spatial = [k for k in range(arr.ndim) if str(kinds[k]) not in NON_SPATIAL_KINDS][:3]
    if len(spatial) not in (2, 3):
        given = "its space directions give" if dirs is not None else "its kinds give"
        raise VolumeReadError(f"'{path}': {given} {len(spatial)} axes a direction in space; Volumina reads 2D images "
                              "(as one slice) and 3D volumes: give two or three axes their space directions")
    # file axis k (fastest first) is array axis ndim-1-k in C order
    if dirs is not None:
        cols = [dirs[k] * flips for k in spatial]       # x, y (, z)
    else:
        sp = header.get("spacings")
        if sp is not None and len(sp) != arr.ndim:
            raise VolumeReadError(f"'{path}': spacings lists {len(sp)} axes, not the {arr.ndim} its sizes give; "
                                  "correct the header's spacings")
        n = len(spatial)
        sp = np.ones(n) if sp is None else numbers([sp[k] for k in spatial], "spacings", path, n, positive=True)
        cols = [np.eye(3)[i] * float(sp[i]) for i in range(n)]
    non_spatial = [k for k in range(arr.ndim) if k not in spatial]
    channel_kind = None
    if len(non_spatial) > 1:
        raise VolumeReadError(f"'{path}' has {len(non_spatial)} axes besides its space axes; Volumina reads one "
                              "(frames or channels)")
    if non_spatial:                                      # frames or channels first: (t|c, z, y, x)
        kind = str(kinds[non_spatial[0]])
        if kind in CHANNEL_KINDS:
            channel_kind = kind
        arr = np.moveaxis(arr, arr.ndim - 1 - non_spatial[0], 0)
    notes = []
    if len(spatial) == 2:                                # a 2D image: one slice, 1 mm thick, along its normal
        normal = np.cross(cols[0], cols[1])
        if not np.linalg.norm(normal) > 0:
            raise VolumeReadError(f"'{path}': its two space directions are parallel; correct the header")
        cols.append(normal / np.linalg.norm(normal))
        arr = np.expand_dims(arr, axis=arr.ndim - 2)
        notes.append("a 2D image: read as one slice, 1 mm thick")
    axes = np.column_stack(cols[::-1])                   # z, y, x
    spacing = np.linalg.norm(axes, axis=0)
    origin = numbers(header.get("space origin", np.zeros(3)), "space origin", path, (2, 3))
    origin = np.concatenate([origin, np.zeros(3 - origin.size)]) * flips
    modality, unit = header_modality(header)
    channels, color = [], False
    if channel_kind is not None:
        arr, channels, color = _channels(arr, channel_kind, path, notes)
    return Volume(data=np.ascontiguousarray(arr), spacing=tuple(spacing), origin=origin,
                  direction=axes / spacing, name=os.path.splitext(os.path.basename(path))[0],
                  modality=modality, unit=unit, meta={"source": "nrrd", "notes": notes}, channels=channels,
                  true_color=color)




def _read_checked(path: str, limit):
    """(array in C order, header) of a NRRD file whose sizes were checked first."""
    try:
        with np.errstate(all="ignore"):      # (pynrrd casts any text it is given; its results are checked here)
            head = nrrd.read_header(path)
        sizes = numbers(head.get("sizes"), "sizes", path, whole=True, positive=True)
        try:
            itemsize = np.dtype(nrrd.reader._determine_datatype(head)).itemsize
        except (KeyError, TypeError, nrrd.NRRDError):
            itemsize = 8
        check_declared(path, [int(s) for s in sizes], itemsize, limit)
        if len(sizes) == 4:                       # the frames: the axis without a direction, else the slowest
            dirs = head.get("space directions")
            dirs = _directions(dirs, 4, path) if dirs is not None else [0, 0, 0, None]
            check_frame_count(path, int(sizes[next((k for k, d in enumerate(dirs) if d is None), 3)]), "sizes")
        return nrrd.read(path, index_order="C")  # arr[z, y, x] (and t first if 4D)
    except FileNotFoundError as err:
        data = err.filename if err.filename and os.path.abspath(err.filename) != os.path.abspath(path) else None
        raise missing_file(data or path, f"the data file that '{path}' names, " if data else "") from err
    except (nrrd.NRRDError, OSError, ValueError, EOFError, zlib.error, TypeError, KeyError, IndexError,
            AttributeError) as err:
        raise VolumeReadError(f"'{path}' is not a readable NRRD file: {err}") from err


def _channels(arr, kind: str, path: str, notes: list):
    """(scalar, channels, color) of data whose first axis holds values of ``kind`` per voxel:
    a color image's red, green, blue (its luma the scalar), or channels (the first the
    scalar)."""
    if arr.shape[0] > MAX_CHANNELS:
        raise VolumeReadError(f"'{path}' holds {arr.shape[0]} values per voxel ({kind}); Volumina shows up to "
                              f"{MAX_CHANNELS} channels")
    color = kind in ("RGB-color", "RGBA-color")
    channels = [Channel(RGB_NAMES[k] if color else f"channel {k + 1}", np.ascontiguousarray(arr[k]))
                for k in range(3 if color else arr.shape[0])]
    notes.append("a color image: shown in its own colors" if color else
                 f"{len(channels)} values per voxel ({kind}): read as channels, each in its own color")
    return (luma_of_channels(channels) if color else channels[0].data), channels, color


def _directions(dirs, ndim: int, path: str) -> list:
    """The header's space directions, one per axis: None for 'none' (a non-spatial axis),
    else a finite, non-zero 3-vector; anything else is one line naming the field."""
    rows = list(dirs) if np.ndim(dirs) >= 1 else []
    if len(rows) != ndim:
        raise VolumeReadError(f"'{path}': space directions lists {len(rows)} axes, not the {ndim} its sizes give; "
                              "correct the header's space directions")
    out = []
    for k, row in enumerate(rows):
        d = None if row is None else np.asarray(row, dtype=float).ravel()
        if d is None or d.size == 0 or np.all(np.isnan(d)):
            out.append(None)
            continue
        d = numbers(d, f"space directions (axis {k + 1})", path, (2, 3))
        d = np.concatenate([d, np.zeros(3 - d.size)])      # (a 2D space's vectors lie in its plane)
        if not np.linalg.norm(d) > 0:
            raise VolumeReadError(f"'{path}': space directions give axis {k + 1} the direction (0, 0, 0), so it "
                                  "has no length; correct the header's space directions")
        out.append(d)
    return out


# Keys under which NRRD writers keep the modality and the value unit: custom key/value pairs
# (pynrrd returns them as strings), ITK's DICOM tags (0008|0060 Modality) and Slicer's own.
_MODALITY_KEYS = ("modality", "dicom_modality", "0008|0060", "dicom.modality")
_UNIT_KEYS = ("unit", "units", "value unit", "value units", "measurement unit")


def header_modality(header: dict) -> tuple[str, str]:
    """(modality, value unit) from a NRRD header, '' where it says nothing."""
    lower = {str(k).strip().lower(): v for k, v in header.items()}
    modality = next((str(lower[k]).strip() for k in _MODALITY_KEYS if k in lower), "")
    unit = next((str(lower[k]).strip() for k in _UNIT_KEYS if k in lower and isinstance(lower[k], str)), "")
    return modality.upper(), unit
