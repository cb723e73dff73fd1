"""NRRD reader (pynrrd), with its 'space' converted to Volumina's LPS+."""
from __future__ import annotations

import os
import zlib

import nrrd
import numpy as np

from ..errors import VolumeReadError, missing_file
from ..volume import Volume
from .limits import check_declared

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
    try:
        head = nrrd.read_header(path)
        try:
            itemsize = np.dtype(nrrd.reader._determine_datatype(head)).itemsize
        except (KeyError, TypeError, nrrd.NRRDError):
            itemsize = 8
        check_declared(path, [int(s) for s in np.atleast_1d(head.get("sizes", []))], itemsize, limit)
        arr, header = nrrd.read(path, index_order="C")  # arr[z, y, x] (and t first if 4D)
    except FileNotFoundError as err:
        raise missing_file(path) from err
    except (nrrd.NRRDError, OSError, ValueError, EOFError, zlib.error, TypeError, KeyError) as err:
        raise VolumeReadError(f"'{path}' is not a readable NRRD file: {err}") from err
    n_space = 3
    flips = np.asarray(_SPACE_TO_LPS.get(header.get("space", "LPS"), (1, 1, 1)), dtype=float)
    dirs = header.get("space directions")
    kinds = header.get("kinds", ["domain"] * arr.ndim)
    if dirs is not None:
        dirs = [None if d is None or np.any(np.isnan(np.asarray(d, dtype=float)))
                else np.asarray(d, dtype=float) for d in dirs]
        spatial = [k for k, d in enumerate(dirs) if d is not None]  # file order: fastest first
    else:
        spatial = list(range(arr.ndim))[:n_space]
    if len(spatial) != 3:
        raise VolumeReadError(f"'{path}' has {len(spatial)} spatial axes; Volumina reads 3D volumes")
    # file axis k (fastest first) is array axis ndim-1-k in C order
    if dirs is not None:
        cols = [dirs[k] * flips for k in spatial]       # x, y, z
    else:
        sp = header.get("spacings", [1.0] * arr.ndim)
        cols = [np.eye(3)[i] * float(sp[k]) for i, k in enumerate(spatial)]
    axes = np.column_stack(cols[::-1])                   # z, y, x
    spacing = np.linalg.norm(axes, axis=0)
    origin = np.asarray(header.get("space origin", np.zeros(3)), dtype=float) * flips
    non_spatial = [k for k in range(arr.ndim) if k not in spatial]
    if non_spatial:
        t_axis = arr.ndim - 1 - non_spatial[0]
        arr = np.moveaxis(arr, t_axis, 0)
        if kinds[non_spatial[0]] in ("vector", "RGB-color", "RGBA-color", "3-vector"):
            raise VolumeReadError(f"'{path}' holds vectors per voxel; Volumina reads scalar volumes")
    modality, unit = header_modality(header)
    return Volume(data=np.ascontiguousarray(arr), spacing=tuple(spacing), origin=origin,
                  direction=axes / spacing, name=os.path.splitext(os.path.basename(path))[0],
                  modality=modality, unit=unit, meta={"source": "nrrd"})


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
