"""Distance volumes (thesis 3.1.5): distances in mm from every voxel centre to a focal
point, a plane, an iso-surface of the data and a triangle mesh, float32 on the study's grid.

Point and plane distances are affine in the voxel index and computed in slabs; iso-surface
and mesh distances use the exact Euclidean distance transform of core/edt.py over the voxel
grid, the mesh one carrying each voxel's nearest exact surface point along (a feature
transform) so that it is exact near the surface and accurate far away.
"""
from __future__ import annotations

import numpy as np

from .edt import squared_edt
from .errors import ParameterError
from .fields import _rows
from .lazy import lazy_module
from .parallel import on_every_core
from .volume import Volume

trimesh = lazy_module("trimesh")


def _world_slab(volume: Volume, z0, z1):
    """World LPS mm coordinates (3, n, y, x) of voxel centres in slab z0:z1."""
    m = volume.index_to_world()
    z = np.arange(z0, z1, dtype=np.float64)[:, None, None]
    y = np.arange(volume.shape[1], dtype=np.float64)[None, :, None]
    x = np.arange(volume.shape[2], dtype=np.float64)[None, None, :]
    return np.stack([m[r, 0] * z + m[r, 1] * y + m[r, 2] * x + m[r, 3] for r in range(3)])


def _affine_slab(volume: Volume, z0, z1, row, offset, out, m=None):
    """out = world coordinate ``row`` of the voxel centres in slab z0:z1, minus ``offset``,
    as a sum of three broadcast 1D terms (float32, no coordinate grids). ``m``: another
    index -> coordinates 4x4 instead of the study's index -> world."""
    m = volume.index_to_world() if m is None else m
    z = (np.arange(z0, z1) * m[row, 0] + (m[row, 3] - offset)).astype(np.float32)[:, None, None]
    y = (np.arange(volume.shape[1]) * m[row, 1]).astype(np.float32)[None, :, None]
    x = (np.arange(volume.shape[2]) * m[row, 2]).astype(np.float32)[None, None, :]
    np.add(z, y, out=out)
    out += x
    return out


def distance_to_point(volume: Volume, point_mm) -> np.ndarray:
    """Euclidean distance (mm) of every voxel centre to a world point (focal point, 3.1.5)."""
    p = np.asarray(point_mm, float).reshape(3)
    if not np.all(np.isfinite(p)):
        raise ParameterError("the focal point must be three finite numbers (mm)")
    out = np.empty(volume.shape, np.float32)
    rows = _rows(volume.shape, copies=2)
    for z0 in range(0, volume.shape[0], rows):
        z1 = min(volume.shape[0], z0 + rows)
        acc = out[z0:z1]
        tmp = np.empty_like(acc)
        _affine_slab(volume, z0, z1, 0, p[0], acc)
        acc *= acc
        for r in (1, 2):
            _affine_slab(volume, z0, z1, r, p[r], tmp)
            tmp *= tmp
            acc += tmp
        np.sqrt(acc, out=acc)
    return out


LIVE_DISTANCES = ("point", "plane", "box")     # what a live distance measures in an Empty's frame


