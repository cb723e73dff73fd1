"""Exact Euclidean distance transform of a binary feature volume (squared distances in mm^2
between voxel centres), optionally with the feature transform (the nearest feature voxel),
separable over the three axes (Felzenszwalb & Huttenlocher 2012).

The x pass is a running nearest index along each line. The y and z passes are the 1D
transform d(q) = min_p (q - p)^2 + g(p): the lower envelope of parabolas, built with a stack
per line. NumPy cannot loop over one line quickly, so thousands of lines run side by side
("lanes"), one position q at a time, in a position-major (n, L) chunk cut straight out of
the volume (no transposes: a row is one position of every lane). What keeps that fast:

- the stack is stored as links between positions: when parabola q is pushed, row q records
  the parabola then below it (its position, g and left boundary), so every push writes one
  whole row, and a pop is one 16-byte gather (the record read as a complex128);
- positions with no feature (g = BIG) are never pushed (they cannot be on the envelope);
- the envelope is read from the top of every stack down, q from n - 1 to 0, so no second
  index structure is needed;
- lanes whose g is all 0 (every voxel a feature) or all BIG (no feature yet) are their own
  answer and skip the envelope.

Measured (bench/bench_fields.py): about 25 ns per voxel per pass on one core, 3-4x faster
than the earlier (L, n) layout with a second index pass, and 5.7x faster than SciPy's
compiled distance_transform_edt on the 512^3 phantom (timed once by hand; SciPy is not a
dependency).
"""
from __future__ import annotations

import threading

import numpy as np

from .parallel import on_every_core

BIG = np.float32(1e30)                 # "no feature": larger than any squared distance
CHUNK_ELEMENTS = 1 << 22               # voxels per chunk of lanes (8k lanes of 512)
MIN_CHUNK_ELEMENTS = 1 << 15


