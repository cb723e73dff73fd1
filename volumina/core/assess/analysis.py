"""The analyses of thesis 5.5 from a renderer: a graph slider's change profile and its
automatic rescaling; a control point's stability map, arrows and deformable shape."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from ..transfer import TransferFunction1D
from . import sampler, slider, sweep
from .parameters import move_point


@dataclass
class SliderAnalysis:
    """A graph slider's analysis: sampled values, the change between neighbours, the rescaling."""
    values: np.ndarray          # sampled parameter values (n)
    profile: np.ndarray         # change to the next sample (n - 1)
    rescaled: slider.SliderMap  # automatic rescaling
    metric: str


def analyze_slider(render_values, lo, hi, samples=128, sub=None, k=16, metric="delta_e",
                   regions=None, progress=None, on_batch=None) -> SliderAnalysis:
    """``render_values(list of parameter values) -> images``."""
    values = sampler.line(lo, hi, samples, sub)
    if len(values) < 2:
        raise ParameterError("a graph slider needs at least 2 samples")
    prof = sweep.profile(render_values, list(values), k, metric, progress, on_batch)
    return SliderAnalysis(values, prof, slider.automatic(values, prof, regions), metric)


@dataclass
class StabilityAnalysis:
    """A control point's stability map over a grid of its positions (thesis 5.5.3)."""
    grid: np.ndarray            # (ny, nx, 2) control-point positions (x, opacity)
    change: np.ndarray          # (ny, nx) change to the current image
    point: int


def stability_map(render_tfs, tf: TransferFunction1D, index: int, x_domain, nx=16, ny=16,
                  sub_x=None, sub_y=None, k=16, metric="delta_e", progress=None, on_batch=None):
    """Fig. 5.8: move control point ``index`` over a grid of the editor (or a
    sub-rectangle) and measure each image's change from the current one.
    ``render_tfs(list of TransferFunction1D) -> images``."""
    move_point(tf, index)                                     # checks the index
    grid = sampler.area(x_domain, (0.0, 1.0), nx, ny, sub_x, sub_y)
    tfs = [move_point(tf, index, x, y) for x, y in grid.reshape(-1, 2)]
    change = sweep.to_reference(render_tfs, tf, tfs, k, metric, progress, on_batch)
    return StabilityAnalysis(grid, change.reshape(ny, nx), index)


def arrows(render_tfs, tf: TransferFunction1D, index: int, radius, n=8, k=16, metric="delta_e",
           progress=None):
    """Fig. 5.9: the change for ``n`` radial moves of control point ``index`` (radius
    (dx, dopacity) in editor units, the first along the function's local tangent); returns
    (tips (n, 2), change (n,)) with arrow lengths proportional to the change, the largest
    one ``radius`` long. The deformable shape is the polygon through the tips."""
    xs, ys = zip(*tf.opacity_points)
    pts = sampler.radial_on_spline(xs, ys, index, radius, n)
    tfs = [move_point(tf, index, x, y) for x, y in pts]
    change = sweep.to_reference(render_tfs, tf, tfs, k, metric, progress)
    centre = np.array([xs[index], ys[index]])
    scale = change / max(change.max(), 1e-300)
    return centre + (pts - centre) * scale[:, None], change
