"""NumPy (.npy/.npz, never unpickled) and raw binary volumes."""
from __future__ import annotations

import os

import numpy as np

from ..errors import ParameterError, VolumeReadError
from ..volume import AXIAL, Volume

# .npz keys Volumina writes and reads; 'data' may also be the only array in the file.
NPZ_KEYS = ("data", "spacing", "origin", "direction", "times")


def read_numpy(path: str, spacing=None) -> Volume:
    """Read ``.npy`` (an array in z, y, x) or ``.npz`` (``data`` plus optional ``spacing``,
    ``origin``, ``direction``, ``times`` and ``label_*`` masks). ``spacing`` (mm, z y x)
    overrides or supplies what the file lacks."""
    try:
        loaded = np.load(path, allow_pickle=False)
    except FileNotFoundError as err:
        raise VolumeReadError(f"'{path}' does not exist") from err
    except ValueError as err:
        if "pickle" in str(err):
            raise VolumeReadError(
                f"'{path}' holds pickled Python objects, which Volumina never loads (they can "
                "run code); save plain numeric arrays with numpy.save/savez") from err
        raise VolumeReadError(f"'{path}' is not a readable NumPy file: {err}") from err
    except (OSError, EOFError) as err:
        raise VolumeReadError(f"'{path}' is not a readable NumPy file: {err}") from err
    meta = {}
    labels = {}
    try:
        if isinstance(loaded, np.ndarray):
            data = loaded
        else:
            with loaded:
                names = loaded.files
                if "data" in names:
                    data = loaded["data"]
                elif len([n for n in names if not n.startswith("label_")]) == 1:
                    data = loaded[[n for n in names if not n.startswith("label_")][0]]
                else:
                    raise VolumeReadError(
                        f"'{path}' holds arrays {names}; name the volume 'data'")
                for key in NPZ_KEYS[1:]:
                    if key in names:
                        meta[key] = loaded[key]
                for n in names:
                    if n.startswith("label_"):
                        labels[n[len("label_"):]] = loaded[n].astype(np.uint8)
    except ValueError as err:  # an object array inside an .npz is only found when read
        raise VolumeReadError(
            f"'{path}' holds pickled Python objects, which Volumina never loads (they can "
            "run code); save plain numeric arrays with numpy.savez") from err
    if spacing is not None:
        meta["spacing"] = spacing
    return Volume(data=data, spacing=tuple(meta.get("spacing", (1.0, 1.0, 1.0))),
                  origin=meta.get("origin", np.zeros(3)),
                  direction=meta.get("direction", AXIAL), times=meta.get("times"),
                  labels=labels, name=os.path.splitext(os.path.basename(path))[0],
                  meta={"source": "numpy"})


def write_npz(volume: Volume, path: str) -> None:
    """Write a Volume (data, geometry, labels, times) as Volumina's .npz."""
    labels = {f"label_{k}": v for k, v in volume.labels.items()}
    extra = {"times": volume.times} if volume.times is not None else {}
    np.savez_compressed(path, data=volume.data, spacing=np.asarray(volume.spacing),
                        origin=volume.origin, direction=volume.direction, **extra, **labels)


def read_raw(path: str, shape, dtype, spacing=(1.0, 1.0, 1.0), byte_order: str = "little",
             offset: int = 0) -> Volume:
    """Raw voxels with an explicit ``shape`` (z, y, x), ``dtype``, ``spacing`` (mm, z y x),
    byte order and header ``offset`` in bytes."""
    try:
        dt = np.dtype(dtype)
    except TypeError as err:
        raise ParameterError(f"'{dtype}' is not a NumPy dtype (try int16, uint8, float32)") from err
    if byte_order not in ("little", "big"):
        raise ParameterError("byte order must be 'little' or 'big'")
    dt = dt.newbyteorder("<" if byte_order == "little" else ">")
    shape = tuple(int(s) for s in shape)
    if not os.path.isfile(path):
        raise VolumeReadError(f"'{path}' does not exist")
    size = os.path.getsize(path) - offset
    need = int(np.prod(shape)) * dt.itemsize
    if size != need:
        raise VolumeReadError(
            f"'{path}' holds {size} bytes after the {offset}-byte header, but shape {shape} of "
            f"{dt.name} needs {need}; check the shape, dtype and header size")
    data = np.fromfile(path, dtype=dt, offset=offset).reshape(shape)
    return Volume(data=data.astype(dt.newbyteorder("="), copy=False), spacing=spacing,
                  name=os.path.splitext(os.path.basename(path))[0], meta={"source": "raw"})