def distance_in_frame(volume: Volume, to_frame, kind: str = "point", scale: float = 1.0) -> np.ndarray:
    """Distance (mm) measured in another frame, such as an Empty's: each voxel centre's
    world position x (mm) becomes p = ``to_frame`` (x, 1); 'point' gives |p| / ``scale``,
    'plane' p_z / ``scale`` (signed, positive along the frame's +z), 'box' the largest of
    |p_x|, |p_y|, |p_z| over ``scale`` (the Chebyshev distance: its level sets are cubes in
    the frame, boxes once the frame is scaled).

    With ``to_frame`` = E^-1 W (E the Empty's world matrix, W the study object's) and
    ``scale`` the study's world units per mm, this is the live distance Cycles and EEVEE
    compute in the shader (shaders/tree_material.py): the Empty's whole transform counts,
    its scale included (an Empty scaled by 2 measures half the distance)."""
    m = np.asarray(to_frame, float)
    if m.shape != (4, 4) or not np.all(np.isfinite(m)):
        raise ParameterError("the frame of a live distance must be a finite 4x4 matrix")
    if kind not in LIVE_DISTANCES:
        raise ParameterError(f"unknown live distance '{kind}'; use {', '.join(LIVE_DISTANCES)}")
    if not (np.isfinite(scale) and scale > 0):
        raise ParameterError("the study's scale must be a positive number")
    full = m @ volume.index_to_world()
    out = np.empty(volume.shape, np.float32)
    rows = _rows(volume.shape, copies=2)
    for z0 in range(0, volume.shape[0], rows):
        z1 = min(volume.shape[0], z0 + rows)
        acc = out[z0:z1]
        if kind == "plane":
            _affine_slab(volume, z0, z1, 2, 0.0, acc, full)
        elif kind == "box":
            tmp = np.empty_like(acc)
            _affine_slab(volume, z0, z1, 0, 0.0, acc, full)
            np.abs(acc, out=acc)
            for r in (1, 2):
                _affine_slab(volume, z0, z1, r, 0.0, tmp, full)
                np.abs(tmp, out=tmp)
                np.maximum(acc, tmp, out=acc)
        else:
            tmp = np.empty_like(acc)
            _affine_slab(volume, z0, z1, 0, 0.0, acc, full)
            acc *= acc
            for r in (1, 2):
                _affine_slab(volume, z0, z1, r, 0.0, tmp, full)
                tmp *= tmp
                acc += tmp
            np.sqrt(acc, out=acc)
        acc *= np.float32(1.0 / scale)
    return out


def distance_to_plane(volume: Volume, point_mm, normal) -> np.ndarray:
    """Signed distance (mm) of every voxel centre to the plane through ``point_mm`` with
    ``normal`` (positive on the side the normal points to)."""
    n = np.asarray(normal, float)
    if not np.all(np.isfinite(n)) or np.linalg.norm(n) == 0:
        raise ParameterError("the plane normal must be a non-zero vector")
    n = (n / np.linalg.norm(n)).reshape(3, 1, 1, 1)
    p = np.asarray(point_mm, float).reshape(3, 1, 1, 1)
    out = np.empty(volume.shape, np.float32)
    rows = _rows(volume.shape, copies=12)
    for z0 in range(0, volume.shape[0], rows):
        z1 = min(volume.shape[0], z0 + rows)
        out[z0:z1] = np.einsum("i...,i...->...", _world_slab(volume, z0, z1) - p, n)
    return out


def distance_to_isosurface(volume: Volume, iso: float, line_pass=None) -> np.ndarray:
    """Signed distance (mm, float32) to the iso-surface ``value == iso``: positive outside
    (below iso), negative inside.

    The surface is placed to sub-voxel precision from the data, so the result does not
    depend on where the grid's voxel centres fall (on anisotropic grids in particular). On
    every voxel edge whose ends lie on either side of iso, the crossing is where the linear
    interpolation of the two values meets iso. Each voxel with such an edge carries a small
    disc of the surface: through its nearest crossing, perpendicular to the data's gradient
    (central differences), about as wide as the voxel's cell seen along that normal. Every
    voxel's distance is to the disc of its nearest such voxel or of its six neighbours'
    (a feature transform, as distance_to_mesh). Where the data is a step rather than a
    resolved edge (a binary mask: the gradient says the crossing is twice as far as the
    interpolation does), the disc shrinks to its point, halfway between the two centres,
    as the data allows no better.

    Accuracy (tests/core/test_fields.py, spheres on grids of spacing 1 to 2 mm): on smooth
    data, within a few tenths of a voxel everywhere and about a tenth along the grid axes;
    on binary masks, within half a voxel of the shape they sample, in mean a sixth."""
    data = volume.data if not volume.is_time_series else volume.data[0]
    inside = data >= iso
    if inside.all() or not inside.any():
        raise ParameterError(f"iso value {iso} does not cross the data "
                             f"(range {volume.value_range()}); choose a value inside it")
    point_idx, points, normals, radii = _isosurface_discs(volume, data, inside, float(iso))
    out = _distance_to_surface_points(volume, point_idx, points, line_pass, normals, radii)
    np.negative(out, out=out, where=inside)
    return out


