"""MRC/CCP4 density maps (cryo-EM, electron tomography, crystallography): ``.mrc``, ``.map``,
``.rec``, ``.ccp4`` (gzip-compressed too), read with mrcfile.

Geometry: the voxel size is the header's cell size over its sampling (mrcfile's
``voxel_size``), in ångström, 1e-7 mm; the map's axes are put in x, y, z order whatever the
file's MAPC/MAPR/MAPS; the first voxel sits at the header's ``origin`` when it is set,
else at its start indices (NXSTART...) times the voxel size, as UCSF ChimeraX places maps.
Density values have no absolute scale: the map's modality is EM, whose presets fit the
values above the noise (core/value_scale.py).
"""
from __future__ import annotations

import os
import warnings
import zlib

import numpy as np

from ..errors import VolumeReadError
from ..lazy import lazy_module
from ..volume import Volume
from .header_values import numbers
from .limits import check_declared
from .units import mm_per

mrcfile = lazy_module("mrcfile")

MRC_SUFFIXES = (".mrc", ".map", ".rec", ".ccp4", ".mrcs", ".st", ".ali", ".mrc.gz", ".map.gz", ".ccp4.gz")
MAX_ORIGIN_A = 1e10           # 1 m in ångström: no map lies farther from its origin
_MODES = {0: np.int8, 1: np.int16, 2: np.float32, 6: np.uint16, 12: np.float16}


def _open(path: str):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")     # header oddities mrcfile only warns about (checked below)
        if path.lower().endswith((".gz", ".bz2")):
            return mrcfile.open(path, mode="r", permissive=True)
        return mrcfile.mmap(path, mode="r", permissive=True)


def declared_shape(path: str) -> tuple:
    """(z, y, x) of the map from its header alone."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with mrcfile.open(path, mode="r", permissive=True, header_only=True) as mrc:
            h = mrc.header
            return int(h.nz), int(h.ny), int(h.nx)


def read_mrc(path: str, limit: int | None = None) -> Volume:
    """Read an MRC/CCP4 map; its header's shape is checked against ``limit`` first."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            with mrcfile.open(path, mode="r", permissive=True, header_only=True) as mrc:
                h = mrc.header.copy()
    except (ValueError, OSError, EOFError) as err:
        raise VolumeReadError(f"'{path}' is not a readable MRC/CCP4 map: {_line(err)}") from err
    mode = int(h.mode)
    if mode in (3, 4):
        raise VolumeReadError(f"'{path}' holds complex values (MRC mode {mode}: a Fourier transform); Volumina "
                              "reads real-space maps")
    if mode not in _MODES and mode != 101:
        raise VolumeReadError(f"'{path}' has MRC mode {mode}, which Volumina does not read (0, 1, 2, 6, 12, 101)")
    nc, nr, ns = int(h.nx), int(h.ny), int(h.nz)          # columns, rows, sections as stored
    check_declared(path, (ns, nr, nc), np.dtype(_MODES.get(mode, np.uint8)).itemsize, limit)
    notes = []
    axes = [int(h.mapc), int(h.mapr), int(h.maps)]        # which of x (1), y (2), z (3) each holds
    if sorted(axes) != [1, 2, 3]:
        notes.append(f"the map's axis order (MAPC/MAPR/MAPS {axes}) is not a permutation of 1, 2, 3: the "
                     "standard order is assumed")
        axes = [1, 2, 3]
    try:
        with _open(path) as mrc:
            if mrc.data is None or mrc.data.size != ns * nr * nc:
                raise VolumeReadError(f"'{path}' is truncated: its header declares {ns} x {nr} x {nc} values")
            stored = np.asarray(mrc.data).reshape(ns, nr, nc)  # (sections, rows, columns)
            vs = mrc.voxel_size
            voxel = np.array([float(vs.x), float(vs.y), float(vs.z)])
            # file axis of x, y and z: columns are file axis 2, rows 1, sections 0
            file_axis = {axes[0]: 2, axes[1]: 1, axes[2]: 0}
            data = np.ascontiguousarray(np.transpose(stored, (file_axis[3], file_axis[2], file_axis[1])))
    except (ValueError, EOFError, OSError, zlib.error) as err:      # (a truncated .gz ends early)
        raise VolumeReadError(f"'{path}' is not a readable MRC/CCP4 map (truncated or damaged?): "
                              f"{_line(err)}") from err
    if data.dtype == np.float16:
        data = data.astype(np.float32)
    voxel = _voxel_sizes(voxel, notes)
    starts = {axes[0]: int(h.nxstart), axes[1]: int(h.nystart), axes[2]: int(h.nzstart)}
    origin = np.array([float(h.origin.x), float(h.origin.y), float(h.origin.z)])
    if not np.all(np.isfinite(origin)) or not np.any(origin):
        origin = np.array([starts[1], starts[2], starts[3]], float) * voxel
    numbers(origin, "the map's origin (Å)", path, 3, lo=-MAX_ORIGIN_A, hi=MAX_ORIGIN_A,
            fix="a map lies within a metre of its origin: correct the header's ORIGIN (or NXSTART...)")
    if int(h.ispg) == 0 and ns > 1:
        notes.append("the file is an image stack (space group 0); its images are placed as slices")
    angstrom = mm_per("Å")
    return Volume(data=data, spacing=tuple(voxel[::-1] * angstrom), origin=origin * angstrom,
                  name=_stem(path), modality="EM", meta={"source": "mrc", "notes": notes})


def _voxel_sizes(voxel: np.ndarray, notes: list) -> np.ndarray:
    """Each axis's voxel size on its own (ångström, x, y, z): an axis whose cell or sampling
    is 0 (common for the z of a 2D image or a stack) takes the others' mean, or 1 Å when no
    axis has one; a note says which."""
    good = np.isfinite(voxel) & (voxel > 0)
    if good.all():
        return voxel
    names = [a for a, ok in zip("xyz", good) if not ok]
    if good.any():
        fill = float(voxel[good].mean())
        notes.append(f"the map gives no voxel size along {', '.join(names)} (its cell is 0 there): "
                     f"{fill:.4g} Å is assumed, the other axes' size")
    else:
        fill = 1.0
        notes.append("the map gives no voxel size (its cell is empty): 1 Å voxels are assumed")
    return np.where(good, voxel, fill)


def _stem(path: str) -> str:
    name = os.path.basename(path)
    for ext in sorted(MRC_SUFFIXES, key=len, reverse=True):
        if name.lower().endswith(ext):
            return name[:-len(ext)]
    return name


def _line(err) -> str:
    return " ".join(str(err).split())[:200]
