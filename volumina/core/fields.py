"""Derived voxel fields for classification (thesis 3.1.3-3.1.5).

Every function takes a Volume (or a (z, y, x) array with its spacing) and returns float32
arrays on the same grid, computed in slabs along z (or small z-y blocks) with the halo each
stencil needs, so the temporary memory is a few slabs beyond the output. Gradients are returned as (3, z, y, x)
with components in array order (d/dz, d/dy, d/dx); 'mm' units divide by the spacing,
'voxel' units do not. Borders repeat the edge voxel (so a border derivative is half a
one-sided difference).
"""
from __future__ import annotations

import numpy as np

from .errors import ParameterError
from .parallel import on_every_core
from .transfer import extinction
from .vocabulary import Term, Vocabulary
from .volume import Volume

SLAB_BYTES = 32 << 20
MIN_ROWS = 4  # a slab's halo is recomputed: thin slabs would redo most of the work
GRADIENT_METHODS = Vocabulary("gradient stencil", [
    Term("central", "Central (6)", "Central differences, Eq. 3.4"),
    Term("sobel27", "27 neighbours", "The same differences averaged over a 3x3x3 neighbourhood: smoother"),
])


def _as_array(vol_or_array, spacing):
    if isinstance(vol_or_array, Volume):
        if vol_or_array.is_time_series:
            raise ParameterError("derived fields take one frame: pass volume.frame(t)")
        return vol_or_array.data, np.asarray(vol_or_array.spacing, float)
    arr = np.asarray(vol_or_array)
    if arr.ndim != 3:
        raise ParameterError(f"a field needs a 3D array, got shape {arr.shape}")
    return arr, np.asarray(spacing if spacing is not None else (1.0, 1.0, 1.0), float)


