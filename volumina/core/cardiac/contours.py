"""Closed planar contours in 2D (mm in the slice plane): checks, orientation, periodic cubic
splines, uniform resampling from a reference direction, nearest points and ray hits.

Batched where it matters: functions taking (..., n, 2) arrays work on any number of
contours at once, which is what keeps the cardiac pipeline fast.
"""
from __future__ import annotations

import numpy as np

from ..errors import ParameterError

MIN_POINTS = 8
MAX_POINTS = 5000   # a contour's points at most: its checks are O(n^2) for shapes that are not star-shaped
OPEN_GAP = 10.0     # a closing gap this many times the median point spacing: an open contour
TOUCH_FRACTION = 0.05   # two non-neighbouring parts closer than this many point spacings touch
MERGE_FRACTION = 1e-3   # neighbouring points closer than this many median spacings are one point


MAX_COORDINATE_MM = 1e4     # 10 m from a slice's origin: no heart lies there (a damaged file or wrong units)


def check_contour(points, what: str = "contour") -> np.ndarray:
    """(n, 2) float64 of a closed contour (implicitly closed: the last point is not the
    first), or a clear error: too few points, NaN, self-intersection. Neighbouring points
    closer than MERGE_FRACTION (1e-3) of the median distance between neighbours are merged
    first, the closing point with the first too (a mean shape's contour repeating a point
    1e-18 mm away is a point, not a pinch); pinches are judged on what remains."""
    p = np.asarray(points, float)
    if p.ndim != 2 or p.shape[1] != 2:
        raise ParameterError(f"{what}: points must be (x, y) pairs, got shape {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ParameterError(f"{what}: coordinates must be finite numbers (found NaN or Inf)")
    far = float(np.abs(p).max()) if p.size else 0.0
    if far > MAX_COORDINATE_MM:
        raise ParameterError(f"{what}: a point lies {far:.3g} mm from the slice's origin, outside any body "
                             f"(at most {MAX_COORDINATE_MM:g} mm); the contour file is damaged or in other units")
    if len(p) > MAX_POINTS:
        raise ParameterError(f"{what}: a contour of {len(p)} points, more than Volumina takes ({MAX_POINTS}; drawn "
                             "contours have tens to hundreds); resample it to fewer points")
    p = merge_near_points(p)
    if len(p) < MIN_POINTS:
        raise ParameterError(f"{what}: a contour needs at least {MIN_POINTS} distinct points, "
                             f"got {len(p)}")
    steps = np.linalg.norm(np.diff(p, axis=0), axis=1)
    gap = float(np.linalg.norm(p[-1] - p[0]))
    if gap > OPEN_GAP * float(np.median(steps)):
        raise ParameterError(f"{what}: the contour looks open: {gap:.3g} between its last and first "
                             f"point, {np.median(steps):.3g} between neighbours; draw it all the way round")
    if _collinear(p):
        raise ParameterError(f"{what}: the contour encloses no area (its points lie on a line)")
    if self_intersects(p):
        raise ParameterError(f"{what}: the contour crosses itself; redraw it as a simple loop")
    if self_touches(p):                 # (a figure-eight through one point: its lobes' areas cancel)
        raise ParameterError(f"{what}: the contour touches itself (a figure-eight or pinched loop); "
                             "redraw it as one simple loop round the wall")
    if abs(signed_area(p)) < 1e-9:
        raise ParameterError(f"{what}: the contour encloses no area")
    return p


def _collinear(p: np.ndarray) -> bool:
    """Whether the points lie on one line (their spread across their main direction is
    nothing against their length)."""
    centred = p - p.mean(axis=0)
    sv = np.linalg.svd(centred, compute_uv=False)
    return bool(sv[-1] <= 1e-9 * max(sv[0], 1e-300))


def merge_near_points(p: np.ndarray, fraction: float = MERGE_FRACTION) -> np.ndarray:
    """``p`` without the points that lie within ``fraction`` of the median neighbour
    distance of the point before them (cyclically: a last point on the first goes)."""
    if len(p) < 2:
        return p
    steps = np.linalg.norm(np.diff(p, axis=0), axis=1)
    moving = steps[steps > 0]
    if moving.size == 0:
        return p[:1]
    tol = fraction * float(np.median(moving))
    keep = np.concatenate([[True], steps > tol])
    p = p[keep]
    while len(p) > 1 and np.linalg.norm(p[-1] - p[0]) <= tol:
        p = p[:-1]
    return p


def signed_area(p: np.ndarray) -> np.ndarray:
    """Shoelace area, positive for counter-clockwise; batched over leading axes."""
    x, y = p[..., 0], p[..., 1]
    return 0.5 * np.sum(x * np.roll(y, -1, axis=-1) - np.roll(x, -1, axis=-1) * y, axis=-1)


def self_intersects(p: np.ndarray) -> bool:
    """Do two non-adjacent edges of the closed polygon cross? A contour whose angle around
    its centroid turns steadily one way, once, is simple (the usual LV contour: checked in
    O(n)); others get the O(n^2) edge test, in blocks."""
    if _star_shaped(p):
        return False
    a, b = p, np.roll(p, -1, axis=0)
    n = len(p)
    d = b - a
    for i0 in range(0, n, 256):
        ai, di = a[i0:i0 + 256, None], d[i0:i0 + 256, None]
        denom = di[..., 0] * d[None, :, 1] - di[..., 1] * d[None, :, 0]
        r = a[None] - ai
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (r[..., 0] * d[None, :, 1] - r[..., 1] * d[None, :, 0]) / denom
            u = (r[..., 0] * di[..., 1] - r[..., 1] * di[..., 0]) / denom
        idx_i = np.arange(i0, min(n, i0 + 256))[:, None]
        idx_j = np.arange(n)[None, :]
        gap = (idx_j - idx_i) % n
        far = (gap > 1) & (gap < n - 1)
        hit = far & (denom != 0) & (t > 1e-9) & (t < 1 - 1e-9) & (u > 1e-9) & (u < 1 - 1e-9)
        if np.any(hit):
            return True
    return False


def _star_shaped(p: np.ndarray) -> bool:
    """Does the angle round the centroid turn steadily one way, once? (Then the polygon is
    simple: it neither crosses nor touches itself.)"""
    step = np.angle(np.exp(1j * (np.arctan2(*(p - p.mean(axis=0)).T[::-1]))))
    turns = np.angle(np.exp(1j * np.diff(np.concatenate([step, step[:1]]))))
    return bool((np.all(turns > 0) or np.all(turns < 0)) and abs(abs(turns.sum()) - 2 * np.pi) < 1e-6)


def self_touches(p: np.ndarray, fraction: float = TOUCH_FRACTION) -> bool:
    """Does a vertex come within ``fraction`` of the median point spacing of an edge that is
    not one of its own two (a pinched or figure-eight loop whose parts meet without
    crossing)? Star-shaped contours cannot; others are tested vertex against edge."""
    if _star_shaped(p):
        return False
    n = len(p)
    a, e = p, np.roll(p, -1, axis=0) - p
    tol = fraction * float(np.median(np.linalg.norm(e, axis=1)))
    ee = np.maximum(np.sum(e * e, axis=1), 1e-300)
    for i0 in range(0, n, 256):
        v = p[i0:i0 + 256, None, :]                                     # (b, 1, 2)
        t = np.clip(np.sum((v - a[None]) * e[None], axis=-1) / ee[None], 0.0, 1.0)
        d = np.linalg.norm(v - (a[None] + t[..., None] * e[None]), axis=-1)   # (b, n)
        i = np.arange(i0, min(n, i0 + 256))[:, None]
        j = np.arange(n)[None, :]
        own = (j == i) | (j == (i - 1) % n) | (j == (i + 1) % n) | (j == (i - 2) % n)
        if np.any((d < tol) & ~own):
            return True
    return False


def inside(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Even-odd test of (m, 2) points against a closed (n, 2) polygon."""
    x, y = points[:, 0:1], points[:, 1:2]
    a, b = polygon[None], np.roll(polygon, -1, axis=0)[None]
    crosses = (a[..., 1] > y) != (b[..., 1] > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xc = a[..., 0] + (y - a[..., 1]) * (b[..., 0] - a[..., 0]) / (b[..., 1] - a[..., 1])
    return (np.sum(crosses & (x < xc), axis=1) % 2) == 1


def counter_clockwise(p: np.ndarray) -> np.ndarray:
    """The contour(s) ordered counter-clockwise (batched)."""
    flip = signed_area(p) < 0
    return np.where(flip[..., None, None], p[..., ::-1, :], p)


def periodic_spline(points: np.ndarray, samples: int) -> np.ndarray:
    """Interpolating periodic cubic spline through (..., n, 2) points (uniform parameter),
    evaluated at ``samples`` equally spaced parameters. The spline's second derivatives
    solve a circulant system (M_{i-1} + 4 M_i + M_{i+1} = 6 (P_{i-1} - 2 P_i + P_{i+1})),
    solved exactly with the FFT."""
    p = np.asarray(points, float)
    n = p.shape[-2]
    rhs = 6.0 * (np.roll(p, 1, axis=-2) - 2 * p + np.roll(p, -1, axis=-2))
    kernel = np.zeros(n)
    kernel[[0, 1, -1]] = 4.0, 1.0, 1.0
    m = np.real(np.fft.ifft(np.fft.fft(rhs, axis=-2) / np.fft.fft(kernel)[:, None], axis=-2))
    s = np.arange(samples) * n / samples
    i = np.floor(s).astype(int) % n
    t = (s - np.floor(s))[:, None]
    j = (i + 1) % n
    p0, p1 = p[..., i, :], p[..., j, :]
    m0, m1 = m[..., i, :], m[..., j, :]
    return ((1 - t) * p0 + t * p1 + ((1 - t) ** 3 - (1 - t)) / 6 * m0 + (t ** 3 - t) / 6 * m1)


def resample(p: np.ndarray, count, centre=None, reference_angle: float = 0.0,
             dense: int = 4):
    """``count`` points equally spaced along the closed contour(s) (..., n, 2) (the polygon
    is first smoothed by the periodic spline at ``dense`` x the points), counter-clockwise,
    starting where the ray from ``centre`` (default: the contour's centroid) at
    ``reference_angle`` (radians, in the slice's x-y axes; one per contour or one for all)
    crosses it. That start point is
    what makes point k the same wall position in every phase and slice. ``count`` may be a
    tuple: one resampling per count, from the same spline."""
    p = counter_clockwise(np.asarray(p, float))
    fine = periodic_spline(p, p.shape[-2] * dense)
    c = fine.mean(axis=-2) if centre is None else np.asarray(centre, float)
    a = np.asarray(reference_angle, float)
    start = ray_hit(fine, c, np.stack([np.cos(a), np.sin(a)], axis=-1))
    if isinstance(count, tuple):
        return tuple(arc_resample(fine, start, n) for n in count)
    return arc_resample(fine, start, count)


def arc_resample(fine, start, count):
    """Equal arc-length samples of closed polylines starting at parameter ``start``
    (segment index + fraction), batched."""
    seg = np.roll(fine, -1, axis=-2) - fine
    length = np.linalg.norm(seg, axis=-1)
    lead = length.shape[:-1]
    n = length.shape[-1]
    cum = np.concatenate([np.zeros(lead + (1,)), np.cumsum(length, axis=-1)], axis=-1)
    total = cum[..., -1:]
    start = np.asarray(start, float) % n
    i0 = np.minimum(np.floor(start).astype(int), n - 1)
    s0 = np.take_along_axis(cum, i0[..., None], axis=-1) + (start - i0)[..., None] * \
        np.take_along_axis(length, i0[..., None], axis=-1)
    s = (s0 + np.arange(count) / count * total) % total
    # one searchsorted for the whole batch: each row's arc lengths shifted past the others'
    rows = int(np.prod(lead))
    shift = (np.arange(rows) * (float(total.max()) * 2 + 1.0)).reshape(lead + (1,))
    k = np.searchsorted((cum[..., :-1] + shift).ravel(), (s + shift).ravel(), side="right")
    k = k.reshape(s.shape) - 1 - (np.arange(rows) * n).reshape(lead + (1,))
    k = np.clip(k, 0, n - 1)
    f = (s - np.take_along_axis(cum, k, axis=-1)) / np.maximum(np.take_along_axis(length, k, axis=-1), 1e-300)
    a = np.take_along_axis(fine, k[..., None].repeat(2, axis=-1), axis=-2)
    b = np.take_along_axis(seg, k[..., None].repeat(2, axis=-1), axis=-2)
    return a + f[..., None] * b


def ray_hit(poly, origin, direction):
    """Parameter (segment index + fraction) of the first crossing of the ray origin +
    s direction (s > 0) with the closed polyline(s) (..., n, 2); batched over the leading
    axes (origin (..., 2), direction (2,) or (..., 2))."""
    origin = np.asarray(origin, float)
    direction = np.broadcast_to(np.asarray(direction, float), origin.shape)
    a = poly
    e = np.roll(poly, -1, axis=-2) - poly
    o, d = origin[..., None, :], direction[..., None, :]
    denom = d[..., 0] * e[..., 1] - d[..., 1] * e[..., 0]
    r = a - o
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (r[..., 0] * e[..., 1] - r[..., 1] * e[..., 0]) / denom
        u = (r[..., 0] * d[..., 1] - r[..., 1] * d[..., 0]) / denom
    ok = (denom != 0) & (s > 0) & (u >= -1e-9) & (u <= 1 + 1e-9)   # vertices hit exactly count
    s = np.where(ok, s, np.inf)
    k = np.argmin(s, axis=-1)
    if np.any(~np.isfinite(np.take_along_axis(s, k[..., None], axis=-1))):
        raise ParameterError("a reference ray from the centre does not meet the contour: the "
                             "centre lies outside it (is the contour very concave?)")
    u = np.clip(np.take_along_axis(np.where(ok, u, 0.0), k[..., None], axis=-1)[..., 0], 0.0, 1.0 - 1e-12)
    return k + u


def nearest_points(points: np.ndarray, poly: np.ndarray, window: int | None = None) -> np.ndarray:
    """For each of (..., m, 2) points the closest point on the closed polyline(s)
    (..., n, 2). The nearest vertex comes from one batched matrix product (|a|^2 + |b|^2 -
    2 a.b), or with ``window`` from the vertices within +-window of index i * n / m only
    (for contours resampled from the same reference ray, whose corresponding points lie
    at the same fraction of the way round); the point is then projected on the four edges
    around that vertex, which holds the closest point whenever the polyline is sampled
    finely compared to its curvature (resampled contours are)."""
    n, m = poly.shape[-2], points.shape[-2]
    if window is not None and 2 * window < n:
        centre = np.rint(np.arange(m) * n / m).astype(int)
        idx = (centre[:, None] + np.arange(-window, window + 1)[None, :]) % n       # (m, 2w+1)
        cand = poly[..., idx, :]                                                    # (..., m, 2w+1, 2)
        d2 = np.sum((cand - points[..., :, None, :]) ** 2, axis=-1)
        j = np.take_along_axis(np.broadcast_to(idx, d2.shape), np.argmin(d2, axis=-1)[..., None], axis=-1)[..., 0]
    else:
        # |a - b|^2 = |a|^2 + |b|^2 - 2 a.b; |a|^2 is the same along a row, so it is left out
        # (float32 is enough to pick the vertex: the edges around it are then tested in float64)
        p32, q32 = points.astype(np.float32), poly.astype(np.float32)
        d2 = np.sum(q32 * q32, axis=-1)[..., None, :] - 2.0 * (p32 @ np.swapaxes(q32, -1, -2))
        j = np.argmin(d2, axis=-1)                                    # (..., m)
    best = None
    best_d = None
    lead = poly.shape[:-2]
    flat = np.broadcast_to(poly, np.broadcast_shapes(lead, points.shape[:-2]) + poly.shape[-2:]).reshape(-1, 2)
    base = (np.arange(flat.shape[0] // n) * n).reshape(np.broadcast_shapes(lead, points.shape[:-2]) + (1,))
    for off in (-2, -1, 0, 1):
        k = (j + off) % n
        a = flat[k + base]
        e = flat[(k + 1) % n + base] - a
        t = np.clip(np.sum((points - a) * e, axis=-1) / np.maximum(np.sum(e * e, axis=-1), 1e-300), 0.0, 1.0)
        c = a + t[..., None] * e
        d = np.sum((points - c) ** 2, axis=-1)
        if best is None:
            best, best_d = c, d
        else:
            better = d < best_d
            best = np.where(better[..., None], c, best)
            best_d = np.where(better, d, best_d)
    return best


def line_hits(points: np.ndarray, normals: np.ndarray, poly: np.ndarray, window: int | None = None,
              side: int | None = None, everywhere: bool = True) -> np.ndarray:
    """Signed distance s along each line p + s n (points, normals (..., m, 2)) to its
    crossing with the closed polyline (..., n, 2) nearest to p, on the positive side
    (s > 0) and the negative side (s < 0): returns (..., m, 2) as (s_pos, s_neg), NaN when
    the line misses that side. With ``window``, point i only tries the polyline's edges
    within +-window of index i * n / m (contours resampled from the same reference ray
    correspond that way); lines that find nothing there (on ``side``: 0 positive, 1
    negative, None both) try every edge, unless ``everywhere`` is False (then they stay
    NaN: a local crossing or none, never the far wall)."""
    m, n = points.shape[-2], poly.shape[-2]
    if window is not None and 2 * window < n:
        centre = np.rint(np.arange(m) * n / m).astype(int)
        idx = (centre[:, None] + np.arange(-window, window)[None, :]) % n        # (m, 2w)
        out = _hits(points, normals, poly[..., idx, :], np.roll(poly, -1, axis=-2)[..., idx, :])
        miss = np.isnan(out if side is None else out[..., side:side + 1]).any(axis=-1)
        if everywhere and np.any(miss):      # only the lines that missed try every edge
            lead = np.nonzero(miss)
            polys = np.broadcast_to(poly, miss.shape[:-1] + poly.shape[-2:])[lead[:-1]]
            full = _hits(points[lead][:, None], normals[lead][:, None], polys[:, None],
                         np.roll(polys, -1, axis=-2)[:, None])
            out[lead] = full[:, 0]
        return out
    return _hits(points, normals, poly[..., None, :, :], np.roll(poly, -1, axis=-2)[..., None, :, :])


def _hits(points, normals, a, b):
    e = b - a
    p, nv = points[..., :, None, :], normals[..., :, None, :]
    denom = nv[..., 0] * e[..., 1] - nv[..., 1] * e[..., 0]
    r = a - p
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (r[..., 0] * e[..., 1] - r[..., 1] * e[..., 0]) / denom
        u = (r[..., 0] * nv[..., 1] - r[..., 1] * nv[..., 0]) / denom
    ok = (denom != 0) & (u >= -1e-9) & (u <= 1 + 1e-9)     # a vertex hit exactly counts
    pos = np.where(ok & (s > 0), s, np.inf).min(axis=-1)
    neg = np.where(ok & (s < 0), s, -np.inf).max(axis=-1)
    return np.stack([np.where(np.isfinite(pos), pos, np.nan), np.where(np.isfinite(neg), neg, np.nan)], axis=-1)


def tangents(p: np.ndarray) -> np.ndarray:
    """Unit tangents of closed contours (..., n, 2) by central differences."""
    t = np.roll(p, -1, axis=-2) - np.roll(p, 1, axis=-2)
    return t / np.maximum(np.linalg.norm(t, axis=-1, keepdims=True), 1e-300)


def outward_normals(p: np.ndarray) -> np.ndarray:
    """Unit normals pointing out of counter-clockwise contours: the tangent turned clockwise."""
    t = tangents(p)
    return np.stack([t[..., 1], -t[..., 0]], axis=-1)
