"""A color legend as a PNG of its own (Pillow), for a model written beside it (a slide, a
print, a page): the color bar of the values lo..hi, drawn as the model's colors (display
sRGB of the same linear colors), its ticks or class edges labelled below it, the quantity
and its unit above; dark ink on white, sized to read at a slide's or a page's width."""
from __future__ import annotations

import io

import numpy as np

from ..lazy import lazy_module
from .atomic import write_atomically
from .png import to_srgb8

Image = lazy_module("PIL.Image")
ImageDraw = lazy_module("PIL.ImageDraw")
ImageFont = lazy_module("PIL.ImageFont")

WIDTH, BAR_H, MARGIN, TEXT_PX = 1000, 70, 40, 30


def legend_image(colors_at, lo: float, hi: float, ticks, labels, caption: str) -> np.ndarray:
    """(h, w, 3) sRGB bytes: ``caption``, the bar (``colors_at(values)`` -> linear RGB, per
    column from lo at the left to hi at the right) and ``labels`` at ``ticks``."""
    font = ImageFont.load_default(size=TEXT_PX)
    height = MARGIN + TEXT_PX + 16 + BAR_H + 12 + TEXT_PX + MARGIN
    img = Image.new("RGB", (WIDTH, height), (255, 255, 255))
    draw = ImageDraw.Draw(img)
    draw.text((MARGIN, MARGIN), caption, fill=(32, 33, 36), font=font)
    x0, x1 = MARGIN + 20, WIDTH - MARGIN - 20
    top = MARGIN + TEXT_PX + 16
    columns = np.linspace(lo, hi, x1 - x0)
    bar = to_srgb8(np.asarray(colors_at(columns), float)[None])
    img.paste(Image.fromarray(np.repeat(bar, BAR_H, axis=0)), (x0, top))
    draw.rectangle((x0 - 1, top - 1, x1, top + BAR_H), outline=(90, 90, 90))
    for t, text in zip(ticks, labels):
        x = x0 + (float(t) - lo) / (hi - lo) * (x1 - x0 - 1)
        draw.line((x, top + BAR_H, x, top + BAR_H + 8), fill=(32, 33, 36), width=2)
        w = draw.textlength(str(text), font=font)
        draw.text((min(max(x - w / 2, 4), WIDTH - w - 4), top + BAR_H + 12), str(text), fill=(32, 33, 36), font=font)
    return np.asarray(img)


def legend_png(colors_at, lo: float, hi: float, ticks, labels, caption: str) -> bytes:
    """The legend_image as PNG bytes (for a page that inlines it)."""
    out = io.BytesIO()
    Image.fromarray(legend_image(colors_at, lo, hi, ticks, labels, caption)).save(out, format="PNG")
    return out.getvalue()


def write_legend_png(path: str, colors_at, lo: float, hi: float, ticks, labels, caption: str) -> str:
    """The legend_image at ``path`` (PNG), written atomically."""
    img = Image.fromarray(legend_image(colors_at, lo, hi, ticks, labels, caption))
    return write_atomically(path, lambda tmp: img.save(tmp, format="PNG", dpi=(150, 150)), ".png")
