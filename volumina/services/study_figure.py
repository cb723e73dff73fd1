"""A figure of a study for teaching and print: several views of it (front, left, top or
any of core.anatomy.VIEWS), each rendered by the chosen engine through an orthographic
camera at one shared scale, with the anatomical letters at the image edges, a scale bar
in mm, the transfer function's color bar with value ticks and unit, a title and a
caption, on white paper by default, at a size and DPI for print.

The views are rendered through services/render.py (the same road as ``render``) with a
camera made for them; the scene's camera and render settings are put back afterwards and
the figure is composed in a scene of its own (services/figure_scene.py).
"""
from __future__ import annotations

import os
import tempfile
import textwrap
from dataclasses import dataclass

import bpy
import numpy as np
from mathutils import Matrix, Vector

from ..core.anatomy import DEFAULT_VIEWS, VIEWS, edge_letters, view_axes
from ..core.channels import channel_field, to_linear
from ..core.engines import ENGINES
from ..core.errors import VoluminaError
from ..core.io.png import to_srgb8
from ..core.labels import LABELS_FIELD, default_color
from ..core.thumbnail import visible_structures
from ..core.ticks import nice_ticks, scale_bar_length, tick_label
from ..core.transfer import TransferFunction1D
from ..core.transfer_tree import components
from ..core.volume import true_length
from ..shaders.looks import LOOKS
from ..shaders.render_presets import QUALITY, fit_eevee_range
from .blender_data import Made, remove_made
from .figure_scene import FigureScene, emission
from .framing import study_corners
from .render import check_output, render_study
from .study import Study

FIGURE_CAMERA = "Volumina Figure Camera"
MARGIN = 1.12           # the views' shared width over the study's widest projected extent
PX = 0.001              # figure units per pixel


@dataclass
class StudyFigureOptions:
    """What a study figure shows and how it is printed."""
    views: tuple = DEFAULT_VIEWS
    engine: str = "cycles"
    quality: str = "preview"
    look: str | None = None          # None: cinematic for final quality, else the scene's look
    size: int = 384                  # pixels per view
    samples: int = 0                 # 0: the quality's own
    dpi: float = 300.0
    title: str | None = None         # None: the study's name
    caption: str | None = None       # None: what was rendered, how
    background: tuple = (1.0, 1.0, 1.0)
    transparent: bool = False
    color_bar: bool = True
    scale_bar: bool = True
    letters: bool = True


@dataclass
class StudyFigure:
    """What was drawn: the PNG, and per view its name, edge letters ({'left', 'right',
    'top', 'bottom'}) and pixel box (x0, y0, x1, y1) in the figure (rows from the top);
    the scale (mm per view pixel) and the scale bar's length in mm."""
    path: str
    views: list
    mm_per_px: float
    scale_bar_mm: float | None = None


def check_options(o: StudyFigureOptions) -> None:
    """Every choice valid, before anything is rendered (one message naming the choices)."""
    if not o.views:
        raise VoluminaError(f"a figure needs at least one view; choose from {', '.join(VIEWS)}")
    for v in o.views:
        VIEWS[v]
    ENGINES[o.engine]
    QUALITY[o.quality]
    if o.look is not None:
        LOOKS[o.look]
    if not 32 <= int(o.size) <= 4096:
        raise VoluminaError(f"the view size {o.size} is out of range (32 to 4096 pixels per view)")
    if not 30 <= float(o.dpi) <= 2400:
        raise VoluminaError(f"--dpi {o.dpi} is out of range (30 to 2400)")