def _rows(shape, copies: int = 8, min_rows: int = MIN_ROWS) -> int:
    return max(min_rows, SLAB_BYTES // (4 * copies * shape[1] * shape[2]))


BLOCK_ELEMENTS = 1 << 18   # ~1 MB float32 per temporary: stencil blocks stay in cache


def _halo_blocks(shape):
    """(z0, z1, y0, y1) blocks for stencils that recompute a halo per block: square in
    (z, y) and the full x rows, about BLOCK_ELEMENTS voxels, so the ~17 block-sized
    temporaries of the 27-neighbour and curvature stencils stay in the CPU caches (slabs
    of whole planes fall out of them on 512^2 slices and run 4x slower) while the halo's
    share of the work stays moderate (measured fastest at 2^18 voxels: 1 MB temporaries)."""
    side = max(8, int(np.sqrt(BLOCK_ELEMENTS / max(1, shape[2]))))
    for z0 in range(0, shape[0], side):
        for y0 in range(0, shape[1], side):
            yield z0, min(shape[0], z0 + side), y0, min(shape[1], y0 + side)


def _padded(arr, z0, z1, y0, y1, halo):
    """float32 block arr[z0 - halo : z1 + halo, y0 - halo : y1 + halo] with x padded by
    ``halo``, repeating the edge voxel wherever the block reaches past the volume."""
    iz = np.clip(np.arange(z0 - halo, z1 + halo), 0, arr.shape[0] - 1)
    iy = np.clip(np.arange(y0 - halo, y1 + halo), 0, arr.shape[1] - 1)
    block = arr[iz[:, None], iy[None, :]].astype(np.float32)
    return np.pad(block, ((0, 0), (0, 0), (halo, halo)), mode="edge")


def _shift(a, axis, lo, hi):
    sl = [slice(None)] * a.ndim
    sl[axis] = slice(lo, a.shape[axis] - hi if hi else None)
    return a[tuple(sl)]


def _smooth121(a, axis):
    """[1, 2, 1] / 4 along ``axis``, consuming one padding voxel on each side."""
    return (_shift(a, axis, 0, 2) + 2 * _shift(a, axis, 1, 1) + _shift(a, axis, 2, 0)) * 0.25


def _gradient_padded(p, method):
    """Gradient of a slab padded by one voxel on every axis; output loses the padding."""
    out = []
    for axis in range(3):
        d = (_shift(p, axis, 2, 0) - _shift(p, axis, 0, 2)) * 0.5      # Eq. 3.4 along axis
        for other in range(3):
            if other == axis:
                continue
            d = _smooth121(d, other) if method == "sobel27" else _shift(d, other, 1, 1)
        out.append(d)
    return np.stack(out)


def gradient(vol, spacing=None, method: str = "central", units: str = "mm", out=None) -> np.ndarray:
    """Gradient (3, z, y, x) float32 by central differences (Eq. 3.4, six neighbours) or the
    smoother 27-neighbour stencil 'sobel27': the same central difference averaged over the
    3x3 cell across it with weights [1, 2, 1] x [1, 2, 1] / 16 (exact on linear ramps).
    Memory: the output (3 float32 copies, or ``out``: any float32 (3, z, y, x) view, such
    as three channels of a texture's texels) plus a slab."""
    arr, sp = _as_array(vol, spacing)
    if method not in GRADIENT_METHODS:
        raise ParameterError(f"unknown gradient method '{method}'; choose {' or '.join(GRADIENT_METHODS)}")
    if units not in ("mm", "voxel"):
        raise ParameterError("gradient units must be 'mm' or 'voxel'")
    scale = (1.0 / sp if units == "mm" else np.ones(3)).astype(np.float32)
    if out is None:
        out = np.empty((3, *arr.shape), np.float32)
    elif out.shape != (3, *arr.shape) or out.dtype != np.float32:
        raise ParameterError(f"the gradient's output must be float32 (3, {', '.join(map(str, arr.shape))})")
    if method == "central":
        rows = _rows(arr.shape)
        on_every_core(lambda z0: _central_into(out[:, z0:z0 + rows], arr, z0, min(arr.shape[0], z0 + rows), scale),
                      range(0, arr.shape[0], rows))
        return out

    def block(b):                                     # 27 neighbours: blocks with a halo
        z0, z1, y0, y1 = b
        g = _gradient_padded(_padded(arr, z0, z1, y0, y1, 1), method)
        g *= scale[:, None, None, None]
        out[:, z0:z1, y0:y1] = g
    on_every_core(block, _halo_blocks(arr.shape))
    return out


def _central_into(out, arr, z0, z1, scale):
    """Eq. 3.4 written straight into ``out`` (3, n, y, x): no padded copy, the edges as
    with a repeated edge voxel (half the one-sided difference)."""
    idx = np.clip(np.arange(z0 - 1, z1 + 1), 0, arr.shape[0] - 1)
    s = arr[idx].astype(np.float32)                    # the slab with one row each side
    h = [np.float32(0.5) * c for c in scale]
    np.subtract(s[2:], s[:-2], out=out[0])
    out[0] *= h[0]
    c = s[1:-1]
    for axis, o in ((1, out[1]), (2, out[2])):
        n = c.shape[axis]
        if n == 1:
            o[...] = 0.0
            continue
        def take(a, b, axis=axis):
            return c[(slice(None),) * axis + (slice(a, b),)]

        def put(a, b, axis=axis, o=o):
            return o[(slice(None),) * (axis - 1) + (slice(None), slice(a, b))]
        np.subtract(take(2, None), take(0, -2), out=put(1, -1))
        np.subtract(take(1, 2), take(0, 1), out=put(0, 1))
        np.subtract(take(n - 1, n), take(n - 2, n - 1), out=put(n - 1, n))
        o *= h[axis]


def gradient_magnitude(vol, spacing=None, method: str = "central", units: str = "mm") -> np.ndarray:
    """|grad V| (the field of Eq. 3.6), float32 (z, y, x); memory: output plus a slab."""
    arr, sp = _as_array(vol, spacing)
    out = np.empty(arr.shape, np.float32)
    rows = _rows(arr.shape)

    def slab(z0):
        z1 = min(arr.shape[0], z0 + rows)
        g = gradient(arr[max(0, z0 - 1):z1 + 1], sp, method, units)
        g = g[:, z0 - max(0, z0 - 1):][:, :z1 - z0]
        out[z0:z1] = np.sqrt(np.einsum("i...,i...->...", g, g))
    on_every_core(slab, range(0, arr.shape[0], rows))
    return out


def _normalize(g, eps):
    """Unit gradients and a validity mask: gradients shorter than ``eps`` have no direction."""
    mag = np.sqrt(np.einsum("i...,i...->...", g, g))
    valid = mag > eps
    np.maximum(mag, eps, out=mag)
    return g / mag, valid


def _direction_eps(arr, spacing) -> float:
    """A gradient length below which the direction is noise: 1e-6 of the steepest
    possible step, the same for every slab."""
    lo, hi = float(arr.min()), float(arr.max())
    return max(hi - lo, 1e-30) * 1e-6 / float(np.min(spacing))


def normalized_gradient(vol, spacing=None, method: str = "central") -> np.ndarray:
    """Unit gradient vectors (3, z, y, x) in mm units (zero where the field is flat)."""
    arr, sp = _as_array(vol, spacing)
    g = gradient(arr, sp, method, "mm")
    n, valid = _normalize(g, _direction_eps(arr, sp))
    n *= valid
    return n


def world_normals(volume: Volume, method: str = "central") -> np.ndarray:
    """Unit gradient vectors (3, ...) in the study's world frame (LPS mm, the frame of its
    grids and of the Blender object's local space), components (x, y, z): the direction of
    increasing value, for shading and outlines. A gradient is a covector, so it maps with
    the inverse transpose of the direction matrix (exact for sheared, gantry-tilted grids
    too) and is normalised again. Zero where the field is flat."""
    n = normalized_gradient(volume, method=method)
    m = np.linalg.inv(np.asarray(volume.direction, float)).T.astype(np.float32)
    out = np.einsum("ij,j...->i...", m, n)
    length = np.sqrt(np.einsum("i...,i...->...", out, out))
    np.divide(out, length, out=out, where=length > 0)
    return out


def _block_angles(arr, sp, method, eps, z0, z1, y0, y1):
    """For one block: the dot products (3, nz, ny, x) of unit gradients at x +- e_i (one
    voxel) for the three axes, and where all six are defined. The data block is padded by
    two voxels (edge) so its gradient has the one-voxel ring the neighbours need."""
    scale = (1.0 / sp).astype(np.float32)[:, None, None, None]
    g = _gradient_padded(_padded(arr, z0, z1, y0, y1, 2), method)     # one-voxel ring left
    g *= scale
    n, ok = _normalize(g, eps)
    dots = np.empty((3, z1 - z0, y1 - y0, arr.shape[2]), np.float32)
    valid = np.ones(dots.shape[1:], bool)
    core = (slice(1, -1),) * 3
    tmp = np.empty(dots.shape[1:], np.float32)
    for axis in range(3):
        lo_, hi_ = list(core), list(core)
        lo_[axis], hi_[axis] = slice(0, -2), slice(2, None)
        lo_, hi_ = tuple(lo_), tuple(hi_)
        d = dots[axis]
        np.multiply(n[(0, *lo_)], n[(0, *hi_)], out=d)
        for c in (1, 2):
            np.multiply(n[(c, *lo_)], n[(c, *hi_)], out=tmp)
            d += tmp
        valid &= ok[lo_]
        valid &= ok[hi_]
    np.clip(dots, -1.0, 1.0, out=dots)
    return dots, valid


def _each_block(vol, spacing, method, work):
    """Run ``work(block slices, dots, valid)`` for every block, on every core (NumPy
    releases the GIL in its loops; blocks write disjoint parts of the output)."""
    arr, sp = _as_array(vol, spacing)
    if method not in GRADIENT_METHODS:
        raise ParameterError(f"unknown gradient method '{method}'; choose {' or '.join(GRADIENT_METHODS)}")
    eps = _direction_eps(arr, sp)

    def one(b):
        z0, z1, y0, y1 = b
        dots, valid = _block_angles(arr, sp, method, eps, z0, z1, y0, y1)
        work((slice(z0, z1), slice(y0, y1)), dots, valid)
    on_every_core(one, _halo_blocks(arr.shape))


def flatness(vol, spacing=None, method: str = "central") -> np.ndarray:
    """Eq. 3.7 exactly as printed: || (n(x+d)·n(x-d), ...) || over the three axes, with
    unit gradients n and d one voxel. It is sqrt(3) on flat iso-surfaces and smaller where
    they bend (0 where the field has no gradient), so it measures flatness, not curvature."""
    arr, _ = _as_array(vol, spacing)
    out = np.zeros(arr.shape, np.float32)

    def work(block, dots, valid):
        out[block] = np.sqrt(np.einsum("i...,i...->...", dots, dots)) * valid
    _each_block(vol, spacing, method, work)
    return out


def curvature(vol, spacing=None, method: str = "central", units: str = "mm") -> np.ndarray:
    """Local curvature kappa from neighbour-gradient angles (after Eq. 3.7): with
    theta_i = arccos(n(x + d_i e_i) · n(x - d_i e_i)),
        kappa = sqrt(sum_i (theta_i / (2 d_i))^2) / sqrt(2),
    which for equal d is ||theta|| / (2 sqrt(2) d), to first order 1/r on a sphere of radius
    r in any orientation and 0 on a plane. d_i is one voxel (in mm for 'mm' units, so kappa
    is in 1/mm; in 1/voxel otherwise). 0 where a neighbour has no gradient direction.
    Blocks run on every core.

    What to expect: the field should be smooth (anti-aliased or CT-like). On a binary ball,
    central differences give normals that agree between neighbours almost everywhere on the
    shell, so kappa is 0 in nearly the whole shell; and a smooth oblique edge has a small
    method curvature (about 0.054 per voxel for a tanh edge of width 1). kappa is
    view-independent (it does not look at the camera), so outlines (Eq. 3.12) on a cylinder
    seen side-on are T / sqrt(2) wide rather than T: thesis 3.2.1 uses this same k. (The
    thesis's text cites Eq. 3.6 for the curvature where its numbering gives 3.7.)"""
    arr, sp = _as_array(vol, spacing)
    d = (sp if units == "mm" else np.ones(3)).astype(np.float32)
    weight = (1.0 / (8.0 * d * d)).astype(np.float32)   # (theta / 2d)^2 / 2
    out = np.zeros(arr.shape, np.float32)

    def work(block, dots, valid):
        theta = np.arccos(dots, out=dots)
        theta *= theta
        k2 = theta[0] * weight[0]
        k2 += theta[1] * weight[1]
        k2 += theta[2] * weight[2]
        np.sqrt(k2, out=k2)
        k2 *= valid
        out[block] = k2
    _each_block(vol, spacing, method, work)
    return out


def _shift2d(a: np.ndarray, dy: float, dx: float) -> np.ndarray:
    """``a`` sampled at (y - dy, x - dx) with bilinear weights; zero beyond the edges.
    The offset is the same for every pixel, so this is four shifted copies, no gathers."""
    iy, ix = int(np.floor(dy)), int(np.floor(dx))
    fy, fx = dy - iy, dx - ix
    out = np.zeros_like(a)
    for oy, wy in ((iy, 1 - fy), (iy + 1, fy)):
        for ox, wx in ((ix, 1 - fx), (ix + 1, fx)):
            w = wy * wx
            if w == 0:
                continue
            ny, nx = a.shape
            ys, yd = (slice(0, ny - oy), slice(oy, ny)) if oy >= 0 else (slice(-oy, ny), slice(0, ny + oy))
            xs, xd = (slice(0, nx - ox), slice(ox, nx)) if ox >= 0 else (slice(-ox, nx), slice(0, nx + ox))
            if (ys.stop or 0) - (ys.start or 0) > 0 and (xs.stop or 0) - (xs.start or 0) > 0:
                out[yd, xd] += np.float32(w) * a[ys, xs]
    return out


def _extinction_lookup(data, opacity, extinction):
    """sigma(value) as a function of a slab: an exact table for integer data of modest
    range (every possible value evaluated once), else the function itself."""
    if data.dtype.kind in "iu":
        lo, hi = int(data.min()), int(data.max())
        if hi - lo < 1 << 20:
            table = extinction(opacity(np.arange(lo, hi + 1, dtype=np.float64)))
            return lambda slab: table[slab.astype(np.int64) - lo]
    return lambda slab: extinction(opacity(slab))


def visibility(volume: Volume, opacity, view_direction) -> np.ndarray:
    """Visibility Vis_v = a_v (1 - A_v) of every voxel (thesis 3.1.6), float32 (z, y, x).

    ``opacity`` maps data values to opacity per mm (a transfer function's opacity, as in
    core.transfer); ``view_direction`` is the world direction the camera looks along.
    Orthographic approximation: rays are parallel to the view direction (exact for an
    orthographic camera, close for a distant perspective one).

    Rays are swept slice by slice along the array axis most aligned with the view: each
    voxel's ray comes from the previous slice at a fixed lateral offset, so the optical
    depth there is the previous slice's, bilinearly shifted (four shifted copies). With the
    path length L between slices and extinction sigma = -ln(1 - opacity):
        a_v = 1 - exp(-sigma_v L),   A_v = 1 - exp(-depth in front of v).
    Rays entering through the side faces start with zero depth. Memory: the output and
    two slices."""
    data = volume.frame(0)
    d = np.asarray(view_direction, float)
    if not np.all(np.isfinite(d)) or np.linalg.norm(d) == 0:
        raise ParameterError("the view direction must be a non-zero vector")
    d = d / np.linalg.norm(d)
    m = volume.direction * np.asarray(volume.spacing)[None, :]    # index (z, y, x) -> world mm
    e = np.linalg.solve(m, d)                                     # index units per mm of ray
    k = int(np.argmax(np.abs(e)))
    step_mm = 1.0 / abs(e[k])                                     # ray length per slice
    lateral = [j for j in range(3) if j != k]
    offsets = [e[j] / abs(e[k]) for j in lateral]                 # index shift per slice
    moved = np.moveaxis(data, k, 0)
    sigma_of = _extinction_lookup(data, opacity, extinction)
    result = np.empty(data.shape, np.float32)
    out = np.moveaxis(result, k, 0)                               # a view: writes land in result
    order = range(moved.shape[0]) if e[k] > 0 else range(moved.shape[0] - 1, -1, -1)
    depth = None                                                  # through the previous slice
    for s in order:
        sigma = sigma_of(moved[s]) * np.float32(step_mm)
        front = np.zeros_like(sigma) if depth is None else _shift2d(depth, *offsets)
        out[s] = (1.0 - np.exp(-sigma)) * np.exp(-front)
        depth = front + sigma
    return result
