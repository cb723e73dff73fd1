"""Labelled boards of picture arrays: each panel is an image (core/assess/draw.py output)
with a title and axis labels, laid out in a row on white paper and rendered in a figure
scene of its own (services/figure_scene.py), removed afterwards. A panel whose picture maps
values linearly onto its width and height (the transfer-function editor) may carry its axes:
ticks along the bottom and left edges, and a color scale under it."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core.ticks import nice_ticks, tick_label
from .blender_data import Made, remove_made
from .figure_scene import FigureScene

PX = 0.001       # figure units per pixel of a panel


@dataclass
class PanelAxes:
    """What the panel's picture spans: ``x`` from its left to its right edge, ``y`` from its
    bottom to its top; ``scale``: (colors for t in [0, 1] as an (n, 3) function, the label at
    t = 0, the label at t = 1), drawn as a strip under the panel."""
    x: tuple | None = None
    y: tuple | None = None
    scale: tuple | None = None


def render_board(panels, path: str, dpi: float = 150.0) -> str:
    """``panels``: [(image (h, w, 4) display values, title, x label, y label or "") or the
    same with a :class:`PanelAxes` fifth]; one PNG at ``path``, the panels at their own pixel
    size."""
    made = Made()
    try:
        fig = FigureScene(made)
        gap, text = 90 * PX, 15 * PX                  # between panels (room for y labels and ticks); text size
        widths = [p[0].shape[1] * PX for p in panels]
        heights = [p[0].shape[0] * PX for p in panels]
        total = sum(widths) + gap * (len(panels) + 1)
        x = -total / 2 + gap
        below = 2.0 * text
        for i, (arr, title, xlabel, ylabel, *rest) in enumerate(panels):
            axes = rest[0] if rest else None
            w, h = widths[i], heights[i]
            cx = x + w / 2
            fig.picture(f"panel {i}", arr, cx, 0.0, w, h)
            fig.text(title, cx, h / 2 + 1.6 * text, text * 1.2)
            z_label, x_label = -h / 2 - 1.3 * text, cx - w / 2 - 1.2 * text
            if axes is not None:
                z_label, x_label = _ticks(fig, axes, cx, w, h, text)
            if xlabel:
                fig.text(xlabel, cx, z_label, text)
            if ylabel:
                fig.text(ylabel, x_label, 0.0, text, rotation=math.pi / 2)
            z_low = z_label - 0.7 * text
            if axes is not None and axes.scale is not None:
                z_low = _scale(fig, axes.scale, cx, z_label - 1.6 * text, min(w, 220 * PX), text)
            below = max(below, -z_low - h / 2)
            x += w + gap
        half = max(max(heights) / 2 + 2.6 * text, max(heights) / 2 + below + 0.6 * text)
        fig.camera(total, 2 * half, int(round(total / PX)), dpi, samples=4)
        return fig.render_still(path)
    finally:
        remove_made(made)


def _ticks(fig, axes: PanelAxes, cx, w, h, text) -> tuple[float, float]:
    """Tick marks and values along the panel's bottom (x) and left (y) edges; returns where
    the x label and the y label go."""
    z_label, x_label = -h / 2 - 1.3 * text, cx - w / 2 - 1.2 * text
    marks = []
    if axes.x is not None:
        lo, hi = axes.x
        ticks = [t for t in nice_ticks(lo, hi, 3, 7)[2] if lo - 1e-9 * abs(hi - lo) <= t <= hi + 1e-9 * abs(hi - lo)]
        for t in ticks:
            xt = cx - w / 2 + (t - lo) / (hi - lo) * w
            marks.append(((xt, -h / 2), (xt, -h / 2 - 0.35 * text)))
            fig.text(tick_label(t, ticks), xt, -h / 2 - 0.95 * text, text * 0.8)
        z_label = -h / 2 - 2.2 * text
    if axes.y is not None:
        lo, hi = axes.y
        ticks = [t for t in nice_ticks(lo, hi, 3, 6)[2] if lo - 1e-9 * abs(hi - lo) <= t <= hi + 1e-9 * abs(hi - lo)]
        for t in ticks:
            zt = -h / 2 + (t - lo) / (hi - lo) * h
            marks.append(((cx - w / 2, zt), (cx - w / 2 - 0.35 * text, zt)))
            fig.text(tick_label(t, ticks), cx - w / 2 - 0.5 * text, zt, text * 0.8, align="RIGHT")
        x_label = cx - w / 2 - 3.2 * text
    if marks:
        fig.lines("ticks", marks, 1.0 * PX)
    return z_label, x_label


def _scale(fig, scale, cx, z, width, text) -> float:
    """A color strip centred at (cx, z) with its end labels beside it; returns its lowest z."""
    colors, low, high = scale
    strip = np.clip(np.asarray(colors(np.linspace(0.0, 1.0, 256)), float), 0.0, 1.0)
    h = 0.7 * text
    fig.picture("color scale", np.repeat(strip[None], 4, axis=0), cx, z, width, h)
    fig.frame("color scale frame", cx - width / 2, z - h / 2, cx + width / 2, z + h / 2, 0.8 * PX)
    fig.text(low, cx - width / 2 - 0.4 * text, z, text * 0.8, align="RIGHT")
    fig.text(high, cx + width / 2 + 0.4 * text, z, text * 0.8, align="LEFT")
    return z - h / 2
