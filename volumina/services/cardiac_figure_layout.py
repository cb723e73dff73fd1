"""What a cardiac figure prints besides the pictures: its title, the labels of the 3D LV and
the bull's-eye, the segment values or numbers, the legend; every text sized in points at the
printed size and legible on the figure's background.

Print: the figure is FIGURE_WIDTH units wide and prints ``size / dpi`` inches wide, so one
point is FIGURE_WIDTH / (72 x width) units; the title is 14 pt, labels 10 pt, the smallest
text (tick labels, segment numbers) 9 pt. The layout holds these sizes from MIN_PRINT_IN
inches up (narrower figures are refused: their labels would overlap).

Legibility: text on the paper is the paper's ink (dark on light, light on dark); text on a
plate (the segment numbers' discs) is dark on the plate; a segment's value is black or white,
whichever contrasts more with the segment's color (WCAG 2 contrast ratio). On a transparent
figure every label stands on a paper-colored plate, so it reads on any page or slide.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from mathutils import Vector

from ..core.cardiac import colormap
from ..core.cardiac.geometry import slice_bands
from ..core.cardiac.parameters import CLINICAL_SCALES
from ..core.errors import VoluminaError
from ..core.ticks import as_printed, edge_label, nice_ticks, printed_decimals, tick_label
from .figure_scene import INK, PAPER, contrast_ratio, emission, is_dark

FIGURE_WIDTH = 2.0                   # figure units; the frame is 2 x 1
TITLE_PT, LABEL_PT, SMALL_PT, VALUE_PT = 14.0, 10.0, 9.0, 10.5
MIN_PRINT_IN = 6.5
BULL_X, BULL_Z, BULL_R = 0.1, -0.06, 0.3
LEGEND_X, LEGEND_Z0, LEGEND_Z1, LEGEND_W = 0.62, -0.33, 0.22, 0.035
CHAR_W = 0.55          # a character's mean width in sizes of its font (the figure's sans serif)
LABELS_MAX = 12                      # class edges labelled one by one; more: every other one (both ends kept)


@dataclass(frozen=True)
class Print:
    """The printed size: ``width_in`` inches wide; ``pt`` figure units per point."""
    width_in: float

    @property
    def pt(self) -> float:
        return FIGURE_WIDTH / (72.0 * self.width_in)

    def size(self, points: float) -> float:
        return points * self.pt


def print_of(size: int, dpi: float) -> Print:
    """The printed size of a figure ``size`` pixels wide at ``dpi``, or a clear error when
    its labels cannot fit at 9 pt or more."""
    width = size / float(dpi)
    if width < MIN_PRINT_IN - 1e-9:
        need = math.ceil(MIN_PRINT_IN * dpi)
        raise VoluminaError(f"a cardiac figure {size} px wide at {dpi:g} dpi prints {width:.1f} in "
                            f"({width * 2.54:.1f} cm) wide; its labels need at least {MIN_PRINT_IN:g} in at 9 pt: "
                            f"give --size {need} or more, or --dpi {math.floor(size / MIN_PRINT_IN)} or less")
    return Print(width)


def ink_on(rgb) -> tuple:
    """Black or white text on ``rgb``: whichever contrasts more (linear RGB)."""
    return INK if contrast_ratio(INK, rgb) >= contrast_ratio(PAPER, rgb) else PAPER


def _bounds(obj) -> tuple:
    """(x0, z0, x1, z1) of an evaluated text object on the figure."""
    corners = np.array([obj.matrix_world @ Vector(c) for c in obj.bound_box])
    return (float(corners[:, 0].min()), float(corners[:, 2].min()), float(corners[:, 0].max()),
            float(corners[:, 2].max()))


class Labels:
    """Text for one figure: sizes from its Print, plates on transparent figures, the ink
    of each kind of place (paper, plate, a colored segment)."""

    def __init__(self, fig, pr: Print, transparent: bool, background):
        self.fig, self.pr, self.transparent = fig, pr, transparent
        self.fig_dark = is_dark(background) and not transparent
        self.paper_rgb = PAPER if transparent else tuple(background[:3])
        self.dark = emission("Volumina figure dark ink", INK, fig.made)
        self.light = emission("Volumina figure light ink", PAPER, fig.made)
        self.placed = []            # (text, x, z, size, ink linear RGB, under linear RGB, align): for checks
        self.objects = []           # their text objects
        self.plates = []            # (text object, size) still to get a plate (transparent figures)

    def text(self, body, x, z, points, align="CENTER", mat=None, ink=None, under=None):
        size = self.pr.size(points)
        plate = self.transparent and under is None
        if plate:                                   # on a white plate, fitted to the text (make_plates)
            under = PAPER
        obj = self.fig.text(body, x, z, size, align=align, mat=mat)
        self.placed.append((body, x, z, size, ink, under, align))
        self.objects.append(obj)
        if plate:
            self.plates.append((obj, size))
        return obj

    def make_plates(self) -> None:
        """The white plates under the texts of a transparent figure, each its text's measured
        bounds and a margin of a third of its size (a long subtitle's plate ends near its
        last letter, not at the figure's edges)."""
        if not self.plates:
            return
        self.fig.scene.view_layers[0].update()
        for obj, size in self.plates:
            x0, z0, x1, z1 = _bounds(obj)
            m = 0.3 * size
            self.fig.quads("label plate", [[(x0 - m, z0 - m), (x1 + m, z0 - m), (x1 + m, z1 + m), (x0 - m, z1 + m)]],
                           self.fig.paper, y=-0.0045)
        self.plates = []

    def boxes(self) -> list:
        """[(text, (x0, z0, x1, z1))] each text takes on the figure, measured (its curve's
        bounds as Blender lays the font out): for checking that nothing collides."""
        self.make_plates()
        self.fig.scene.view_layers[0].update()
        return [(body, _bounds(obj)) for (body, *_), obj in zip(self.placed, self.objects)]

    def on_paper(self, body, x, z, points, align="CENTER", grey=False):
        """Text on the figure's paper (its ink; grey for secondary text)."""
        if self.transparent:              # on its plate: dark ink
            self.text(body, x, z, points, align, self.dark, ink=INK)
            return
        mat = self.fig.grey if grey else self.fig.ink
        ink = self.fig.grey_rgb if grey else self.fig.ink_rgb
        self.text(body, x, z, points, align, mat, ink=ink, under=self.paper_rgb)


# --- title ------------------------------------------------------------------------------------

CYCLE_PARAMETERS = ("thickening", "mmt", "speed")


def when_text(info, parameter, animated: bool = False) -> str:
    """Which phases a parameter's values are from, with the phase numbers."""
    ed, es, ph = info.get("ed"), info.get("es"), info.get("phase", 0)
    if parameter in ("percent", "strain") and ed is not None and es is not None:
        return f"end-diastole (phase {ed + 1}) to end-systole (phase {es + 1})"
    if parameter in CYCLE_PARAMETERS or animated:
        return f"over the cardiac cycle ({info.get('phases', 1)} phases)"
    name = "end-diastole" if ph == ed else "end-systole" if ph == es else "phase"
    return f"at {name} (phase {ph + 1})" if name != "phase" else f"at phase {ph + 1}"


def study_label(info, title: str | None, show_patient: bool) -> str:
    """The study's name on a figure: ``title``, else its description, else what it is;
    never the patient's name or ID unless ``show_patient``."""
    if title:
        label = title
    elif info.get("description"):
        label = info["description"]
    elif info.get("source") == "phantom":
        label = "Synthetic left ventricle (phantom)"
    else:
        label = f"{info.get('modality') or 'Cardiac'} short-axis study, {len(info.get('rings', []))} slices"
    if show_patient and info.get("patient"):
        label += f"  ·  {info['patient']}"
    return label


def shown_unit(term, info) -> tuple[str, float]:
    """(unit, factor) a parameter's values are shown in: a moment of maximum thickness in ms
    (phases x the study's phase interval) when the study has times, else its own unit."""
    if term.unit == "phases" and info.get("phase_ms"):
        return "ms", float(info["phase_ms"])
    return term.unit, 1.0


SHORT_LABELS = {"mmt": "peak time", "percent": "thickening"}     # a lens legend's narrow column


def title(labels: Labels, info, parameter, term, o, septum_side: str):
    unit = shown_unit(term, info)[0]
    labels.on_paper(f"{term.label} ({unit}), {when_text(info, parameter, bool(o.animate))}", 0.0, 0.43,
                    TITLE_PT)
    labels.on_paper(f"{study_label(info, o.title, o.show_patient)}  ·  left: seen from the front, septum at "
                    f"{septum_side}  ·  right: the 17 AHA segments seen from the apex", 0.0, 0.37, SMALL_PT,
                    grey=True)


# --- the 3D LV --------------------------------------------------------------------------------

def lv_labels(labels: Labels, rim, apex_xz, septum_xz, septum_left: bool):
    """Septum above its line's top end, Base beside the rim on the other side, Apex below
    the dome's tip. ``rim``: (x min, x max, top z) of the base rim."""
    pt = labels.pr.pt
    x0, x1, top = rim
    labels.on_paper("Septum", septum_xz[0], top + 1.3 * LABEL_PT * pt, LABEL_PT)
    if septum_left:
        labels.on_paper("Base", x1 + 0.8 * LABEL_PT * pt, top, LABEL_PT, align="LEFT", grey=True)
    else:
        labels.on_paper("Base", x0 - 0.8 * LABEL_PT * pt, top, LABEL_PT, align="RIGHT", grey=True)
    labels.on_paper("Apex", apex_xz[0], apex_xz[1] - 1.8 * LABEL_PT * pt, LABEL_PT, grey=True)


# --- the bull's-eye ---------------------------------------------------------------------------

def _circle(cx, cz, r, n=180):
    a = np.linspace(0, 2 * np.pi, n + 1)
    pts = np.stack([cx + r * np.cos(a), cz + r * np.sin(a)], axis=1)
    return list(zip(pts[:-1], pts[1:]))


def segment_places(rings):
    """{segment: (x, z, room up-down, room across, ring's outer and inner radius)} where each
    AHA segment's label goes on the
    bull's-eye (base outside, apex at the centre; anterior at the top, septum left), and the
    grid's lines."""
    r, cx, cz = BULL_R, BULL_X, BULL_Z
    bands = slice_bands(rings, r)                         # slice s spans bands[s] (outer, inner)
    spans = {}
    for s, ring in enumerate(rings):
        hi_r, lo_r = bands[s]
        a, b = spans.get(ring, (hi_r, lo_r))
        spans[ring] = (max(a, hi_r), min(b, lo_r))
    places, segs = {}, list(_circle(cx, cz, r))
    for ring, (outer, inner) in spans.items():
        segs += _circle(cx, cz, outer) if outer < r - 1e-9 else []      # (a ring outside it may be empty)
        if ring < 3:
            segs += _circle(cx, cz, inner)
            for deg in (range(0, 360, 60) if ring < 2 else range(45, 360, 90)):
                a = math.radians(deg)
                segs.append(((cx + inner * math.cos(a), cz + inner * math.sin(a)),
                             (cx + outer * math.cos(a), cz + outer * math.sin(a))))
        disc = inner <= 1e-9                  # the innermost ring reaches the centre (no apex cap)
        mid = 0.58 * outer if disc else (outer + inner) / 2     # (a disc's quarters: off the crossing lines)
        numbers = ([(1 + 6 * ring + i, 90 + 60 * i) for i in range(6)] if ring < 2 else
                   [(13, 90), (14, 180), (15, 270), (16, 0)] if ring == 2 else [(17, None)])
        for number, deg in numbers:
            x, z = (cx, cz) if deg is None else (cx + mid * math.cos(math.radians(deg)),
                                                 cz + mid * math.sin(math.radians(deg)))
            # room across and up-down: a ring's depth runs radially and its arc round, so a
            # segment at the top has its arc across and its depth up-down, at the side the reverse
            if deg is None:
                across = updown = 2 * outer
            elif disc:
                across = updown = 1.16 * outer        # (a quarter's chord at 0.58 of the radius: 2 tan 45 x 0.58)
            else:
                depth, arc = outer - inner, mid * math.radians(60 if ring < 2 else 90)
                c, s_ = abs(math.cos(math.radians(deg))), abs(math.sin(math.radians(deg)))
                across, updown = c * depth + s_ * arc, c * arc + s_ * depth
            places[number] = (x, z, updown, across, outer, inner)
    return places, segs


def value_text(v: float, lo: float, hi: float) -> str:
    """A segment's value with the decimals its range needs (23 %, 7.4 mm, 0.85)."""
    if not np.isfinite(v):
        return "n/a"
    return f"{float(as_printed(v, lo, hi)):.{printed_decimals(lo, hi)}f}"




def inside_ring(x: float, z: float, w: float, h: float, outer: float, inner: float) -> float | None:
    """``x`` moved sideways (as little as it takes) so that a w x h box centred at (x, z)
    (from the bull's-eye's centre) lies between the ring's circles at its top and bottom
    rows; None when it cannot fit there."""
    lo, hi = -np.inf, np.inf
    for zz in (z - h / 2, z + h / 2):
        if abs(zz) >= outer:
            return None
        reach = math.sqrt(outer * outer - zz * zz)
        if abs(zz) < inner:                      # the row crosses the inner circle: keep to x's side of it
            gap = math.sqrt(inner * inner - zz * zz)
            a, b = (gap, reach) if x > 0 else (-reach, -gap)
        else:
            a, b = -reach, reach
        lo, hi = max(lo, a + w / 2), min(hi, b - w / 2)
    return min(max(x, lo), hi) if lo <= hi else None


def side_by_side(x: float, value: str, number: str, pt: float) -> tuple[float, float]:
    """Centres of a segment's value and its number on one line centred at ``x``, a small
    gap between them."""
    wv, wn, gap = CHAR_W * VALUE_PT * pt * len(value), CHAR_W * SMALL_PT * pt * len(number), 0.35 * VALUE_PT * pt
    left = x - (wv + gap + wn) / 2
    return left + wv / 2, left + wv + gap + wn / 2


def bullseye_labels(labels: Labels, info, grid: bool, values=None, colors=None, lo=0.0, hi=1.0) -> dict:
    """The walls' names round the plot, the AHA grid, and in each segment its value (segment
    mode: ``values`` {segment: value}, ``colors`` {segment: linear RGB under it}) with its
    number under it, or (continuous mode) its number on a small plate. Returns {segment:
    (value text object, number text object or None)} of segment mode (an animation
    rewrites them frame by frame)."""
    fig, pt = labels.fig, labels.pr.pt
    r, cx, cz = BULL_R, BULL_X, BULL_Z
    gap = 0.9 * LABEL_PT * pt
    for body, x, z, align in (("Anterior", cx, cz + r + gap + 0.3 * LABEL_PT * pt, "CENTER"),
                              ("Inferior", cx, cz - r - gap - 0.3 * LABEL_PT * pt, "CENTER"),
                              ("Septal", cx - r - gap, cz, "RIGHT"), ("Lateral", cx + r + gap, cz, "LEFT")):
        labels.on_paper(body, x, z, LABEL_PT, align=align, grey=True)
    texts = {}
    if not grid:
        return texts
    places, segs = segment_places(info["rings"])
    for number, (x, z, updown, _across, outer, inner) in places.items():
        if values is not None:
            under = colors.get(number, (0.5, 0.5, 0.5))
            ink = ink_on(under)
            mat = labels.dark if ink == INK else labels.light
            shown = value_text(values.get(number, float("nan")), lo, hi)
            if updown > 2.6 * VALUE_PT * pt:                          # the number under the value
                zv, zn = z + 0.55 * VALUE_PT * pt, z - 0.75 * VALUE_PT * pt
                # a wide value at a ring's side: moved off its circles, at 9 pt when 10.5 cannot fit
                size = VALUE_PT
                for size in (VALUE_PT, SMALL_PT):
                    w = CHAR_W * size * pt * len(shown)
                    xv = inside_ring(x - cx, zv - cz, w, 1.1 * size * pt, outer, inner)
                    if xv is not None:
                        break
                xv = x if xv is None else xv + cx
                xn = inside_ring(x - cx, zn - cz, CHAR_W * SMALL_PT * pt * len(str(number)), 1.1 * SMALL_PT * pt,
                                 outer, inner)
                value = labels.text(shown, xv, zv, size, mat=mat, ink=ink, under=under)
                label = labels.text(str(number), x if xn is None else xn + cx, zn, SMALL_PT, mat=mat, ink=ink,
                                    under=under)
            else:                   # no room up and down (a ring's top and bottom): the number beside it
                xv, xn = side_by_side(x, shown, str(number), pt)
                value = labels.text(shown, xv, z, VALUE_PT, mat=mat, ink=ink, under=under)
                label = labels.text(str(number), xn, z - 0.08 * VALUE_PT * pt, SMALL_PT, mat=mat, ink=ink,
                                    under=under)
            texts[number] = (value, label)
        else:
            fig.disc("segment number plate", x, z, 0.75 * SMALL_PT * pt)
            labels.text(str(number), x, z - 0.05 * SMALL_PT * pt, SMALL_PT, mat=labels.dark, ink=INK, under=PAPER)
    fig.lines("AHA grid", segs, 0.9 * pt, labels.dark if not labels.fig_dark else labels.light)
    return texts


# --- the legend -------------------------------------------------------------------------------

def figure_range(ranges: dict, parameter: str, o) -> tuple[float, float]:
    """The values a figure's colors span for ``parameter``: ``o.scale`` ((lo, hi), or
    'clinical': core/cardiac/parameters.py CLINICAL_SCALES), else the LV's data range,
    widened to round class edges for a discrete mapping (colormap.display_range)."""
    scale = getattr(o, "scale", None)
    if scale == "clinical":
        scale = CLINICAL_SCALES[parameter]
    return colormap.display_range(tuple(ranges[parameter]), o.mapping, o.steps, scale)


def legend_ticks(lo: float, hi: float, o, factor: float = 1.0) -> tuple[list, list]:
    """(values, labels) along a legend: the class edges of a discrete mapping (every one up to
    LABELS_MAX classes, else every other, both ends kept), else nice ticks within [lo, hi];
    labelled in values x ``factor`` (phases shown in ms), nice in those."""
    if factor != 1.0:
        shown, texts = legend_ticks(lo * factor, hi * factor, o)
        return [t / factor for t in shown], texts
    if o.mapping == "discrete":
        edges = [lo + (hi - lo) * i / o.steps for i in range(o.steps + 1)]
        shown = edges if o.steps <= LABELS_MAX else [e for i, e in enumerate(edges) if i % 2 == 0 or i == o.steps]
        return shown, [edge_label(e, edges) for e in shown]
    ticks = [t for t in nice_ticks(lo, hi, 4, 8)[2] if lo - 1e-9 <= t <= hi + 1e-9]
    return ticks, [tick_label(t, ticks) for t in ticks]


def legend_colors(lo, hi, o, shown) -> list:
    """The colors the legend's classes (discrete) or ticks (continuous) are drawn in."""
    if o.mapping == "discrete":
        mids = [lo + (hi - lo) * (i + 0.5) / o.steps for i in range(o.steps)]
        return colormap.colors(np.array(mids), lo, hi, o.color_range, "discrete", o.steps).tolist()
    return colormap.colors(np.array(shown), lo, hi, o.color_range, o.mapping, o.steps).tolist()


def phase_label(info, phase: int) -> str:
    """An animation frame's phase and its time: 'phase 7 of 20 · 245 ms' (ms when known)."""
    times = info.get("times_ms")
    when = f"  ·  {times[phase]:.0f} ms" if times and 0 <= phase < len(times) and np.isfinite(times[phase]) else ""
    name = " (end-diastole)" if phase == info.get("ed") else " (end-systole)" if phase == info.get("es") else ""
    return f"phase {phase + 1} of {info.get('phases', 1)}{name}{when}"
