"""Resampling with the reconstruction filters of thesis 2.1.2.

Filters (x in input voxels): box (Eq. 2.3, T = 1/2), tent (Eq. 2.4, T = 1: trilinear),
cubic B-spline (approximating, support 2), and sinc (Eq. 2.2) windowed by a Lanczos window
of 3 lobes. When the grid gets coarser by a factor f the kernel is stretched by f so it also
low-passes (anti-aliasing); weights are normalised to sum to one and the edge voxels are
repeated past the border. Filtering is separable: in-plane per z slice, then along z in slabs,
so temporary memory stays at a few slices beyond the input and output.
"""
from __future__ import annotations

import dataclasses
import math
import zlib

import numpy as np

from .errors import ParameterError, VolumeReadError
from .labels import LabelAtlas
from .vocabulary import Term, Vocabulary
from .volume import Volume


def box(x):
    """The box filter kernel."""
    return (np.abs(x) < 0.5).astype(float)


def tent(x):
    """The tent (linear) filter kernel."""
    return np.clip(1.0 - np.abs(x), 0.0, None)


def cubic_bspline(x):
    """The cubic B-spline filter kernel."""
    a = np.abs(x)
    return np.where(a < 1, (4 - 6 * a**2 + 3 * a**3) / 6,
                    np.where(a < 2, (2 - a) ** 3 / 6, 0.0))


def windowed_sinc(x, lobes: int = 3):
    """The Lanczos-windowed sinc kernel with ``lobes`` lobes."""
    return np.where(np.abs(x) < lobes, np.sinc(x) * np.sinc(x / lobes), 0.0)


# Downsampling filters (thesis 2.1.2): value = (kernel, support in input samples).
DOWNSAMPLE_FILTERS = Vocabulary("downsampling filter", [
    Term("box", "Box", "Nearest-neighbour box filter (blocky)", value=(box, 0.5)),
    Term("tent", "Tent", "Linear (tent) filter: smooth and fast", value=(tent, 1.0)),
    Term("bspline", "B-spline", "Cubic B-spline: smoother, no ringing", value=(cubic_bspline, 2.0)),
    Term("sinc", "Windowed sinc", "Lanczos-3: sharpest, may ring at edges", value=(windowed_sinc, 3.0)),
])


def weight_matrix(n_in: int, n_out: int, filter: str = "tent") -> np.ndarray:
    """(n_out, n_in) float32 weights taking n_in samples to n_out over the same extent."""
    kernel, support = DOWNSAMPLE_FILTERS.value(filter)
    scale = n_in / n_out
    stretch = max(1.0, scale)
    centres = (np.arange(n_out) + 0.5) * scale - 0.5
    reach = int(np.ceil(support * stretch)) + 1
    offsets = np.arange(-reach, reach + 1)
    idx = np.floor(centres)[:, None].astype(int) + offsets[None, :]
    w = kernel((idx - centres[:, None]) / stretch)
    W = np.zeros((n_out, n_in))
    np.add.at(W, (np.repeat(np.arange(n_out), idx.shape[1]), np.clip(idx, 0, n_in - 1).ravel()),
              w.ravel())
    W /= W.sum(axis=1, keepdims=True)
    return W.astype(np.float32)


def resample_array(data: np.ndarray, shape, filter: str = "tent", slab: int = 16) -> np.ndarray:
    """Resample a (z, y, x) array to ``shape`` over the same extent. Returns float32.
    Memory: output plus one in-plane-resampled copy (float32) plus a slab."""
    nz, ny, nx = data.shape
    oz, oy, ox = (int(s) for s in shape)
    if min(oz, oy, ox) < 1:
        raise ParameterError(f"resampled shape must be positive, got {shape}")
    wy, wx, wz = weight_matrix(ny, oy, filter), weight_matrix(nx, ox, filter), weight_matrix(nz, oz, filter)
    plane = np.empty((nz, oy, ox), dtype=np.float32)
    for z in range(nz):
        plane[z] = wy @ data[z].astype(np.float32, copy=False) @ wx.T
    out = np.empty((oz, oy, ox), dtype=np.float32)
    for y0 in range(0, oy, slab):
        block = plane[:, y0:y0 + slab, :]
        out[:, y0:y0 + slab, :] = np.tensordot(wz, block, axes=(1, 0))
    return out


def stream_to_shape(stream, shape, filter: str = "tent", progress=None) -> Volume:
    """The study of a core/io/slice_stream.py SliceStream resampled onto ``shape`` (z, y, x)
    over its extent as it is read, slice by slice: the same weights as :func:`resample`
    (each output slice a sum of the resampled input slices its filter reaches), so the
    source is never held whole. Memory: the output (float32), one input slice and its
    resampled plane. Returns a float32 Volume with the stream's geometry and notes."""
    nz, ny, nx = stream.shape
    oz, oy, ox = (int(s) for s in shape)
    wy, wx, wz = weight_matrix(ny, oy, filter), weight_matrix(nx, ox, filter), weight_matrix(nz, oz, filter)
    out = np.zeros((oz, oy, ox), dtype=np.float32)
    try:
        for z in range(nz):
            plane = wy @ _slice_of(stream, z).astype(np.float32, copy=False) @ wx.T
            for zo in np.flatnonzero(wz[:, z]):
                out[zo] += wz[zo, z] * plane
            if progress and z % 16 == 15:
                progress((z + 1) / nz, "reading and downsampling")
    finally:
        stream.close()
    old, new = np.asarray(stream.shape, float), np.asarray(shape, float)
    spacing = np.asarray(stream.spacing) * old / new
    origin = np.asarray(stream.origin, float) + np.asarray(stream.direction) @ ((0.5 * old / new - 0.5)
                                                                               * np.asarray(stream.spacing))
    return Volume(data=out, spacing=tuple(spacing), origin=origin, direction=stream.direction,
                  modality=stream.modality, unit=stream.unit, name=stream.name,
                  meta={**stream.meta, "resampled": filter})


