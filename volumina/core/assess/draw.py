"""The interface pictures of thesis 5.5 as image arrays (for Blender preview icons, PNG
files and figures): the graph slider (Fig. 5.4b, with the rescaled slider's markers of
Fig. 5.7), and the transfer-function editor with its stability map (Fig. 5.8), arrows and
deformable shape (Fig. 5.9). Images are (h, w, 4) float RGBA, row 0 at the top.
"""
from __future__ import annotations

import numpy as np

from ..cardiac.contours import inside
from ..errors import ParameterError

STABLE, UNSTABLE = np.array([0.1, 0.25, 0.95]), np.array([0.95, 0.15, 0.1])


def stability_colors(t) -> np.ndarray:
    """Blue (stable, t = 0) through violet to red (unstable, t = 1)."""
    t = np.clip(np.asarray(t, float), 0, 1)[..., None]
    return STABLE * (1 - t) + UNSTABLE * t


def bilinear(values: np.ndarray, height: int, width: int) -> np.ndarray:
    """Upsample a (ny, nx) grid of samples (at the corners of the area) to (height, width)."""
    v = np.asarray(values, float)
    ny, nx = v.shape
    y = np.linspace(0, ny - 1, height)
    x = np.linspace(0, nx - 1, width)
    y0 = np.minimum(np.floor(y).astype(int), max(ny - 2, 0))
    x0 = np.minimum(np.floor(x).astype(int), max(nx - 2, 0))
    fy, fx = (y - y0)[:, None], (x - x0)[None, :]
    y1, x1 = np.minimum(y0 + 1, ny - 1), np.minimum(x0 + 1, nx - 1)
    return ((1 - fy) * ((1 - fx) * v[y0][:, x0] + fx * v[y0][:, x1])
            + fy * ((1 - fx) * v[y1][:, x0] + fx * v[y1][:, x1]))


def canvas(height: int, width: int, color=(0.12, 0.12, 0.13)) -> np.ndarray:
    """An opaque (height, width, 4) picture filled with ``color``."""
    if height < 8 or width < 8:
        raise ParameterError("pictures need at least 8 x 8 pixels")
    img = np.empty((height, width, 4))
    img[...] = (*color, 1.0)
    return img


def line(img, p0, p1, color, width=1.5):
    """Paint the segment p0 -> p1 ((x, y) pixels, y down) with round ends."""
    h, w = img.shape[:2]
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    n = int(np.ceil(np.linalg.norm(p1 - p0) * 2)) + 2
    pts = p0 + np.linspace(0, 1, n)[:, None] * (p1 - p0)
    r = width / 2
    ys, xs = np.mgrid[-int(np.ceil(r)):int(np.ceil(r)) + 1, -int(np.ceil(r)):int(np.ceil(r)) + 1]
    disk = (xs ** 2 + ys ** 2) <= r * r + 0.25
    for x, y in np.rint(pts).astype(int):
        yy, xx = ys[disk] + y, xs[disk] + x
        ok = (yy >= 0) & (yy < h) & (xx >= 0) & (xx < w)
        img[yy[ok], xx[ok], :3] = color
    return img


def polygon(img, pts, color, alpha=0.35, outline=None):
    """Fill the polygon ((x, y) pixels) with ``color`` at ``alpha``, optionally outlined."""
    h, w = img.shape[:2]
    gy, gx = np.mgrid[:h, :w]
    inside_px = inside(np.stack([gx.ravel() + 0.5, gy.ravel() + 0.5], axis=1), np.asarray(pts, float))
    m = inside_px.reshape(h, w)
    img[m, :3] = img[m, :3] * (1 - alpha) + np.asarray(color) * alpha
    if outline is not None:
        p = np.asarray(pts, float)
        for a, b in zip(p, np.roll(p, -1, axis=0)):
            line(img, a, b, outline, 1.2)
    return img