def _isosurface_discs(volume: Volume, data: np.ndarray, inside: np.ndarray, iso: float):
    """The voxels with a 6-neighbour on the other side of the iso-surface (sorted flat
    indices) and, for each, a disc of the surface near it: its centre (world mm, (n, 3)),
    unit normal (world, (n, 3); zero where the gradient is unusable) and radius (mm, (n,)).
    See distance_to_isosurface."""
    sp = np.asarray(volume.spacing, float)
    keys, reach = [], []                    # flat index * 3 + axis; signed mm along the axis
    for axis in range(3):
        lo = [slice(None)] * 3
        hi = [slice(None)] * 3
        lo[axis], hi[axis] = slice(None, -1), slice(1, None)
        a = np.nonzero(inside[tuple(lo)] != inside[tuple(hi)])  # lower ends of the crossed edges
        b = list(a)
        b[axis] = a[axis] + 1
        va = data[a].astype(np.float64)
        vb = data[tuple(b)].astype(np.float64)
        with np.errstate(invalid="ignore", divide="ignore"):
            t = np.clip((iso - va) / (vb - va), 0.0, 1.0)
        t[~np.isfinite(t)] = 0.5            # a NaN value at one end: halfway
        for ends, signed in ((a, t * sp[axis]), (tuple(b), (t - 1.0) * sp[axis])):
            keys.append(np.ravel_multi_index(ends, volume.shape).astype(np.int64) * 3 + axis)
            reach.append(signed)
    keys = np.concatenate(keys)
    reach = np.concatenate(reach)
    point_idx, rank = np.unique(keys // 3, return_inverse=True)
    # per voxel, its nearest crossing over all axes (a thin sheet has one on each side)
    order = np.lexsort((np.abs(reach), rank))
    first = order[np.r_[True, rank[order][1:] != rank[order][:-1]]]
    n = len(point_idx)
    axis = np.empty(n, np.int64)
    axis[rank[first]] = keys[first] % 3
    along = np.empty(n, np.float32)               # signed mm from the centre, along ``axis``
    along[rank[first]] = reach[first]
    del keys, reach, rank, order, first
    # (per-voxel arrays in float32 and built in place: on the CT head's bone, 387k voxels
    # carry a disc and float64 temporaries had peaked at 5 float32 copies of the study)
    coords = np.unravel_index(point_idx, volume.shape)
    normal = np.empty((n, 3), np.float32)       # the gradient first, normalised below
    for i in range(3):
        up, down = list(coords), list(coords)
        up[i] = np.minimum(coords[i] + 1, volume.shape[i] - 1)
        down[i] = np.maximum(coords[i] - 1, 0)
        normal[:, i] = (data[tuple(up)].astype(np.float32) - data[tuple(down)]) / ((up[i] - down[i]) * sp[i])
    length = np.sqrt((normal ** 2).sum(axis=1))
    usable = np.isfinite(length) & (length > 0)
    rows = np.arange(n)
    with np.errstate(invalid="ignore", divide="ignore"):
        # resolved edge or step: the gradient's own estimate of the crossing, (iso - v) / g,
        # against the interpolated one: 1 for linear data, 2 for a step across one edge
        ratio = (iso - data[coords].astype(np.float32)) / normal[rows, axis] / along
    ratio[np.abs(along) < 1e-6 * sp.min()] = 1.0            # the voxel is on the surface
    resolved = np.where(np.isfinite(ratio) & (ratio > 0), np.clip(2.0 - ratio, 0.0, 1.0), 0.0)
    del ratio
    normal /= np.where(usable, length, 1.0)[:, None]
    normal[~usable] = 0.0
    # the plane through the crossing, perpendicular to the gradient: the foot of the
    # perpendicular from the centre; without a usable gradient (a NaN neighbour, a
    # one-voxel sheet) the crossing itself
    foot = normal * (along * normal[rows, axis])[:, None]
    foot[~usable] = 0.0
    foot[rows[~usable], axis[~usable]] = along[~usable]
    # half the diagonal of the voxel's cell as seen along the normal: the discs of
    # neighbouring voxels then cover the surface between them
    radius = 0.5 * np.sqrt(((sp.astype(np.float32) ** 2) * (1.0 - normal ** 2)).sum(axis=1)) * resolved * usable
    m = volume.index_to_world()
    foot /= sp.astype(np.float32)
    for i in range(3):
        foot[:, i] += coords[i]                                 # index coordinates of the foot
    rotation = m[:3, :3] / sp                                  # index axes -> world directions
    return (point_idx, (foot @ m[:3, :3].T + m[:3, 3]).astype(np.float32),
            (normal @ rotation.T).astype(np.float32), radius.astype(np.float32))


def _distance_to_surface_points(volume: Volume, point_idx: np.ndarray, points: np.ndarray,
                                line_pass=None, normals=None, radii=None) -> np.ndarray:
    """Unsigned distance (mm, float32) from every voxel centre to a surface sampled at
    ``points`` (world mm, one per voxel of ``point_idx``, sorted flat indices), or, with
    ``normals`` and ``radii``, by discs around them: to the sample of its nearest such voxel
    (the feature transform) or of one of its six neighbours' nearest, whichever is nearer
    (that catches most cases where the grid's nearest sample voxel is not the one whose
    sample is nearest)."""
    sp = np.asarray(volume.spacing, float)
    feature = np.zeros(volume.shape, bool)
    feature.reshape(-1)[point_idx] = True
    # the nearest sample voxel as its rank in point_idx (sorted flat indices = the
    # feature's C order), so its sample is points[rank]
    out, nearest = squared_edt(feature, sp, return_nearest="rank", line_pass=line_pass)
    del feature
    cp = [np.ascontiguousarray(points[:, i], np.float32) for i in range(3)]   # apart per axis
    nv = None if normals is None else [np.ascontiguousarray(normals[:, i], np.float32) for i in range(3)]
    rho = None if radii is None else np.asarray(radii, np.float32)
    nz = volume.shape[0]
    rows = _rows(volume.shape, copies=64, min_rows=1)     # ~80 bytes of temporaries per voxel

    def squared(world, k):
        """Squared distance from the points ``world`` (3 arrays) to the samples ``k``."""
        offset = [w - c[k] for w, c in zip(world, cp)]
        d2 = offset[0] ** 2 + offset[1] ** 2 + offset[2] ** 2
        if nv is None:
            return d2
        h = offset[0] * nv[0][k] + offset[1] * nv[1][k] + offset[2] * nv[2][k]
        h *= h                                                   # across the disc, squared
        beside = np.sqrt(np.maximum(d2 - h, 0.0)) - rho[k]       # beyond its rim, along it
        np.maximum(beside, 0.0, out=beside)
        return h + beside * beside

    def slab(z0):
        z1 = min(nz, z0 + rows)
        own = nearest[z0:z1]
        world = np.empty((3,) + own.shape, np.float32)               # voxel centres, mm
        for r in range(3):
            _affine_slab(volume, z0, z1, r, 0.0, world[r])
        best = squared(world, own)                                     # squared, until the end
        flat_best = best.reshape(-1)
        flat_world = world.reshape(3, -1)
        for axis in (0, 1, 2):
            for step in (-1, 1):
                nb = _shifted(nearest, z0, z1, axis, step)
                diff = np.flatnonzero(nb != own)     # only where a neighbour's differs
                if not diff.size:
                    continue
                d2 = squared([w[diff] for w in flat_world], nb.reshape(-1)[diff])
                flat_best[diff] = np.minimum(flat_best[diff], d2)
        np.sqrt(best, out=out[z0:z1])
    on_every_core(slab, range(0, nz, rows))
    return out


MESH_BAND_VOXELS = 1.5
TRIANGLE_CHUNK_PAIRS = 1 << 18   # (triangle, voxel) pairs at a time: ~50 MB of temporaries


def _mesh_arrays(vertices, faces):
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces)
    if v.ndim != 2 or v.shape[1] != 3 or len(v) < 3:
        raise ParameterError(f"mesh vertices must be an (n, 3) array of points in mm, got shape {v.shape}")
    if not np.all(np.isfinite(v)):
        raise ParameterError("mesh vertices contain NaN or infinite coordinates")
    if f.ndim != 2 or f.shape[1] != 3 or len(f) == 0 or f.dtype.kind not in "iu":
        raise ParameterError(f"mesh faces must be an (m, 3) integer array of triangles, got shape {f.shape}")
    if f.min() < 0 or f.max() >= len(v):
        raise ParameterError(f"mesh faces index vertices 0..{f.max()}, but there are only {len(v)}")
    return v, f.astype(np.int64)