def _chunk_elements(shape) -> int:
    """Elements per chunk: at most CHUNK_ELEMENTS and no more than 1/16 of the volume, so
    the chunks in flight (one per core, about 6 floats per voxel with the stack records, 8
    with the feature transform) stay under a float32 copy of the volume."""
    return int(min(CHUNK_ELEMENTS, max(MIN_CHUNK_ELEMENTS, int(np.prod(shape)) // 16)))


def envelope_pass(G: np.ndarray, labels: np.ndarray | None = None, records: np.ndarray | None = None):
    """The exact 1D transform of every lane of ``G`` (n positions x L lanes, float32, BIG
    where there is no feature), in place: G[q, l] becomes min_p (q - p)^2 + G[p, l]; returns
    G, and with ``labels`` (n, L) also a new array of labels[argmin p, l]. ``records`` is an optional flat float32
    scratch array of at least 4 n L elements to reuse between calls."""
    n, L = G.shape
    if records is None or records.size < 4 * n * L:
        records = np.empty(4 * n * L, np.float32)
    R = records[:4 * n * L].reshape(n, L, 4)
    Rc = R.view(np.complex128).reshape(-1)          # one record = one 16-byte element
    T = np.zeros((L, 4), np.float32)                # each stack's top: position, g, left boundary
    Tc = T.view(np.complex128).reshape(-1)
    tv, tf, tz = T[:, 0], T[:, 1], T[:, 2]
    tf[:] = G[0]
    tz[:] = -np.inf
    s = np.empty(L, np.float32)
    t = np.empty(L, np.float32)
    pend = np.empty(L, bool)
    fin = np.empty(L, bool)
    half, two = np.float32(0.5), np.float32(2.0)
    for q in range(1, n):
        gq, fq = G[q], np.float32(q)
        np.less(gq, BIG, out=fin)
        # s: where parabola q meets the top one; written (g_q - g_v) / 2(q - v) + (q + v) / 2
        # so that float32 keeps it exact for integer inputs
        np.subtract(fq, tv, out=t)
        t *= two
        np.subtract(gq, tf, out=s)
        s /= t
        np.add(tv, fq, out=t)
        t *= half
        s += t
        np.less_equal(s, tz, out=pend)
        pend &= fin
        if pend.any():                              # pop the tops that q hides, lane by lane
            idx = np.flatnonzero(pend)
            gi = gq[idx]
            while idx.size:
                rc = Rc[T[idx, 0].astype(np.intp) * L + idx]
                Tc[idx] = rc
                rec = rc.view(np.float32).reshape(-1, 4)
                v = rec[:, 0]
                si = (gi - rec[:, 1]) / (two * (fq - v)) + (v + fq) * half
                s[idx] = si
                still = si <= rec[:, 2]
                idx, gi = idx[still], gi[still]
        R[q] = T                                    # what lies below q, for later pops
        np.copyto(tv, fq, where=fin)
        np.copyto(tf, gq, where=fin)
        np.copyto(tz, s, where=fin)
    out = G      # the top-down reading needs only T and R: G's rows can take the result
    lab_out = None if labels is None else np.empty_like(labels)
    lab_flat = None if labels is None else labels.reshape(-1)
    lanes = None if labels is None else np.arange(L, dtype=np.intp)
    for q in range(n - 1, -1, -1):                  # read the envelope from the top down
        fq = np.float32(q)
        np.greater_equal(tz, fq, out=pend)       # at a tie the lower parabola, as FH
        if pend.any():
            idx = np.flatnonzero(pend)
            while idx.size:
                rc = Rc[T[idx, 0].astype(np.intp) * L + idx]
                Tc[idx] = rc
                idx = idx[rc.view(np.float32).reshape(-1, 4)[:, 2] >= fq]
        np.subtract(fq, tv, out=t)
        t *= t
        t += tf
        out[q] = t
        if labels is not None:
            lab_out[q] = lab_flat[tv.astype(np.intp) * L + lanes]
    return out if labels is None else (out, lab_out)


def _feature_distance_x(feature: np.ndarray, s2: np.float32, nearest: np.ndarray | None = None,
                        ranks: bool = False):
    """First (x) pass for a binary feature: squared distance to the nearest feature voxel
    on the same x line, by running max/min of feature indices (no per-voxel loop). With
    ``nearest`` (an int array shaped like ``feature``), writes into it that feature voxel's
    flat index, or with ``ranks`` its rank among the feature voxels in C order (its index
    in np.flatnonzero(feature)); -1 where the line has none."""
    n = feature.shape[-1]
    out = np.empty(feature.shape, np.float32)
    idx = np.arange(n, dtype=np.int32)
    rows = max(1, _chunk_elements(feature.shape) // 4 // max(1, feature.shape[1] * n))
    if ranks:      # features before each line, in C order
        per_line = np.count_nonzero(feature, axis=-1).reshape(-1)
        before = (np.cumsum(per_line) - per_line).reshape(feature.shape[:2]).astype(nearest.dtype)

    def chunk(z0):
        f = feature[z0:z0 + rows]
        left = np.maximum.accumulate(np.where(f, idx, np.int32(-(1 << 30))), axis=-1)
        right = np.minimum.accumulate(np.where(f, idx, np.int32(1 << 30))[..., ::-1], axis=-1)[..., ::-1]
        gap_l, gap_r = idx - left, right - idx
        gap = np.minimum(gap_l, gap_r).astype(np.float32)
        found = gap < (1 << 29)
        out[z0:z0 + rows] = np.where(found, gap * gap * s2, BIG)
        if nearest is None:
            return
        x = np.where(gap_l <= gap_r, left, right)
        np.clip(x, 0, n - 1, out=x)
        if ranks:   # features up to x on the line, less one, after the lines before
            count = np.cumsum(f, axis=-1, dtype=nearest.dtype)
            lab = np.take_along_axis(count, x.astype(np.intp), axis=-1) - 1 + before[z0:z0 + rows, :, None]
        else:
            line = (np.arange(z0, z0 + f.shape[0], dtype=nearest.dtype)[:, None] * feature.shape[1]
                    + np.arange(feature.shape[1], dtype=nearest.dtype)[None, :]) * n
            lab = line[..., None] + x
        nearest[z0:z0 + rows] = np.where(found, lab, -1)
    on_every_core(chunk, range(0, feature.shape[0], rows))
    return out


def _pass_along(d: np.ndarray, axis: int, s2: np.float32, nearest: np.ndarray | None) -> None:
    """The envelope pass along ``axis`` (0 = z, 1 = y) of the squared distances ``d`` (mm^2,
    in place), and of ``nearest`` with it. Chunks are slabs across the other two axes, read
    position-major: for z, d[:, y0:y1] is already (n, lanes); for y, d[z0:z1] is moved."""
    nz, ny, nx = d.shape
    n = d.shape[axis]
    other = ny if axis == 0 else nz
    per = max(1, _chunk_elements(d.shape) // (n * nx))
    local = threading.local()

    def chunk(a0):
        sl = (slice(None), slice(a0, a0 + per)) if axis == 0 else (slice(a0, a0 + per),)
        view = d[sl] if axis == 0 else d[sl].transpose(1, 0, 2)        # (n, c, nx)
        G = view.reshape(n, -1)                  # d's own memory for z, a copy for y
        nview = None
        if nearest is not None:
            nview = nearest[sl] if axis == 0 else nearest[sl].transpose(1, 0, 2)
        # lanes already final: every voxel a feature (all 0) or no feature on the lane yet
        # (all BIG); only the rest go through the envelope
        busy = np.flatnonzero((G.max(axis=0) > 0) & (G.min(axis=0) < BIG))
        if busy.size == 0:
            return
        if getattr(local, "records", None) is None or local.records.size < 4 * n * busy.size:
            local.records = np.empty(4 * n * busy.size, np.float32)
        if busy.size == G.shape[1] and not np.may_share_memory(G, d):
            g = G                                # y: G is already our own copy
        else:
            g = np.take(G, busy, axis=1)         # C order (G[:, busy] is not: rows would be strided)
        g /= s2
        if nview is None:
            res = envelope_pass(g, records=local.records)
        else:
            N = nview.reshape(n, -1)
            res, lab = envelope_pass(g, np.take(N, busy, axis=1), records=local.records)
            N[:, busy] = lab
            if not np.may_share_memory(N, nearest):
                nview[...] = N.reshape(nview.shape)
        np.minimum(res, BIG, out=res)
        res *= s2
        if res is not G:
            G[:, busy] = res
        if not np.may_share_memory(G, d):
            view[...] = G.reshape(view.shape)
    # one thread: the envelope is thousands of small NumPy calls, held back by the GIL
    # (measured on 2 cores, iso-surface distance: CT head 1.2 s on one thread, 1.9 s on two;
    # 256^3 1.8 s against 2.4 s; and each thread's allocator arena kept its freed chunks)
    for a0 in range(0, other, per):
        chunk(a0)


def squared_edt(feature: np.ndarray, spacing, return_nearest: bool | str = False, line_pass=None):
    """Exact squared Euclidean distance (mm^2, float32) from every voxel centre to the
    nearest voxel centre where ``feature`` is True (BIG where there is none). With
    ``return_nearest``, also which feature voxel that is (the feature transform; int32, or
    int64 beyond 2^31 voxels): its flat index, or with ``return_nearest="rank"`` its index
    in np.flatnonzero(feature) (no lookup table the size of the volume needed to map it).
    Memory: the float32 output (and the index array) plus one chunk per core.
    ``line_pass(d, axis, s2, nearest)`` may replace the y and z passes (in place, the same
    result): Blender's GPU compute shader (shaders/gpu_edt.py) is one; core never needs it.
    (The compiled ``edt`` package was used here for plain transforms until the distances
    to iso-surfaces and meshes both came to need the feature transform, which it lacks.)"""
    feature = np.asarray(feature, bool)
    nearest = None
    if return_nearest:
        nearest = np.empty(feature.shape, np.int32 if feature.size < (1 << 31) else np.int64)
    # the x pass stays here even with a line_pass: a running nearest index is cheaper than
    # any envelope (measured: the GPU envelope along x was slower at 256^3 and 512^3)
    d = _feature_distance_x(feature, np.float32(float(spacing[2]) ** 2), nearest,
                            ranks=return_nearest == "rank")
    for axis in (1, 0):
        s2 = np.float32(float(spacing[axis]) ** 2)
        if line_pass is not None:
            line_pass(d, axis, float(s2), nearest)
        else:
            _pass_along(d, axis, s2, nearest)
    return (d, nearest) if return_nearest else d
