"""NumPy (.npy/.npz, never unpickled) and raw binary volumes."""
from __future__ import annotations

import os
import sys
import zipfile
import zlib

import numpy as np

from ..errors import ParameterError, VolumeReadError, missing_file
from ..volume import AXIAL, Volume
from .header_values import numbers
from .limits import check_declared, read_limit

# .npz keys Volumina writes and reads; 'data' may also be the only array in the file.
NPZ_KEYS = ("data", "spacing", "origin", "direction", "times")


NPY_MAGIC, ZIP_MAGIC = b"\x93NUMPY", b"PK\x03\x04"


def _npy_header(f, where: str):
    """(shape, dtype) of the .npy stream ``f`` from its header alone."""
    try:
        version = np.lib.format.read_magic(f)
        if version == (1, 0):
            shape, _, dtype = np.lib.format.read_array_header_1_0(f)
        elif version in ((2, 0), (3, 0)):
            shape, _, dtype = np.lib.format.read_array_header_2_0(f)
        else:
            raise ValueError(f"unknown .npy version {version}")
    except (ValueError, OSError, EOFError, SyntaxError) as err:
        raise VolumeReadError(f"'{where}' is not a readable NumPy array: {err}") from err
    if dtype.hasobject:
        raise VolumeReadError(f"'{where}' holds pickled Python objects, which Volumina never loads (they can "
                              "run code); save plain numeric arrays with numpy.save/savez")
    return shape, dtype


def check_numpy(path: str, limit: int | None = None) -> None:
    """Every array a .npy/.npz declares, checked against the file and ``limit`` voxels
    before anything is read (a .npz member's declared size is what it inflates to)."""
    with open(path, "rb") as f:
        magic = f.read(6)
    if magic.startswith(NPY_MAGIC):
        with open(path, "rb") as f:
            shape, dtype = _npy_header(f, path)
            offset = f.tell()
        check_declared(path, shape or (1,), dtype.itemsize, limit, available=os.path.getsize(path) - offset)
    elif magic.startswith(ZIP_MAGIC[:4]):
        try:
            with zipfile.ZipFile(path) as z:
                total = 0
                for info in z.infolist():     # every member, whatever its name: NumPy loads any that it is asked
                    with z.open(info) as member:
                        if member.read(6) != NPY_MAGIC:
                            raise VolumeReadError(f"'{path}' holds a member '{info.filename}' that is not a NumPy "
                                                  "array; save the volume with numpy.savez alone")
                    with z.open(info) as member:
                        shape, dtype = _npy_header(member, f"{path}:{info.filename}")
                    total += check_declared(f"{path}:{info.filename}", shape or (1,), dtype.itemsize, limit,
                                            available=info.file_size)
                if total > 8 * (limit or read_limit()):
                    raise VolumeReadError(f"'{path}' holds {total / 2**30:.1f} GiB of arrays in all; more than "
                                          "Volumina reads at once (raise --max-voxels)")
        except (zipfile.BadZipFile, OSError, EOFError, ValueError, zlib.error) as err:
            raise VolumeReadError(f"'{path}' is a damaged .npz archive (truncated, or not written whole): {err}; "
                                  "save it again") from err
    else:
        raise VolumeReadError(f"'{path}' is not a NumPy file (no .npy or .npz signature); save volumes with "
                              "numpy.save or numpy.savez")


