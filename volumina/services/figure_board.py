"""Labelled boards of picture arrays: each panel is an image (core/assess/draw.py output)
with a title and axis labels, laid out in a row on white paper and rendered in a figure
scene of its own (services/figure_scene.py), removed afterwards."""
from __future__ import annotations

import math

from .blender_data import Made, remove_made
from .figure_scene import FigureScene

PX = 0.001       # figure units per pixel of a panel


def render_board(panels, path: str, dpi: float = 150.0) -> str:
    """``panels``: [(image (h, w, 4) display values, title, x label, y label or "")]; one
    PNG at ``path``, the panels at their own pixel size."""
    made = Made()
    try:
        fig = FigureScene(made)
        gap, text = 70 * PX, 15 * PX                  # between panels (room for y labels); text size
        widths = [p[0].shape[1] * PX for p in panels]
        heights = [p[0].shape[0] * PX for p in panels]
        total = sum(widths) + gap * (len(panels) + 1)
        x = -total / 2 + gap
        for i, (arr, title, xlabel, ylabel) in enumerate(panels):
            w, h = widths[i], heights[i]
            cx = x + w / 2
            fig.picture(f"panel {i}", arr, cx, 0.0, w, h)
            fig.text(title, cx, h / 2 + 1.6 * text, text * 1.2)
            if xlabel:
                fig.text(xlabel, cx, -h / 2 - 1.3 * text, text)
            if ylabel:
                fig.text(ylabel, cx - w / 2 - 1.2 * text, 0.0, text, rotation=math.pi / 2)
            x += w + gap
        span_h = max(heights) + 6 * text
        fig.camera(total, span_h, int(round(total / PX)), dpi, samples=4)
        return fig.render_still(path)
    finally:
        remove_made(made)
