"""InVesalius project reader (``.inv3``: a gzip tar of plists and raw arrays).

Members are read straight from the archive in memory; nothing is extracted to disk, and any
member whose path is absolute, climbs out with '..', or is a link makes the whole file
rejected (an archive made to write outside its folder is not a study).
"""
from __future__ import annotations

import os
import plistlib
import posixpath
import tarfile
import zlib

import numpy as np

from ..errors import VolumeReadError, missing_file
from ..volume import Volume
from .limits import check_declared, read_into


def _check_members(tar: tarfile.TarFile, path: str) -> dict[str, tarfile.TarInfo]:
    members = {}
    for m in tar.getmembers():
        name = m.name
        norm = posixpath.normpath(name)
        if name.startswith(("/", "\\")) or norm == ".." or norm.startswith("../") \
                or ":" in name.split("/")[0] or m.issym() or m.islnk() or m.isdev():
            raise VolumeReadError(
                f"'{path}' is unsafe: archive member '{name}' points outside its folder "
                "(or is a link); the file is not a genuine InVesalius project")
        if m.isfile():
            members[posixpath.basename(norm)] = m
    return members


PLIST_BYTES = 16 << 20       # a project's plists are small; a larger one is not a project


def _spacing(main, path: str) -> tuple[float, float, float]:
    try:
        values = [float(s) for s in main["spacing"]]
    except (KeyError, TypeError, ValueError) as err:
        raise VolumeReadError(f"'{path}': main.plist has no spacing of three numbers") from err
    if len(values) != 3 or not all(np.isfinite(v) and v > 0 for v in values):
        raise VolumeReadError(f"'{path}': main.plist's spacing {values} must be three positive mm values")
    return tuple(values)


def read_inv3(path: str, limit: int | None = None) -> Volume:
    """Read an InVesalius project (.inv3: a gzip tar of main.plist, matrix.dat and masks).
    Sizes are checked before a member is inflated: each plist against PLIST_BYTES, the
    matrix and masks against their declared shapes and ``limit`` voxels."""
    try:
        tar = tarfile.open(path, "r:*")
    except FileNotFoundError as err:
        raise missing_file(path) from err
    except (tarfile.TarError, OSError, EOFError) as err:
        raise VolumeReadError(f"'{path}' is not an InVesalius project (not a gzip tar): {err}") from err
    with tar:
        try:
            members = _check_members(tar, path)

            def read(name: str, need: int | None = None, dtype=None):
                if name not in members:
                    raise VolumeReadError(f"'{path}' has no '{name}'; the project is incomplete")
                size = members[name].size
                if (need is None and size > PLIST_BYTES) or (need is not None and size != need):
                    expected = "more than a project file" if need is None else f"not the {need} its shape needs"
                    raise VolumeReadError(f"'{path}': member '{name}' holds {size} bytes, {expected}; the project "
                                          "is damaged")
                f = tar.extractfile(members[name])
                return f.read() if dtype is None else read_into(f, dtype, need // np.dtype(dtype).itemsize, path)

            main = plistlib.loads(read("main.plist"))
            if not isinstance(main, dict) or not isinstance(main.get("matrix"), dict):
                raise VolumeReadError(f"'{path}': main.plist describes no matrix; not an InVesalius project")
            _spacing(main, path)
            mat = main["matrix"]
            shape = tuple(int(s) for s in mat["shape"])
            dtype = np.dtype(mat.get("dtype", "int16")).newbyteorder("<")
            if len(shape) != 3 or dtype.kind not in "biuf":
                raise VolumeReadError(f"'{path}': the matrix must be 3D numbers, got shape {shape} of {dtype}")
            need = check_declared(path, shape, dtype.itemsize, limit)
            data = read(mat.get("filename", "matrix.dat"), need, dtype).reshape(shape)
            if not dtype.isnative:
                data = data.byteswap().view(dtype.newbyteorder("="))
            labels = {}
            for key in sorted(main.get("masks", {}), key=int):
                mp = plistlib.loads(read(main["masks"][key]))
                mshape = tuple(int(s) for s in mp["mask_shape"])
                if len(mshape) != 3:
                    raise VolumeReadError(f"'{path}': mask '{mp.get('mask_file')}' is not 3D")
                m = read(mp["mask_file"], check_declared(path, mshape, 1, limit, what="mask voxels"),
                         np.uint8).reshape(mshape)
                # One voxel of padding at the start of each axis; 255 marks the inside.
                inside = m[1:, 1:, 1:] >= 128
                labels[str(mp.get("name", f"mask {key}"))] = inside.astype(np.uint8)
        except (tarfile.TarError, OSError, EOFError, KeyError, ValueError, TypeError, zlib.error,
                plistlib.InvalidFileException) as err:
            raise VolumeReadError(f"'{path}' is a damaged InVesalius project: {err}") from err
    sx, sy, sz = _spacing(main, path)
    modality = str(main.get("modality", ""))
    # InVesalius keeps axial slices with rows running from posterior to anterior (the face
    # at high y, checked on Cranium.inv3) and slices from inferior to superior: in LPS the y
    # axis therefore points anterior (-y). It stores no patient position, so voxel 0 sits at
    # y = (ny - 1) * sy and everything else at the world origin.
    direction = np.array([[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]])
    origin = np.array([0.0, (data.shape[1] - 1) * sy, 0.0])
    return Volume(data=data, spacing=(sz, sy, sx), origin=origin, direction=direction,
                  modality=modality,
                  unit="HU" if modality == "CT" else "", labels=labels,
                  name=str(main.get("name", os.path.basename(path))),
                  meta={"source": "inv3",
                        "window": (float(main.get("window_level", 0)),
                                   float(main.get("window_width", 0)))})