def read_numpy(path: str, spacing=None, limit: int | None = None) -> Volume:
    """Read ``.npy`` (an array in z, y, x) or ``.npz`` (``data`` plus optional ``spacing``,
    ``origin``, ``direction``, ``times`` and ``label_*`` masks). ``spacing`` (mm, z y x)
    overrides or supplies what the file lacks; sizes are checked first (:func:`check_numpy`)."""
    check_numpy(path, limit)
    try:
        loaded = np.load(path, allow_pickle=False)
    except FileNotFoundError as err:
        raise missing_file(path) from err
    except ValueError as err:
        if "pickle" in str(err):
            raise VolumeReadError(
                f"'{path}' holds pickled Python objects, which Volumina never loads (they can "
                "run code); save plain numeric arrays with numpy.save/savez") from err
        raise VolumeReadError(f"'{path}' is not a readable NumPy file: {err}") from err
    except (OSError, EOFError, zipfile.BadZipFile, zlib.error) as err:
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
    except (OSError, EOFError, zipfile.BadZipFile, zlib.error) as err:
        raise VolumeReadError(f"'{path}' is a damaged .npz archive (truncated, or not written whole): {err}; "
                              "save it again") from err
    for key, count, positive in (("spacing", 3, True), ("origin", 3, False), ("direction", 9, False)):
        if key in meta:
            meta[key] = numbers(meta[key], f"its '{key}' array", path, count, positive=positive)
    if "direction" in meta:
        meta["direction"] = meta["direction"].reshape(3, 3)
    if "times" in meta:
        meta["times"] = numbers(meta["times"], "its 'times' array", path)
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


def raw_dtype(dtype, byte_order: str | None = None) -> tuple[np.dtype, list[str]]:
    """(the NumPy dtype of raw voxels, notes): a number type (bool, integers, floats); its
    byte order the one the dtype names (``>i2``: big-endian), else ``byte_order``, else
    little-endian, said in a note when it is not this machine's."""
    try:
        dt = np.dtype(dtype)
    except (TypeError, ValueError) as err:
        raise ParameterError(f"'{dtype}' is not a NumPy dtype (--raw-dtype: try int16, uint8, float32)") from err
    if dt.kind not in "biuf" or dt.itemsize > 8:
        raise ParameterError(f"raw voxels are numbers: '{dtype}' ({dt}) is not a number type; give --raw-dtype as "
                             "one of int8, int16, int32, uint8, uint16, uint32, float32, float64 ('>' before it "
                             "for big-endian)")
    if byte_order not in (None, "little", "big"):
        raise ParameterError("byte order must be 'little' or 'big'")
    named = {"<": "little", ">": "big"}.get(dt.byteorder) if dt.itemsize > 1 else None
    if named and byte_order and named != byte_order:
        raise ParameterError(f"'{dtype}' is {named}-endian but the byte order given is {byte_order}; give one")
    order = named or byte_order or "little"
    notes = [] if dt.itemsize == 1 or order == sys.byteorder else \
        [f"the raw voxels are read as {order}-endian {dt.name}" + ("" if named else " (give '>' before --raw-dtype "
                                                                   "for big-endian)")]
    return dt.newbyteorder("<" if order == "little" else ">"), notes


def read_raw(path: str, shape, dtype, spacing=(1.0, 1.0, 1.0), byte_order: str | None = None,
             offset: int = 0, limit: int | None = None) -> Volume:
    """Raw voxels with an explicit ``shape`` (z, y, x), ``dtype`` (raw_dtype: its byte order,
    else ``byte_order``, else little-endian), ``spacing`` (mm, z y x) and header ``offset``
    in bytes."""
    dt, notes = raw_dtype(dtype, byte_order)
    shape = tuple(int(s) for s in shape)
    if len(shape) != 3:
        raise ParameterError(f"a raw volume's shape is three sizes (z, y, x), got {shape}")
    if not os.path.isfile(path):
        raise missing_file(path)
    size = os.path.getsize(path) - offset
    need = check_declared(path, shape, dt.itemsize, limit)     # (Python integers: no overflow)
    if size != need:
        raise VolumeReadError(
            f"'{path}' holds {size} bytes after the {offset}-byte header, but shape {shape} of "
            f"{dt.name} needs {need}; check the shape, dtype and header size")
    data = np.fromfile(path, dtype=dt, offset=offset).reshape(shape)
    return Volume(data=data.astype(dt.newbyteorder("="), copy=False), spacing=spacing,
                  name=os.path.splitext(os.path.basename(path))[0], meta={"source": "raw", "notes": notes})
