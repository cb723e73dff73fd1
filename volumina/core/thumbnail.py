"""A study's thumbnail: a maximum-intensity projection seen from one of the anatomical views
(core/anatomy.py; by default the front, as a radiograph, or the side that shows most of an
oblique stack: :func:`default_view`), gray over the study's
footprint in its true proportions (spacing counts), transparent around it. What the Study
panel shows beside each study so that several can be told apart at a glance.
"""
from __future__ import annotations

import itertools

import numpy as np

from .anatomy import view_axes
from .errors import ParameterError
from .volume import Volume

WINDOW_PERCENTILES = (1.0, 99.5)    # of the projection over the footprint: contrast on any data


def _view_axes_in_grid(volume: Volume, directions):
    """For the LPS ``directions`` (depth, right, up): the voxel axes (0 = z, 1 = y, 2 = x) that
    carry them, all different, the assignment closest to them (the best of the six), and
    whether each runs the other way. Any grid gets one, however oblique."""
    cosines = volume.direction.T @ np.array(directions, float).T      # [index axis, direction]
    best = max(itertools.permutations(range(3)),
               key=lambda axes: sum(abs(cosines[a, k]) for k, a in enumerate(axes)))
    return [(a, bool(cosines[a, k] < 0)) for k, a in enumerate(best)]


FRONT_SHARE = 0.6    # the default view is the front unless it shows less than this of the best


def default_view(volume: Volume) -> str:
    """The front view (a radiograph), unless the grid shows much more of itself from another
    standard view: an oblique cardiac short-axis stack seen from the front can be a sliver
    of its slices' edges, its slices themselves from the left."""
    sp = np.asarray(volume.spacing, float) * np.asarray(volume.shape[-3:], float)   # mm per axis

    def area(view):
        right, up, towards = view_axes(view)
        (_, _), (col, _), (row, _) = _view_axes_in_grid(volume, (towards, right, up))
        return sp[row] * sp[col]
    areas = {view: area(view) for view in ("front", "left", "top")}
    best = max(areas, key=areas.get)
    return "front" if areas["front"] >= FRONT_SHARE * areas[best] else best


def study_thumbnail(volume: Volume, size: int = 96, view: str | None = None, window=None) -> np.ndarray:
    """The (size, size, 4) float RGBA thumbnail of ``volume`` (the first frame of a time
    series), row 0 at the top, seen from ``view`` (anatomy.VIEWS; None: :func:`default_view`):
    the largest value along the view's direction at each pixel, mapped from ``window`` (lo,
    hi; default the 1st to 99.5th percentile of the projection) to black..white. The study's
    longest side fills the image; oblique grids are projected along the voxel axis nearest
    to the view (the three axes matched to the view's three directions as closely as they
    go), so no grid is refused."""
    if size < 8:
        raise ParameterError(f"a thumbnail needs at least 8 pixels a side, not {size}")
    data = volume.data[0] if volume.is_time_series else volume.data
    right, up, towards = view_axes(view or default_view(volume))
    (depth, _), (col_axis, col_flip), (row_axis, row_flip) = _view_axes_in_grid(volume, (towards, right, up))
    finite = np.where(np.isfinite(data), data, -np.inf) if data.dtype.kind == "f" else data
    mip = finite.max(axis=depth)                # the other two axes, in index order
    if row_axis > col_axis:                     # as (rows, columns)
        mip = mip.T
    if not row_flip:                            # the up axis grows upward; row 0 is the top
        mip = mip[::-1]
    if col_flip:
        mip = mip[:, ::-1]
    sp = np.asarray(volume.spacing, float)
    height_mm, width_mm = mip.shape[0] * sp[row_axis], mip.shape[1] * sp[col_axis]
    scale = size / max(height_mm, width_mm)                            # pixels per mm
    h, w = max(1, round(height_mm * scale)), max(1, round(width_mm * scale))
    # each pixel the largest of the voxels it covers (a projection of maxima stays one when
    # shrunk: a thin bright vessel does not vanish between pixels), the nearest when enlarged
    rows = np.minimum(np.arange(h) / scale / sp[row_axis], mip.shape[0] - 1).astype(int)
    cols = np.minimum(np.arange(w) / scale / sp[col_axis], mip.shape[1] - 1).astype(int)
    picture = np.maximum.reduceat(np.maximum.reduceat(mip, rows, axis=0), cols, axis=1).astype(np.float64)
    seen = np.isfinite(picture)
    if window is None:
        window = np.percentile(picture[seen], WINDOW_PERCENTILES) if seen.any() else (0.0, 1.0)
    lo, hi = (float(v) for v in window)
    gray = np.clip((np.where(seen, picture, lo) - lo) / (hi - lo if hi > lo else 1.0), 0.0, 1.0)
    out = np.zeros((size, size, 4))
    top, left = (size - h) // 2, (size - w) // 2
    out[top:top + h, left:left + w, :3] = gray[..., None]
    out[top:top + h, left:left + w, 3] = 1.0
    return out


def visible_structures(volume: Volume, views) -> dict:
    """{label number: area in mm^2} of the atlas's structures a viewer sees first from the
    anatomical ``views`` (summed over them): along each view's depth the nearest labelled
    voxel to the camera, over the study's footprint, its pixel area counting the spacing.
    Structures hidden behind others count nothing: what a figure's legend lists. (Labels
    are taken as opaque, as the labels preset draws them.)"""
    if volume.atlas is None:
        return {}
    ids = volume.atlas.ids
    sp = np.asarray(volume.spacing, float)
    area: dict = {}
    for view in views:
        right, up, towards = view_axes(view)
        (depth, depth_flip), (col_axis, _), (row_axis, _) = _view_axes_in_grid(volume, (towards, right, up))
        stack = np.moveaxis(ids, depth, 0)
        if not depth_flip:            # the index runs toward the camera: the nearest voxel is the last
            stack = stack[::-1]
        present = stack != 0
        first = np.argmax(present, axis=0)
        seen = present.any(axis=0)
        front = np.take_along_axis(stack, first[None], axis=0)[0][seen]
        numbers, counts = np.unique(front, return_counts=True)
        pixel = sp[row_axis] * sp[col_axis]
        for n, c in zip(numbers.tolist(), counts.tolist()):
            area[int(n)] = area.get(int(n), 0.0) + c * pixel
    return area