def _slice_of(stream, z: int) -> np.ndarray:
    """Slice z of a stream; a file that breaks off or is corrupt past its header is a
    VolumeReadError naming the slice (nothing is made of the slices before it)."""
    where = f"'{stream.path or stream.name}'"
    try:
        sl = stream.read(z)
    except (OSError, EOFError, ValueError, zlib.error) as err:
        raise VolumeReadError(f"{where}: slice {z + 1} of {stream.shape[0]} could not be read ({err}); "
                              "the file is damaged or incomplete: copy it again from its source") from err
    if sl.shape != tuple(stream.shape[1:]):
        raise VolumeReadError(f"{where}: slice {z + 1} is {sl.shape[1]} x {sl.shape[0]} pixels, the study "
                              f"{stream.shape[2]} x {stream.shape[1]}: its slices must all be one size")
    return sl


def _nearest(mask: np.ndarray, shape) -> np.ndarray:
    idx = [np.clip(np.round((np.arange(o) + 0.5) * n / o - 0.5).astype(int), 0, n - 1)
           for n, o in zip(mask.shape, shape)]
    return mask[np.ix_(*idx)]


def resample(volume: Volume, shape, filter: str = "tent") -> Volume:
    """Resample ``volume`` onto a grid of ``shape`` (z, y, x) covering the same extent.
    Labels follow by nearest neighbour."""
    old = np.asarray(volume.shape, dtype=float)
    new = np.asarray(shape, dtype=float)
    spacing = np.asarray(volume.spacing) * old / new
    shift = (0.5 * old / new - 0.5) * np.asarray(volume.spacing)  # first new centre, old axes
    origin = volume.origin + volume.direction @ shift
    def resampled(arr):
        if arr.ndim == 4:
            return np.stack([resample_array(f, shape, filter) for f in arr])
        return resample_array(arr, shape, filter)
    data = resampled(volume.data)
    channels = [dataclasses.replace(c, data=data if c.data is volume.data else resampled(c.data))  # (one array
                for c in volume.channels]                                                  # when shared)
    return Volume(data=data, spacing=tuple(spacing), origin=origin, direction=volume.direction,
                  modality=volume.modality, unit=volume.unit, times=volume.times,
                  labels={k: _nearest(v, shape) for k, v in volume.labels.items()},
                  atlas=None if volume.atlas is None else LabelAtlas(_nearest(volume.atlas.ids, shape),
                                                                     volume.atlas.table),
                  name=volume.name, meta={**volume.meta, "resampled": filter}, channels=channels,
                  true_color=volume.true_color)


def resample_isotropic(volume: Volume, spacing_mm: float | None = None,
                       filter: str = "tent", max_voxels: int | None = None) -> Volume:
    """Resample onto (nearly) isotropic voxels of ``spacing_mm`` (default: the finest
    spacing, or the finest whose grid holds at most ``max_voxels``: a study of 1000 x 0.001
    x 0.001 mm voxels is not blown up to 10^14 voxels first). The extent is kept exactly,
    so each spacing is rounded to fit a whole number of voxels."""
    target = float(spacing_mm or min(volume.spacing))
    if not (math.isfinite(target) and target > 0):
        raise ParameterError("isotropic spacing must be positive")
    extent = [n * s for n, s in zip(volume.shape, volume.spacing)]
    if max_voxels:
        target = max(target, (math.prod(extent) / int(max_voxels)) ** (1 / 3))
    shape = [max(1, int(round(e / target))) for e in extent]
    while max_voxels and math.prod(shape) > int(max_voxels):
        target *= 1.01
        shape = [max(1, int(round(e / target))) for e in extent]
    return resample(volume, shape, filter)


def fit_to_budget(volume: Volume, max_voxels: int, filter: str = "tent", max_axis: int | None = None) -> Volume:
    """Downsample uniformly so the spatial grid holds at most ``max_voxels`` voxels (and
    ``max_axis`` along any axis); a volume already within the budget is returned unchanged."""
    shape = budget_shape(volume.shape, max_voxels, max_axis)
    return volume if shape == tuple(volume.shape) else resample(volume, shape, filter)


def budget_shape(shape, max_voxels: int, max_axis: int | None = None) -> tuple:
    """The spatial grid ``fit_to_budget`` makes of one of ``shape``: the same when it holds
    at most ``max_voxels`` voxels and ``max_axis`` along each axis, else every axis shrunk
    by one factor (then the longest trimmed until it fits), at least 2 voxels each (an axis of
    one voxel, a single slice, stays one)."""
    if max_voxels < 8:
        raise ParameterError(f"a voxel budget of {max_voxels} is too small (at least 8)")
    shape = [int(s) for s in shape]
    n = math.prod(shape)
    thick = max(1, sum(s > 1 for s in shape))      # a single slice stays one: only its other axes shrink
    f = max(1.0, (n / max_voxels) ** (1 / thick), max(shape) / max_axis if max_axis else 1.0)
    if f == 1.0:
        return tuple(shape)
    out = [max(min(2, s), int(s / f)) for s in shape]
    while math.prod(out) > max_voxels or (max_axis and max(out) > max_axis):
        out[int(np.argmax(out))] -= 1
    return tuple(out)