class _kept_scene:
    """The scene's camera, render output and Volumina render settings, put back on exit;
    the figure's camera removed."""

    FIELDS = ("look", "background", "transparent")

    def __init__(self, scene):
        self.scene = scene

    def __enter__(self):
        s, r = self.scene, self.scene.render
        self.camera = s.camera
        self.render = (r.engine, r.resolution_x, r.resolution_y, r.resolution_percentage, r.filepath,
                       r.film_transparent)
        self.settings = {f: getattr(s.volumina_render, f) for f in self.FIELDS}
        self.settings["background"] = tuple(self.settings["background"])
        return self

    def __exit__(self, *exc):
        s, r = self.scene, self.scene.render
        s.camera = self.camera
        (r.engine, r.resolution_x, r.resolution_y, r.resolution_percentage, r.filepath,
         r.film_transparent) = self.render
        for f, v in self.settings.items():
            setattr(s.volumina_render, f, v)
        cam = bpy.data.objects.get(FIGURE_CAMERA)
        if cam is not None:
            data = cam.data
            bpy.data.objects.remove(cam)
            bpy.data.cameras.remove(data)
        return False


def _figure_camera(scene):
    cam = bpy.data.objects.get(FIGURE_CAMERA)
    if cam is None:
        cam = bpy.data.objects.new(FIGURE_CAMERA, bpy.data.cameras.new(FIGURE_CAMERA))
        scene.collection.objects.link(cam)
    cam.data.type, cam.data.sensor_fit = "ORTHO", "AUTO"
    scene.camera = cam
    return cam


def view_camera(scene, study: Study, view: str, width_units: float):
    """Aim the figure's orthographic camera at the study from ``view``, ``width_units``
    (Blender units) across. Returns (camera, near, far, right, up) with right and up the
    image's directions in the study's own frame (LPS)."""
    right, up, towards = view_axes(view)
    rot = study.obj.matrix_world.to_3x3().normalized()
    w_right, w_up, w_towards = (rot @ Vector(v) for v in (right, up, towards))
    corners = study_corners(study.obj)
    centre = Vector(corners.mean(axis=0))
    radius = float(np.linalg.norm(corners - np.array(centre), axis=1).max())
    distance = 3.0 * radius
    cam = _figure_camera(scene)
    frame = Matrix((w_right, w_up, w_towards)).transposed().to_4x4()
    cam.matrix_world = Matrix.Translation(centre + w_towards * distance) @ frame
    cam.data.ortho_scale = width_units
    # tight clipping: EEVEE spreads an orthographic camera's volume slices linearly
    # between the clip distances, so a wide range leaves few slices in the study
    cam.data.clip_start, cam.data.clip_end = (distance - radius) * 0.98, (distance + radius) * 1.02
    return cam, distance - radius, distance + radius, right, up


def shared_width(study: Study, views) -> float:
    """The orthographic width (Blender units) that fits the study in every view."""
    corners = study_corners(study.obj)
    rot = np.array(study.obj.matrix_world.to_3x3().normalized())
    widest = 0.0
    for view in views:
        right, up, _ = view_axes(view)
        for axis in (rot @ right, rot @ up):
            p = corners @ axis
            widest = max(widest, float(p.max() - p.min()))
    return widest * MARGIN


def color_bar_function(study: Study) -> tuple[TransferFunction1D | None, str]:
    """The 1D function a color bar shows, and what it maps: the study's preset, or a
    tree's first component on the data value."""
    tree = study.tree
    if tree is None:
        return study.preset_tf(), "value"
    if study.channels:             # channels show in their own colors (the legend names them), not a bar
        return None, ""
    for node in components(tree):
        if node["field"] == "scalar":
            return TransferFunction1D.from_dict(node["tf"]), "value"
    return None, ""


LEGEND_MAX = 12        # structures a figure's legend lists at most (the rest are counted)


def structure_legend(study: Study, views) -> list:
    """[(name, linear RGB, visible mm^2)] of the structures a figure of a labelled study shows
    (its tree colors the atlas: the labels preset), the most visible first, at most
    LEGEND_MAX, then ('and N more', None, 0) when more are seen; [] otherwise."""
    tree = study.tree
    if tree is None or not study.atlas or LABELS_FIELD not in {n["field"] for n in components(tree)}:
        return []
    volume = study.volume()
    area = visible_structures(volume, views)
    table = volume.atlas.table
    shown = sorted((n for n in area if n in table), key=lambda n: -area[n])
    entries = [(table[n].name, table[n].color if table[n].color is not None else default_color(n), area[n])
               for n in shown[:LEGEND_MAX]]
    if len(shown) > LEGEND_MAX:
        entries.append((f"and {len(shown) - LEGEND_MAX} more", None, 0.0))
    return entries


