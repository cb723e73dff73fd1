"""A study's thumbnail: a maximum-intensity projection seen from one of the anatomical views
(core/anatomy.py; the front view by default, as a radiograph), gray over the study's
footprint in its true proportions (spacing counts), transparent around it. What the Study
panel shows beside each study so that several can be told apart at a glance.
"""
from __future__ import annotations

import numpy as np

from .anatomy import view_axes
from .errors import ParameterError
from .volume import Volume

WINDOW_PERCENTILES = (1.0, 99.5)    # of the projection over the footprint: contrast on any data


def _index_axis(volume: Volume, direction) -> tuple[int, bool]:
    """The voxel axis (0 = z, 1 = y, 2 = x) closest to the LPS ``direction``, and whether it
    points the other way."""
    cosines = volume.direction.T @ np.asarray(direction, float)      # one per index axis
    axis = int(np.argmax(np.abs(cosines)))
    return axis, bool(cosines[axis] < 0)


def study_thumbnail(volume: Volume, size: int = 96, view: str = "front", window=None) -> np.ndarray:
    """The (size, size, 4) float RGBA thumbnail of ``volume`` (the first frame of a time
    series), row 0 at the top: the largest value along the view's direction at each pixel,
    mapped from ``window`` (lo, hi; default the 1st to 99.5th percentile of the projection)
    to black..white. The study's longest side fills the image; oblique grids are projected
    along their voxel axis nearest to the view."""
    if size < 8:
        raise ParameterError(f"a thumbnail needs at least 8 pixels a side, not {size}")
    data = volume.data[0] if volume.is_time_series else volume.data
    right, up, towards = view_axes(view)
    depth, _ = _index_axis(volume, towards)
    col_axis, col_flip = _index_axis(volume, right)
    row_axis, row_flip = _index_axis(volume, up)
    if len({depth, col_axis, row_axis}) < 3:
        raise ParameterError("the study's grid is too oblique to the view for a thumbnail")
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
    rows = np.minimum((np.arange(h) + 0.5) / scale / sp[row_axis], mip.shape[0] - 1).astype(int)
    cols = np.minimum((np.arange(w) + 0.5) / scale / sp[col_axis], mip.shape[1] - 1).astype(int)
    picture = mip[rows][:, cols].astype(np.float64)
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