def _box_voxels(lo: np.ndarray, size: np.ndarray, pairs: int = TRIANGLE_CHUNK_PAIRS):
    """For triangles with integer index boxes (corner ``lo``, extent ``size``, (m, k)):
    chunks of about ``pairs`` (triangle, voxel) pairs, as (triangle of each pair, [index
    arrays of the voxel, one per axis])."""
    count = size.prod(axis=1)
    order = np.flatnonzero(count)
    start = 0
    while start < len(order):
        csum = np.cumsum(count[order[start:]])
        stop = start + max(1, int(np.searchsorted(csum, pairs)))
        ids = order[start:stop]
        start = stop
        n = count[ids]
        tri = np.repeat(ids, n)
        rank = np.arange(int(n.sum())) - np.repeat(np.cumsum(n) - n, n)   # rank inside its box
        coords = []
        for axis in range(size.shape[1] - 1, -1, -1):                    # last axis fastest
            coords.append(lo[tri, axis] + rank % size[tri, axis])
            rank = rank // size[tri, axis]
        yield tri, coords[::-1]


def _band_closest_points(volume: Volume, tris: np.ndarray, band_mm: float):
    """For every voxel within ``band_mm`` of the triangles (world mm, (m, 3, 3)): its flat
    index and its exact closest point on the surface, found from each triangle's bounding
    box in index space (the triangles are small, see distance_to_mesh)."""
    w2i = np.linalg.inv(volume.index_to_world())
    shape = np.array(volume.shape)
    pad = band_mm / np.asarray(volume.spacing, float)              # band in voxels per axis
    tri_idx = tris @ w2i[:3, :3].T + w2i[:3, 3]                    # (m, 3, 3) index coordinates
    lo = np.clip(np.ceil(tri_idx.min(axis=1) - pad), 0, shape - 1).astype(np.int64)
    hi = np.clip(np.floor(tri_idx.max(axis=1) + pad), -1, shape - 1).astype(np.int64)
    size = np.maximum(hi - lo + 1, 0)
    m2w = volume.index_to_world()
    best = (np.zeros(0, np.int64), np.zeros(0), np.zeros((0, 3)))
    pending, pending_n = [], 0

    def merge(best, pending):
        """Per voxel, keep the nearest triangle's point (one sort over all candidates)."""
        idx = np.concatenate([best[0]] + [p[0] for p in pending])
        d2 = np.concatenate([best[1]] + [p[1] for p in pending])
        cp = np.concatenate([best[2]] + [p[2] for p in pending])
        order = np.lexsort((d2, idx))
        idx, d2, cp = idx[order], d2[order], cp[order]
        first = np.ones(len(idx), bool)
        first[1:] = idx[1:] != idx[:-1]
        return idx[first], d2[first], cp[first]

    # closest_point's temporaries are ~500 bytes per pair: chunks stay under 1/32 of a copy
    pairs = int(min(TRIANGLE_CHUNK_PAIRS, max(1 << 12, int(np.prod(volume.shape)) // 512)))
    normals = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-300)
    for tri_of, (iz, iy, ix) in _box_voxels(lo, size, pairs):
        pts = np.stack([iz, iy, ix, np.ones_like(iz)], axis=1).astype(np.float64) @ m2w[:3].T
        # a voxel farther than the band from a triangle's plane is farther from the triangle:
        # skip the exact closest point for it (most of each triangle's box)
        near_plane = np.abs(np.einsum("ij,ij->i", pts - tris[tri_of, 0], normals[tri_of])) <= band_mm
        tri_of, pts = tri_of[near_plane], pts[near_plane]
        iz, iy, ix = iz[near_plane], iy[near_plane], ix[near_plane]
        if not len(pts):
            continue
        cp = trimesh.triangles.closest_point(tris[tri_of], pts)
        d2 = ((pts - cp) ** 2).sum(axis=1)
        keep = d2 <= band_mm * band_mm
        pending.append((((iz * shape[1] + iy) * shape[2] + ix)[keep], d2[keep], cp[keep]))
        pending_n += int(keep.sum())
        # merge now and then: the candidates stay within a few times the band's size, and
        # the sorting is amortised over many chunks
        if pending_n > max(2 * len(best[0]), pairs):
            best, pending, pending_n = merge(best, pending), [], 0
    if pending:
        best = merge(best, pending)
    return best[0], best[2]


def _shifted(a: np.ndarray, z0: int, z1: int, axis: int, step: int) -> np.ndarray:
    """a[z0:z1] with every voxel replaced by its neighbour ``step`` along ``axis`` (the
    voxel itself on the grid's border)."""
    if axis == 0:
        idx = np.clip(np.arange(z0, z1) + step, 0, a.shape[0] - 1)
        return a[idx]
    block = a[z0:z1]
    out = np.empty_like(block)
    src = [slice(None)] * 3
    dst = [slice(None)] * 3
    if step > 0:
        src[axis], dst[axis] = slice(1, None), slice(None, -1)
        edge = -1
    else:
        src[axis], dst[axis] = slice(None, -1), slice(1, None)
        edge = 0
    out[tuple(dst)] = block[tuple(src)]
    e = [slice(None)] * 3
    e[axis] = edge
    out[tuple(e)] = block[tuple(e)]
    return out


def _inside_by_parity(volume: Volume, tris: np.ndarray) -> np.ndarray:
    """Voxel centres inside a closed mesh: along every x line of the grid, the number of
    surface crossings before a voxel is odd. Each triangle is projected onto the (z, y)
    index plane; the lines through its projection get the crossing's x. Line positions
    are offset by a tiny irrational amount so no line passes exactly through an edge or a
    vertex (which would count one crossing twice)."""
    w2i = np.linalg.inv(volume.index_to_world())
    t = tris @ w2i[:3, :3].T + w2i[:3, 3]
    nz, ny, nx = volume.shape
    eps_z, eps_y = 1e-6 * np.sqrt(2.0), 1e-6 * np.sqrt(3.0)
    a, b, c = t[:, 0], t[:, 1], t[:, 2]
    # 2D edge functions in (z, y); area2 = 0 means the triangle is parallel to x: no crossing
    area2 = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    ok = np.abs(area2) > 1e-12
    t, a, b, c, area2 = t[ok], a[ok], b[ok], c[ok], area2[ok]
    lo = np.clip(np.ceil(t[:, :, :2].min(axis=1) - (eps_z, eps_y)), 0, (nz - 1, ny - 1)).astype(np.int64)
    hi = np.clip(np.floor(t[:, :, :2].max(axis=1) - (eps_z, eps_y)), -1, (nz - 1, ny - 1)).astype(np.int64)
    size = np.maximum(hi - lo + 1, 0)
    toggles = np.zeros(volume.shape, np.uint8)
    flat = toggles.reshape(-1)
    # chunks of (triangle, line) pairs scaled to the volume: ~80 bytes of temporaries each
    pairs = int(min(TRIANGLE_CHUNK_PAIRS, max(1 << 12, int(np.prod(volume.shape)) // 128)))
    for tri, (qz, qy) in _box_voxels(lo, size, pairs):
        pz, py = qz + eps_z, qy + eps_y
        # barycentric weights of the line's (z, y) in the projected triangle
        w_b = ((pz - a[tri, 0]) * (c[tri, 1] - a[tri, 1]) - (py - a[tri, 1]) * (c[tri, 0] - a[tri, 0])) / area2[tri]
        w_c = ((b[tri, 0] - a[tri, 0]) * (py - a[tri, 1]) - (b[tri, 1] - a[tri, 1]) * (pz - a[tri, 0])) / area2[tri]
        hit = (w_b >= 0) & (w_c >= 0) & (w_b + w_c <= 1)
        x = (1 - w_b - w_c) * a[tri, 2] + w_b * b[tri, 2] + w_c * c[tri, 2]
        hit &= x < nx - 1                     # crossings beyond the last voxel change nothing
        first_after = np.clip(np.floor(x[hit]).astype(np.int64) + 1, 0, nx - 1)
        np.add.at(flat, (qz[hit] * ny + qy[hit]) * nx + first_after, 1)
    np.bitwise_and(toggles, 1, out=toggles)
    np.bitwise_xor.accumulate(toggles, axis=2, out=toggles)
    return toggles.view(bool)


def distance_to_mesh(volume: Volume, vertices_mm, faces, signed: bool | None = True,
                     line_pass=None) -> np.ndarray:
    """Distance (mm, float32) from every voxel centre to a triangle mesh given in world mm
    (the study's LPS frame): negative inside when ``signed`` (the mesh must then be
    closed), unsigned when False, and signed exactly when the mesh is closed for None.
    Only the part of the surface within the grid (and a voxel and a half around it) is
    seen: where the mesh leaves the grid, distances near the grid's border measure to the
    surface inside it.

    Near the surface (within MESH_BAND_VOXELS voxels) the distance is exact: each voxel's
    closest point over the triangles whose boxes reach it. Farther away, a feature
    transform (squared_edt with return_nearest) finds the nearest of those band voxels,
    and the distance is to that voxel's closest surface point: exact for convex shapes,
    and in general off by far less than a voxel. Large triangles are first split (trimesh)
    to edges of at most eight voxels: their bounding boxes stay small, and the band's
    closest points are computed about four times per band voxel (measured fastest: edges of
    two voxels meant 20 triangle-voxel pairs per band voxel and a band four times slower)."""
    v, f = _mesh_arrays(vertices_mm, faces)
    mesh = trimesh.Trimesh(v, f, process=False)
    if signed is None:
        signed = mesh.is_watertight
    if signed and not mesh.is_watertight:
        raise ParameterError("the mesh is not closed (it has holes or open edges), so it has no "
                             "inside: close it, or ask for the unsigned distance (signed=False)")
    sp = np.asarray(volume.spacing, float)
    v2, f2 = trimesh.remesh.subdivide_to_size(v, f, max_edge=8.0 * float(sp.min()), max_iter=12)
    tris = v2[f2]
    band = MESH_BAND_VOXELS * float(sp.max())
    band_idx, band_cp = _band_closest_points(volume, tris, band)
    if band_idx.size == 0:
        raise ParameterError("the mesh does not come within a voxel of the study's grid: "
                             "check that it is placed in the study's space")
    # the sign first, while little else is allocated (afterwards the allocator's free lists
    # are fragmented by the transform's chunks and the peak grew by a copy)
    inside = _inside_by_parity(volume, tris) if signed else None
    out = _distance_to_surface_points(volume, band_idx, band_cp, line_pass)
    if signed:
        np.negative(out, out=out, where=inside)
    return out