def channel_legend(study: Study) -> list:
    """[(name, linear RGB, 1)] of the channels a figure of a multichannel study shows (the
    visible ones, in their colors); [] for a color study (its colors are its voxels') or
    when its classification is no longer its channels'."""
    tree = study.tree
    if not study.channels or study.true_color or tree is None:
        return []
    fields = {n["field"] for n in components(tree)}
    return [(c["name"], to_linear(c["color"]), 1.0) for k, c in enumerate(study.channels)
            if c.get("visible", True) and channel_field(k) in fields]


def _legend(fig, entries, width, z_top, text) -> float:
    """Swatches and names of ``entries`` (structure_legend) in rows of up to four columns,
    each as wide as the longest name needs, centred under the views; returns the lowest z
    used."""
    columns = min(4, len(entries))
    col_w = min(width / columns, (max(len(name) for name, _, _ in entries) * 0.55 + 3.0) * text * 0.85)
    row_h = 1.6 * text
    z = z_top
    left = -columns * col_w / 2
    for k, (name, rgb, _) in enumerate(entries):
        col, row = k % columns, k // columns
        x = left + col * col_w
        z = z_top - row * row_h
        if rgb is not None:
            mat = emission(f"Volumina legend {name}", tuple(float(c) for c in rgb), fig.made)
            s = 0.8 * text
            fig.quads(f"legend swatch {k}", [[(x, z - s / 2), (x + s, z - s / 2), (x + s, z + s / 2),
                                             (x, z + s / 2)]], mat)
            fig.frame(f"legend swatch frame {k}", x, z - s / 2, x + s, z + s / 2, 0.6 * PX, fig.grey)
        fig.text(name, x + 1.3 * text, z, text * 0.85, align="LEFT", mat=None if rgb is not None else fig.grey)
    return z - row_h / 2


def value_axis(study: Study) -> str:
    s = study.settings
    if s.modality == "CT" or s.unit == "HU":
        return "CT value (HU)"
    return f"{s.modality + ' ' if s.modality else ''}value{f' ({s.unit})' if s.unit else ''}"


def bar_range(tf: TransferFunction1D, domain) -> tuple[float, float]:
    """The values worth showing: where the function is visible (opacity above 1 % of its
    largest), a little wider, within the study's values."""
    lo_d, hi_d = float(domain[0]), float(domain[1])
    xs = np.linspace(lo_d, hi_d, 2048)
    a = tf.opacity(xs)
    seen = np.nonzero(a > 0.01 * max(float(a.max()), 1e-9))[0]
    if len(seen) == 0:
        return lo_d, hi_d
    lo, hi = xs[seen[0]], xs[seen[-1]]
    pad = 0.08 * (hi - lo)
    return max(lo_d, lo - pad), min(hi_d, hi + pad)


def study_figure(context, out: str, options: StudyFigureOptions | None = None,
                 study: Study | None = None, progress=None) -> StudyFigure:
    """Render the figure of the active study (or ``study``) to the PNG ``out``; ``progress``,
    when given, is told (a sentence) as each view starts: a final-quality figure takes minutes."""
    o = options or StudyFigureOptions()
    check_options(o)
    out = check_output(out)
    study = study or Study.require(context)
    scene = context.scene
    look = o.look or ("cinematic" if o.quality == "final" else scene.volumina_render.look)
    context.view_layer.update()
    width = shared_width(study, o.views)
    mm_per_px = width / study.units_per_mm / int(o.size)
    views = []
    with tempfile.TemporaryDirectory(prefix="volumina-figure-") as tmp, _kept_scene(scene):
        settings = scene.volumina_render
        # views are rendered on a transparent film and laid over the figure's paper, so the
        # background is the paper's whatever the look's view transform does to colors
        settings.look, settings.background, settings.transparent = look, tuple(o.background), True
        for i, view in enumerate(o.views):
            if progress:
                progress(f"figure: the {view} view ({i + 1} of {len(o.views)}, {o.engine}, {o.quality})")
            _, near, far, right, up = view_camera(scene, study, view, width)
            fit_eevee_range(scene, near, far)
            path = render_study(context, os.path.join(tmp, f"{view}.png"), o.engine, int(o.size), o.samples,
                                o.quality, frame=False, study=study)
            views.append((view, path, edge_letters(right, up)))
        return _compose(study, o, look, views, mm_per_px, out)