def graph_slider(values, profile, slider_map=None, width: int = 256, height: int = 48,
                 cursor=None) -> np.ndarray:
    """Fig. 5.4b: above the slider a band whose thickness at each position is the change a
    cursor move there makes (the change to the next sample per unit of slider length, so a
    rescaled slider's band evens out); below it the slider with red markers at (up to 16
    of) the rescaled slider's sub-region bounds (Fig. 5.7), and the cursor."""
    v = np.asarray(values, float)
    d = np.asarray(profile, float)
    img = canvas(height, width)
    graph_h = int(height * 0.7)
    mid = graph_h / 2
    pos = (slider_map.position(v) if slider_map is not None else (v - v[0]) / (v[-1] - v[0])) * (width - 1)
    density = d / np.maximum(np.diff(pos), 1e-9)
    thick = density / max(density.max(), 1e-300) * (graph_h / 2 - 2)
    centres = 0.5 * (pos[:-1] + pos[1:])
    col = np.interp(np.arange(width), centres, thick)
    for x in range(width):
        t = col[x]
        img[int(max(mid - t, 0)):int(min(mid + t + 1, graph_h)), x, :3] = (0.95, 0.7, 0.2)
    bar = int(height * 0.82)
    img[bar - 1:bar + 2, :, :3] = 0.7
    if slider_map is not None and len(slider_map.positions) > 2:
        knots = slider_map.positions
        for s in knots[np.linspace(0, len(knots) - 1, min(len(knots), 17)).round().astype(int)]:
            x = int(round(s * (width - 1)))
            img[bar - 4:bar + 5, x, :3] = (0.9, 0.1, 0.1)
    if cursor is not None:
        x = int(round((slider_map.position(cursor) if slider_map is not None else
                       (cursor - v[0]) / (v[-1] - v[0])) * (width - 1)))
        img[graph_h:height, max(x - 1, 0):x + 2, :3] = 1.0
    return img


def tf_editor(tf, domain, width: int = 256, height: int = 160, stability=None, point=None,
              arrows=None, shape=None) -> np.ndarray:
    """Fig. 5.8-5.9: the 1D transfer function's opacity over ``domain`` (x) and [0, 1]
    (y, up), on its stability map (a (ny, nx) grid over the editor, normalised to [0, 1],
    blue stable to red unstable), with control point ``point`` highlighted, arrows from it
    to the ``arrows`` tips and the ``shape`` through them ((x, opacity) editor units)."""
    lo, hi = domain
    img = canvas(height, width)

    def px(x, y):
        return np.stack([(np.asarray(x) - lo) / (hi - lo) * (width - 1),
                         (1 - np.asarray(y)) * (height - 1)], axis=-1)
    if stability is not None:
        s = np.asarray(stability, float)
        s = (s - np.nanmin(s)) / max(np.nanmax(s) - np.nanmin(s), 1e-300)
        img[..., :3] = stability_colors(bilinear(s, height, width)[::-1])   # y up
    xs = np.linspace(lo, hi, width * 2)
    curve = px(xs, tf.opacity(xs))
    for a, b in zip(curve[:-1], curve[1:]):
        line(img, a, b, (1, 1, 1), 1.5)
    if shape is not None:
        polygon(img, px(*np.asarray(shape).T), (1.0, 1.0, 0.6), 0.35, outline=(1.0, 1.0, 0.6))
    pts = np.array(tf.opacity_points)
    for i, (x, y) in enumerate(pts):
        c = (1.0, 0.9, 0.1) if i == point else (0.9, 0.9, 0.9)
        line(img, px(x, y), px(x, y), c, 6 if i == point else 4)
    if arrows is not None and point is not None:
        p0 = px(*pts[point])
        for tip in np.asarray(arrows):
            line(img, p0, px(*tip), (1.0, 0.9, 0.1), 1.5)
    return img


def histogram_picture(values: np.ndarray, lo: float, hi: float, width=256, height=48, bins=128) -> np.ndarray:
    """Log-scaled bars of the values' histogram over [lo, hi] (a transfer-function
    editor's x axis), as an (height, width, 4) picture."""
    v = np.asarray(values, float).ravel()
    v = v[np.isfinite(v)]
    counts, _ = np.histogram(v, bins=bins, range=(lo, hi if hi > lo else lo + 1.0))
    h = np.log1p(counts) / max(np.log1p(counts).max(), 1e-300)
    img = canvas(height, width)
    cols = np.arange(width) * bins // width
    for x, b in enumerate(cols):
        top = int(round((1 - h[b]) * (height - 1)))
        img[top:, x, :3] = (0.55, 0.62, 0.75)
    return img