def _compose(study: Study, o: StudyFigureOptions, look: str, views, mm_per_px: float, out: str) -> StudyFigure:
    made = Made()
    try:
        fig = FigureScene(made, o.background, o.transparent, "Volumina study figure")
        size = int(o.size) * PX
        text = max(14, int(o.size) // 18) * PX        # letter and label size
        gap = 3.6 * text
        total = len(views) * size + (len(views) + 1) * gap
        top = size / 2 + 2.2 * text                     # the view names' line
        x = -total / 2 + gap
        boxes = []
        for view, path, letters in views:
            cx = x + size / 2
            boxes.append((view, letters, cx - size / 2, size / 2))
            fig.picture(f"view {view}", path, cx, 0.0, size, size)
            fig.frame(f"view frame {view}", cx - size / 2, -size / 2, cx + size / 2, size / 2, 0.6 * PX,
                      fig.grey)
            fig.text(VIEWS[view].label, cx, top, text * 1.05)
            if o.letters:
                fig.text(letters["left"], cx - size / 2 - 0.9 * text, 0.0, text)
                fig.text(letters["right"], cx + size / 2 + 0.9 * text, 0.0, text)
                fig.text(letters["top"], cx, size / 2 + 0.8 * text, text)
                fig.text(letters["bottom"], cx, -size / 2 - 0.8 * text, text)
            x += size + gap
        bottom = -size / 2 - 2.2 * text
        bar_mm = None
        if o.scale_bar:
            bottom, bar_mm = _scale_bar(fig, -total / 2 + gap, bottom, size, mm_per_px, text,
                                        study.settings.length_scale or 1.0)
        legend = (structure_legend(study, [v for v, _, _ in views]) or channel_legend(study)) if o.color_bar else []
        tf, _ = color_bar_function(study) if o.color_bar and not legend else (None, "")
        if legend:
            bottom = _legend(fig, legend, total - 2 * gap, bottom - 1.2 * text, text)
        elif tf is not None:
            bottom = _color_bar(fig, tf, study, min(total * 0.6, 900 * PX), bottom - 1.5 * text, text)
        title = study.name if o.title is None else o.title
        fig.text(title, 0.0, top + 2.6 * text, text * 1.5)
        caption = _default_caption(study, o, look) if o.caption is None else o.caption
        if caption:
            per_line = max(20, int(total / (0.5 * text * 0.9)))       # characters that fit the width
            lines = [w for part in caption.splitlines() for w in (textwrap.wrap(part, per_line) or [""])]
            for line in lines:
                bottom -= 1.6 * text
                fig.text(line, 0.0, bottom, text * 0.9, mat=fig.grey)
        height_top, height_bottom = top + 4.0 * text, bottom - 1.4 * text
        fig.camera(total, height_top - height_bottom, int(round(total / PX)), o.dpi,
                   centre=(0.0, (height_top + height_bottom) / 2), samples=8)
        n = int(o.size)
        placed = [{"view": view, "letters": letters,
                   "box": (int(round((x0 + total / 2) / PX)), int(round((height_top - z0) / PX)),
                           int(round((x0 + total / 2) / PX)) + n, int(round((height_top - z0) / PX)) + n)}
                  for view, letters, x0, z0 in boxes]
        return StudyFigure(fig.render_still(out), placed, mm_per_px, bar_mm)
    finally:
        remove_made(made)


def _scale_bar(fig, x0, z, size, mm_per_px, text, magnified: float = 1.0) -> tuple[float, float]:
    """A bar under the first view, its length a nice number in the study's true unit (a
    study shown ``magnified`` times enlarged gets its true length: '20 nm'); returns the
    lowest z used and the length in scene mm."""
    view_true = size / PX * mm_per_px / magnified
    true_mm = scale_bar_length(view_true, 0.3)
    length_mm = true_mm * magnified
    length = length_mm / mm_per_px * PX
    h = 0.35 * text
    fig.quads("scale bar", [[(x0, z - h), (x0 + length, z - h), (x0 + length, z), (x0, z)]])
    fig.text(true_length(true_mm), x0 + length + 0.4 * text, z - h / 2, text * 0.9, align="LEFT")
    return z - h, length_mm


def _color_bar(fig, tf: TransferFunction1D, study: Study, width, z_top, text) -> float:
    """The function's colors over the values it shows (the strip), its opacity as a line
    above it, value ticks and the axis name below; returns the lowest z used."""
    lo, hi = bar_range(tf, study.domain)
    ticks = [t for t in nice_ticks(lo, hi, 4, 7)[2] if lo - 1e-9 <= t <= hi + 1e-9]
    n = 256
    values = np.linspace(lo, hi, n)
    strip = to_srgb8(tf.color(values).reshape(1, n, 3)).astype(np.float32) / 255.0
    a = tf.opacity(values)
    a_max = float(a.max())
    a = a / max(a_max, 1e-9)
    x0, x1 = -width / 2, width / 2
    strip_h, curve_h = 1.0 * text, 2.2 * text
    z_strip = z_top - curve_h - 0.3 * text
    fig.picture("color bar", np.repeat(strip, 4, axis=0), 0.0, z_strip - strip_h / 2, width, strip_h)
    fig.frame("color bar frame", x0, z_strip - strip_h, x1, z_strip, 0.8 * PX)
    xs = x0 + (values - lo) / (hi - lo) * width
    zs = z_strip + 0.2 * text + a * (curve_h - 0.2 * text)
    fig.lines("opacity curve", list(zip(zip(xs[:-1], zs[:-1]), zip(xs[1:], zs[1:]))), 1.2 * PX, fig.grey)
    fig.text("opacity", x0 - 0.4 * text, z_strip + curve_h / 2, text * 0.8, align="RIGHT", mat=fig.grey)
    # the curve's scale at its right end: 0 at its foot, the function's largest opacity at its top
    for label, z in (("0", z_strip + 0.2 * text), (f"{a_max:.2g}", z_strip + curve_h)):
        fig.text(label, x1 + 0.4 * text, z, text * 0.7, align="LEFT", mat=fig.grey)
    z_tick = z_strip - strip_h
    marks = []
    for t in ticks:
        xt = x0 + (t - lo) / (hi - lo) * width
        marks.append(((xt, z_tick), (xt, z_tick - 0.4 * text)))
        fig.text(tick_label(t, ticks), xt, z_tick - 1.0 * text, text * 0.85)
    fig.lines("color bar ticks", marks, 0.8 * PX)
    fig.text(value_axis(study), 0.0, z_tick - 2.3 * text, text * 0.9)
    return z_tick - 2.3 * text


def _default_caption(study: Study, o: StudyFigureOptions, look: str) -> str:
    if study.tree is not None and LABELS_FIELD in {n["field"] for n in components(study.tree)}:
        what = "segmented structures in their own colors"
    else:
        what = "transfer-function tree" if study.tree is not None else f"{study.preset_tf().name} preset"
    return (f"{what}; {ENGINES[o.engine].label}, {LOOKS[look].label.lower()} look, "
            f"orthographic views at one scale")
