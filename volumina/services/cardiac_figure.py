"""A patient-education figure of a left ventricle built by services/cardiac.py, to print as
it is: the LV seen from a fixed viewpoint (the front: the anterior septum towards the
viewer, the septum at left: core/cardiac/geometry.py FACING_WALL_DEG; long axis up, base
at the top, its apex closed by a dome), lit
for shape without changing its colors (each color times one light factor: the hue and
chromaticity of every pixel stay the color map's), its septum marked by a line; its
bull's-eye plot in AHA's layout (anterior at the top, septum on the left) with one color
and the value per segment (segment mode, the default; the values are the report's) or the
values point by point with the segments' numbers; a legend labelled at the exact class
edges or nice ticks, with the unit; a title with the parameter, its unit, the phases (ED
phase N to ES phase M) and the study's name (never the patient's unless asked). Text is
sized in points at the printed size (``size`` / ``dpi``; cardiac_figure_layout.py) and
legible on light, dark and transparent backgrounds. Rendered by Cycles or EEVEE, as a PNG
(with its DPI) or, with ``animate``, the cycle, every frame the whole figure, as an MP4
(Blender's FFmpeg), a looping GIF or APNG, or a folder of PNG frames.

Colors are the data's: the bull's-eye and the legend are emission (unlit) with the Standard
view transform, so a pixel is the color map's color (tested within dE*ab 2); the legend
strip carries the same attribute and material chain as the plot, so both show one mapping.

The figure is composed in a scene of its own: the LV objects are shown there with figure
materials and placements for the render, then put back as they were; the scene and
everything made for it are removed. The user's scene is never changed.
"""
from __future__ import annotations

import json
import math
import os
import re
import shutil
import tempfile
from dataclasses import dataclass, field

import bpy
import numpy as np
from mathutils import Matrix

from ..core.cardiac import colormap
from ..core.cardiac.geometry import FACING_WALL_DEG, facing_view
from ..core.cardiac.parameters import PARAMETERS
from ..core.cardiac.report import report as cardiac_report
from ..core.errors import VoluminaError
from ..core.io.atomic import write_atomically
from ..core.io.png import srgb_to_linear, to_srgb8
from ..shaders.cardiac_material import cardiac_material
from .blender_data import Made, remove_made
from .cardiac import CardiacSource, build_lv, current_lv, default_parameter, default_phase, lv_info, study_parameters
from .cardiac_figure_layout import (
    BULL_R,
    BULL_X,
    BULL_Z,
    INK,
    LABEL_PT,
    LEGEND_W,
    LEGEND_X,
    LEGEND_Z0,
    LEGEND_Z1,
    SHORT_LABELS,
    SMALL_PT,
    Labels,
    bullseye_labels,
    contrast_ratio,
    figure_range,
    ink_on,
    legend_colors,
    legend_ticks,
    lv_labels,
    phase_label,
    print_of,
    shown_unit,
    title,
    value_text,
)
from .cardiac_model import check_model_path, export_lv_model
from .figure_scene import FigureScene
from .meshes import float_attribute, mesh_from_arrays
from .video import animation_kind, check_frames, cycles_for, frame_name, frames_to_animation

LV_X, LV_Z, LV_H, LV_W = -0.62, -0.07, 0.5, 0.46     # figure units: the frame is 2 x 1
LENS_LEFT, LENS_RIGHT = 0.03, 0.17     # with a lens: the legend this far left of LEGEND_X, the lens's right
SEPTUM_LINE_DEG = 60.0      # the line drawn down the septum: its middle (the septum spans 0-120 degrees)


@dataclass
class FigureOptions:
    """What a cardiac figure shows and how (the CLI's options, the panel's choices)."""
    parameter: str | None = None        # None: what the study can give (default_parameter)
    segments: bool = True               # the bull's-eye: one color and value per AHA segment (else per point)
    title: str | None = None            # the study's name on the figure (default: its description)
    show_patient: bool = False          # the patient's name and ID on the figure
    mapping: str = "linear"
    color_range: str = colormap.DEFAULT_RANGE
    steps: int = 5
    lens: str | None = None
    stress_bands: bool = False
    level: int = 0
    phase: int | None = None            # 0-based; None: default_phase
    points: int = 128
    engine: str = "CYCLES"               # the figure is unlit: Cycles renders it in a second on a CPU
    scale: tuple | str | None = None    # (lo, hi) the colors span, 'clinical' (CLINICAL_SCALES), None: the data's
    edges: tuple | None = None          # a discrete mapping's class edges (equally spaced): sets scale and steps
    size: int = 900                     # width in pixels; the height is half
    dpi: int = 150
    aha_grid: bool = True
    background: tuple = (1.0, 1.0, 1.0)  # display sRGB 0-1, as a color picker or a slide's theme gives it
    transparent: bool = False
    samples: int = 16
    export_mesh: str | None = None      # the color-coded LV as a model (services/cardiac_model.py MODEL_FORMATS)
    html: str | None = None             # ... and as a web page to turn it in a browser
    report: str | None = None           # also write the report (JSON) here
    animate: str | None = None          # the cycle instead of a still: .mp4, .gif, .apng or a folder of PNG frames
    fps: int | None = None              # None: the study's phase interval (animation_timing)
    cycles: int | None = None           # None: whole cycles lasting at least 2 s (video.cycles_for)
    only_frames: tuple | None = None    # with a folder: just these frames (from 1)


@dataclass
class FigureResult:
    path: str
    notes: list = field(default_factory=list)
    mesh: list = field(default_factory=list)     # the model's files (the model, its legend, its page)
    report: dict | None = None
    frames: int = 0                     # an animation's frame count and rate (0 for a still)
    fps: int = 0


def check_options(o: FigureOptions) -> None:
    """Refuse impossible figure options before anything is read or made."""
    if o.parameter is not None:
        PARAMETERS[o.parameter]
    if o.lens:
        PARAMETERS[o.lens]
    colormap.MAPPINGS[o.mapping]
    colormap.RANGES[o.color_range]
    if not 2 <= o.steps <= 32:
        raise VoluminaError(f"a discrete mapping has 2 to 32 colors, not {o.steps}")
    if not 64 <= o.size <= 8192:
        raise VoluminaError(f"figure width {o.size} is out of range (64 to 8192 pixels)")
    if not 30 <= o.dpi <= 2400:
        raise VoluminaError(f"--dpi {o.dpi} is out of range (30 to 2400)")
    print_of(o.size, o.dpi)
    if o.edges is not None:
        if o.mapping == "smoothstep":
            raise VoluminaError("--edges sets a discrete mapping's classes; it does not go with --mapping smoothstep")
        if o.scale is not None:
            raise VoluminaError("--edges sets the scale (its first and last edge): give one of --edges and --scale")
        lo, hi, o.steps = colormap.uniform_edges(o.edges)
        o.scale, o.mapping, o.edges = (lo, hi), "discrete", None
    if o.scale is not None and o.scale != "clinical":
        colormap.display_range((0.0, 1.0), o.mapping, o.steps, o.scale)
    if o.mapping != "discrete" and o.steps != 5:
        raise VoluminaError(f"--steps {o.steps} sets the colors of the discrete mapping; add --mapping discrete "
                            "(the linear and smooth-step mappings have no steps)")
    check_model_path(o.export_mesh)
    if o.html and not o.html.lower().endswith((".html", ".htm")):
        raise VoluminaError(f"--html writes a web page: give a .html file, not '{os.path.basename(o.html)}'")
    if o.only_frames and not o.animate:
        raise VoluminaError("only some frames: that is for an animation (--animate FOLDER)")
    if o.animate and animation_kind(o.animate) != "folder" and o.only_frames:
        raise VoluminaError("rendering only some frames writes them into a folder: give --animate a folder, "
                            f"not '{os.path.basename(o.animate)}'")
    if o.fps is not None and not 1 <= o.fps <= 60:
        raise VoluminaError(f"--fps {o.fps}: choose 1 to 60 frames per second")
    if o.cycles is not None:
        cycles_for(1, 1, o.cycles)


def cardiac_figure(context, source: CardiacSource, out: str, options: FigureOptions | None = None) -> FigureResult:
    """Read ``source``, compute its wall parameters, build the LV and render its figure to
    ``out`` (and the report, the mesh, the video when asked). What the study cannot give
    is chosen for it (and said in the notes); an impossible explicit request is an error."""
    o = options or FigureOptions()
    check_options(o)
    study, params = study_parameters(source, o.points)
    notes = []
    parameter = o.parameter
    if parameter is None:
        parameter, why = default_parameter(params)
        if why:
            notes.append(why)
    if o.mapping == "discrete":
        close = colormap.separation_note(o.color_range, o.steps)
        if close:
            notes.append(close)
    phase = default_phase(study, params, o.points) if o.phase is None else o.phase
    if not 0 <= phase < study.phases:
        raise VoluminaError(f"--phase {phase + 1}: the study has {study.phases} phase(s), numbered from 1")
    if not 0 <= o.level < study.levels:
        raise VoluminaError(f"--level {o.level + 1}: the study has {study.levels} stress level(s), numbered from 1")
    for what, name in (("--parameter", o.parameter), ("--lens", o.lens)):
        if name is not None and not np.isfinite(_values_of(params, name, o.level, phase)).any():
            raise VoluminaError(f"{what} {name}: {PARAMETERS[name].label.lower()} cannot be computed for this study ("
                                f"{_why_missing(name)}); choose {', '.join(_computable(params, o.level, phase))}")
    objs = build_lv(context, study, params, parameter, o.level, phase, o.color_range, o.mapping, o.steps,
                    stress_bands=o.stress_bands, lens_parameter=o.lens)
    model = export_lv_model(objs, parameter, o, o.export_mesh, o.html) if o.export_mesh or o.html else []
    doc = cardiac_report(study, params, o.level)
    doc["notes"] = notes + doc["notes"]
    path, legend = render_lv_figure(context, objs, parameter, o, out)
    doc["notes"] += legend.pop("notes", [])
    doc["legend"] = legend
    if o.report:
        write_report(doc, o.report)
    frames, fps = animation_timing(lv_info(objs["epicardium"]), o.fps) if o.animate else (0, 0)
    return FigureResult(path, doc["notes"], model, doc, frames, fps)


def animation_timing(info, fps: int | None = None) -> tuple[int, int]:
    """(frames, frames per second) of the beating LV: one frame per phase, at ``fps`` or the
    study's phase interval (4 to 30 fps; 20 fps when the study does not say)."""
    ms = info.get("phase_ms") or 50.0
    rate = int(fps) if fps else int(min(30, max(4, round(1000.0 / ms))))
    return max(int(info.get("phases", 1)), 1), rate


def write_report(doc: dict, path: str) -> str:
    """The report as indented JSON, written atomically."""
    def write(tmp):
        with open(tmp, "w") as f:
            json.dump(doc, f, indent=1)
    return write_atomically(os.path.abspath(path), write, ".json.tmp")


def _values_of(params, name: str, level: int, phase: int) -> np.ndarray:
    return params.thickness[level, phase] if name == "thickness" else getattr(params, name)[level]


def _why_missing(name: str) -> str:
    return {"percent": "it needs both contours at end-diastole and end-systole",
            "strain": "it needs both contours at end-diastole and end-systole",
            "thickness": "the phase has no pair of contours"}.get(
        name, "it needs both contours in every phase of the cycle")


def _computable(params, level: int, phase: int) -> list:
    return [n for n in PARAMETERS if np.isfinite(_values_of(params, n, level, phase)).any()] or ["none"]


# --- composing ------------------------------------------------------------------------------

def _fit_lv(wall, info, facing_deg):
    """The epicardium's matrix in the figure: its long axis (apex to base) up, the wall at
    ``facing_deg`` (the wall angle of aha.py, from the anterior RV insertion towards the
    septum) towards the viewer, fitted into the LV box. A rotation and a uniform scale: the
    LV is never mirrored. Returns (matrix, its 4x4 array, the rings (S, N, 3) local)."""
    co = np.empty(len(wall.data.vertices) * 3)
    wall.data.vertices.foreach_get("co", co)
    pts = co.reshape(-1, 3)
    points = int(info.get("points") or (len(pts) - 1) // max(len(info["rings"]), 1))
    rows = len(pts) // points                 # the slices' rings, then the dome's (or a banded wall's rows)
    rings = pts[:rows * points].reshape(rows, points, 3)
    up, toward = facing_view(rings, int(info.get("septum_sign", 1)), facing_deg)
    e_y, e_z = -toward, up                              # figure: x right, y away from the camera, z up
    rot = np.stack([np.cross(e_y, e_z), e_y, e_z])
    mean = pts.mean(axis=0)
    local = (pts - mean) @ rot.T
    span = local.max(axis=0) - local.min(axis=0)
    scale = min(LV_H / max(span[2], 1e-9), LV_W / max(span[0], 1e-9))
    box_centre = (local.max(axis=0) + local.min(axis=0)) / 2
    m = np.eye(4)
    m[:3, :3] = scale * rot
    m[:3, 3] = np.array([LV_X, 0.0, LV_Z]) - scale * (rot @ mean) - scale * box_centre
    return Matrix(m.tolist()), m, rings, pts, scale


def scene_lv_objects(context=None) -> dict:
    """The LV the Cardiac panel edits (services/cardiac.current_lv), or a clear error."""
    objs = current_lv(context or bpy.context)
    if not objs:
        raise VoluminaError("there is no left ventricle in the scene; build one first (Build Left Ventricle)")
    return {k: v for k, v in objs.items() if k in ("epicardium", "endocardium", "bullseye", "lens")}


def panel_options(context, options: FigureOptions | None = None) -> FigureOptions:
    """``options`` with what the Cardiac panel shows: its parameter, mapping, colors, lens."""
    o = options or FigureOptions()
    s = context.scene.volumina_cardiac
    o.parameter, o.mapping, o.color_range, o.steps = s.parameter, s.mapping, s.color_range, s.steps
    o.lens = None if s.lens_parameter == "NONE" else s.lens_parameter
    if o.mapping != "discrete":
        o.steps = 5
    return o


def model_of_scene(context, path: str | None, html: str | None = None) -> list[str]:
    """The model (and/or page) of the LV in the scene colored as the Cardiac panel shows it:
    the UI's road to what ``cardiac-figure --export-mesh --html`` writes."""
    o = panel_options(context)
    phase = context.scene.volumina_cardiac.phase - 1
    return export_lv_model(scene_lv_objects(context), o.parameter, o, path, html, phase)


def figure_of_scene(context, out: str, options: FigureOptions | None = None) -> str:
    """The figure of the LV in the scene as the Cardiac panel shows it (its parameter,
    mapping, colors, phase and lens): the UI's road to the same figure as the CLI's."""
    o = panel_options(context, options)
    check_options(o)
    s = context.scene.volumina_cardiac
    objs = scene_lv_objects(context)
    if o.lens and "lens" not in objs:
        o.lens = None
    return render_lv_figure(context, objs, o.parameter, o, out, phase=s.phase - 1)[0]


def _septum_line(fig, made, wall, rings, pts, info, mat, width_local):
    """A thin line down the middle of the septum, from the base to the dome's tip, just off
    the surface: the RV's side of the wall marked on the 3D LV. Returns its local points."""
    rows, points = rings.shape[:2]
    k = int(round(SEPTUM_LINE_DEG * info.get("septum_sign", 1) / 360.0 * points)) % points
    tip = [pts[-1]] if len(pts) % points else []          # the dome's tip, when the wall has one
    column = [rings[s, k] for s in range(rows)] + tip
    centres = [rings[s].mean(axis=0) for s in range(rows)] + tip
    line = np.asarray([_off_surface(p, c, width_local) for p, c in zip(column, centres)])
    _surface_curve(fig, made, wall, "LV septum line", line, mat, width_local, closed=False)
    return line


def _base_ring(fig, made, wall, rings, mat, width_local):
    """The base's rim as a ring just off the wall: where the valve plane closes the LV."""
    c = rings[0].mean(axis=0)
    ring = np.asarray([_off_surface(p, c, width_local) for p in rings[0][::max(1, len(rings[0]) // 32)]])
    _surface_curve(fig, made, wall, "LV base ring", ring, mat, 1.4 * width_local, closed=True)


def _off_surface(p, centre, by):
    out = p - centre
    norm = np.linalg.norm(out)
    return p + (out / norm if norm > 1e-12 else 0.0) * by


def _surface_curve(fig, made, wall, name, points, mat, width_local, closed):
    """A smooth tube (a Bezier through ``points``, automatic handles) of radius
    ``width_local`` in the wall's space, placed with the wall."""
    curve = bpy.data.curves.new(name, "CURVE")
    made.append(curve)
    curve.dimensions = "3D"
    curve.bevel_depth = width_local
    spline = curve.splines.new("BEZIER")
    spline.bezier_points.add(len(points) - 1)
    spline.bezier_points.foreach_set("co", np.asarray(points, float).ravel())
    for bp in spline.bezier_points:
        bp.handle_left_type = bp.handle_right_type = "AUTO"
    spline.use_cyclic_u = closed
    curve.materials.append(mat)
    obj = bpy.data.objects.new(name, curve)
    made.append(obj)
    fig.link(obj)
    obj.matrix_world = wall.matrix_world


def _to_figure(m, p):
    q = m[:3, :3] @ np.asarray(p, float) + m[:3, 3]
    return float(q[0]), float(q[2])


def _segment_values(bull, attribute) -> dict:
    """{AHA segment: value} from the bull's-eye's face attributes (the report's numbers)."""
    me = bull.data
    if attribute + "_aha" not in me.attributes or "aha_segment" not in me.attributes:
        return {}
    n = len(me.polygons)
    seg, val = np.empty(n, np.float32), np.empty(n, np.float32)
    me.attributes["aha_segment"].data.foreach_get("value", seg)
    me.attributes[attribute + "_aha"].data.foreach_get("value", val)
    return {int(s): float(v) for s, v in zip(seg, val) if s >= 1}


def _place_wall(fig, made, labels, wall, info, pr) -> bool:
    """The LV wall turned to show its free wall (FACING_WALL_DEG), the septum's line and the
    base, apex and septum labels placed around it. Returns whether the septum is on the left."""
    wall_matrix, m, rings, pts, scale = _fit_lv(wall, info, FACING_WALL_DEG)
    wall.matrix_world = wall_matrix
    line_ink = labels.light if labels.fig_dark else labels.dark
    septum = _septum_line(fig, made, wall, rings, pts, info, line_ink, 0.9 * pr.pt / scale)
    _base_ring(fig, made, wall, rings, line_ink, 0.9 * pr.pt / scale)
    base = np.array([_to_figure(m, p) for p in rings[0]])
    septum_top = _to_figure(m, septum[0])
    septum_left = septum_top[0] <= float(np.mean(base[:, 0]))     # where the data's anatomy puts it
    apex = pts[-1] if len(pts) % rings.shape[1] else rings[-1].mean(axis=0)
    lv_labels(labels, (float(base[:, 0].min()), float(base[:, 0].max()), float(base[:, 1].max())),
              _to_figure(m, apex), septum_top, septum_left)
    return septum_left


def _legends(fig, made, labels, shown_attr, lo, hi, o, term, lens, values, pr, info) -> dict:
    """The color legend (and the lens's beside it, the two moved apart to keep inside the
    frame); returns what the figure reports: the legend's colors, ticks and labels, every
    text with its size in points and contrast, the segments' value texts."""
    unit, factor = shown_unit(term, info)
    x = LEGEND_X - (LENS_LEFT if lens is not None else 0.0)
    legend = _legend(fig, made, labels, shown_attr, lo, hi, o, x, unit, factor)
    if lens is not None:
        lterm = PARAMETERS[o.lens]
        lunit, lfactor = shown_unit(lterm, info)
        lopts = FigureOptions(mapping="linear", color_range="dark-yellow")
        short = SHORT_LABELS.get(o.lens, lterm.label.lower().replace("wall ", ""))
        _legend(fig, made, labels, lens["attribute"], lens["lo"], lens["hi"], lopts, LEGEND_X + LENS_RIGHT,
                f"in the lens:\n{short} ({lunit})", lfactor)
    legend["text"] = [(t, size / pr.pt, None if ink is None or under is None else contrast_ratio(ink, under))
                      for t, _, _, size, ink, under, _ in labels.placed]
    legend["placed"] = [(t, x, z, size, align) for t, x, z, size, _, _, align in labels.placed]
    legend["boxes"] = labels.boxes()
    legend["segments"] = {str(n): value_text(v, lo, hi) for n, v in sorted((values or {}).items())}
    legend["notes"] = []
    return legend


def render_lv_figure(context, objs, parameter, o: FigureOptions, out: str, phase: int | None = None):
    """Compose and render the figure of the LV ``objs`` (build_lv's) showing ``parameter``
    (at ``phase``, default the one built); returns (path, legend {'colors': sRGB 0-255 as
    drawn, 'ticks', 'labels', 'text': [(text, points, contrast)]})."""
    wall, bull = objs["epicardium"], objs["bullseye"]
    context.view_layer.update()          # world matrices of objects just made are current only after this
    info = lv_info(wall)
    if phase is not None:
        info["phase"] = min(max(phase, 0), info.get("phases", 1) - 1)
    ranges = json.loads(wall["volumina_ranges"])
    lo, hi = figure_range(ranges, parameter, o)
    term = PARAMETERS[parameter]
    pr = print_of(o.size, o.dpi)
    shown_attr = wall.data.materials[0].node_tree.nodes["Parameter"].attribute_name
    saved = [(ob, ob.matrix_world.copy(), [slot.material for slot in ob.material_slots], ob.hide_render)
             for ob in (wall, bull, *([objs["lens"]] if "lens" in objs else []))]
    made = Made()
    try:
        paper = tuple(float(c) for c in srgb_to_linear(o.background))      # (the scene's colors are linear)
        fig = FigureScene(made, paper, o.transparent, "Volumina cardiac figure")
        labels = Labels(fig, pr, o.transparent, paper)
        lens = None
        if o.lens and "lens" in objs:
            llo, lhi = ranges[o.lens]
            lens_attr = wall.data.materials[0].node_tree.nodes["Lens parameter"].attribute_name
            lens = dict(empty=objs["lens"], attribute=lens_attr, lo=llo, hi=lhi, range_name="dark-yellow")
        banded = bool(bull.get("volumina_bands", False))
        segments = o.segments and o.aha_grid and not banded
        shape = cardiac_material("Volumina figure LV", shown_attr, lo, hi, o.color_range, o.mapping, o.steps,
                                 lens=None, shading="shape")
        flat = cardiac_material("Volumina figure bull's-eye", shown_attr + ("_aha" if segments else ""), lo, hi,
                                o.color_range, o.mapping, o.steps, lens=lens, shading="unlit")
        made += [shape, flat]
        for ob, mat in ((wall, shape), (bull, flat)):
            fig.link(ob)
            ob.material_slots[0].material = mat
            ob.hide_render = False
        septum_left = _place_wall(fig, made, labels, wall, info, pr)
        bull_old = bull.matrix_world.copy()
        bull_m = (Matrix.Translation((BULL_X, 0.0, BULL_Z)) @ Matrix.Rotation(math.pi / 2, 4, "X")
                  @ Matrix.Scale(BULL_R / 0.06, 4))
        bull.matrix_world = bull_m
        if lens is not None:
            empty = objs["lens"]
            fig.link(empty)
            empty.matrix_world = bull_m @ bull_old.inverted() @ empty.matrix_world
        title(labels, info, parameter, term, o, "left" if septum_left else "right")
        values = colors = None
        if segments:
            values = _segment_values(bull, shown_attr)
            colors = {n: tuple(colormap.colors(np.array([v]), lo, hi, o.color_range, o.mapping, o.steps)[0])
                      for n, v in values.items() if np.isfinite(v)}
        value_texts = bullseye_labels(labels, info, o.aha_grid, values, colors, lo, hi)
        if banded:          # which sub-band is which stress level (core/cardiac/geometry.py)
            levels = int(bull.get("volumina_levels", 1))
            labels.on_paper(f"Stress bands: in each ring level 1 lies outermost, level {levels} innermost; on the "
                            "LV level 1 lies nearest the base", BULL_X, -0.47, SMALL_PT, grey=True)
        legend = _legends(fig, made, labels, shown_attr, lo, hi, o, term, lens, values, pr, info)
        frames = None
        if o.animate:
            frames = _Frames(fig, labels, info, parameter, shown_attr, (shape, flat), segments, value_texts, bull,
                             (lo, hi), o, wall)
            legend["notes"] += frames.notes()
        return _render(fig, o, out, info, frames, labels), legend
    finally:
        for ob, matrix, mats, hidden in saved:
            ob.matrix_world = matrix
            for slot, mat in zip(ob.material_slots, mats):
                slot.material = mat
            ob.hide_render = hidden
        remove_made(made)


def _legend(fig, made, labels, attribute, lo, hi, o, x, title_text, factor=1.0):
    """A vertical strip from lo (bottom) to hi (top) showing ``attribute`` through the same
    mapping as the plot, its class edges or ticks labelled to its right (in values x
    ``factor``: phases in ms), ``title_text`` above."""
    rows = 64
    z = np.linspace(LEGEND_Z0, LEGEND_Z1, rows + 1)
    verts = np.concatenate([np.stack([np.full(rows + 1, xx), np.full(rows + 1, -0.001), z], axis=1)
                            for xx in (x, x + LEGEND_W)])
    k = np.arange(rows)
    me = mesh_from_arrays("legend", verts, np.stack([k, k + rows + 1, k + rows + 2, k + 1], axis=1), 1.0)
    made.append(me)
    values = lo + (hi - lo) * (z - LEGEND_Z0) / (LEGEND_Z1 - LEGEND_Z0)
    float_attribute(me, attribute, np.concatenate([values, values]), "POINT")
    mat = cardiac_material("Volumina figure legend", attribute, lo, hi, o.color_range, o.mapping, o.steps,
                           shading="unlit")
    made.append(mat)
    me.materials.append(mat)
    strip = bpy.data.objects.new("legend", me)
    made.append(strip)
    fig.link(strip)
    shown, texts = legend_ticks(lo, hi, o, factor)
    pt = labels.pr.pt
    marks = []
    for t, text in zip(shown, texts):
        zt = LEGEND_Z0 + (t - lo) / (hi - lo) * (LEGEND_Z1 - LEGEND_Z0)
        marks.append(((x + LEGEND_W, zt), (x + LEGEND_W + 0.8 * SMALL_PT * pt, zt)))
        labels.on_paper(text, x + LEGEND_W + 1.2 * SMALL_PT * pt, zt, SMALL_PT, align="LEFT")
    frame = [((x, LEGEND_Z0), (x + LEGEND_W, LEGEND_Z0)), ((x + LEGEND_W, LEGEND_Z0), (x + LEGEND_W, LEGEND_Z1)),
             ((x + LEGEND_W, LEGEND_Z1), (x, LEGEND_Z1)), ((x, LEGEND_Z1), (x, LEGEND_Z0))]
    fig.lines("legend ticks", marks + frame, 0.8 * pt, labels.light if labels.fig_dark else labels.dark)
    lines = title_text.count("\n") + 1
    labels.on_paper(title_text, x + LEGEND_W / 2, LEGEND_Z1 + (1.0 + 0.65 * lines) * LABEL_PT * pt, LABEL_PT,
                    grey=True)
    colors = legend_colors(lo, hi, o, shown)
    srgb = to_srgb8(np.asarray(colors, float).reshape(1, -1, 3))[0]
    return {"colors": srgb.astype(int).tolist(), "ticks": [float(t) for t in shown], "labels": texts}


class _Frames:
    """What changes from frame to frame of an animation (the rest of the figure is built
    once): the walls' shape keys (the scene's frame), the phase's values in the materials
    and in the segments' printed values, and the frame's phase and time."""

    def __init__(self, fig, labels, info, parameter, attribute, mats, segments, value_texts, bull, span, o, wall):
        self.info, self.parameter, self.attribute, self.mats = info, parameter, attribute, mats
        self.segments, self.value_texts, self.bull, self.span, self.o = segments, value_texts, bull, span, o
        self.labels, self.wall = labels, wall
        self.per_phase = parameter == "thickness"
        pt = labels.pr.pt
        self.label = labels.text(phase_label(info, info.get("phase", 0)), -0.97, -0.46, LABEL_PT, align="LEFT",
                                 mat=labels.fig.ink if not labels.transparent else labels.dark)
        fig.dynamic.add(self.label)
        if self.per_phase:
            for value, _ in value_texts.values():
                fig.dynamic.add(value)
        del pt

    def moving(self):
        """The part of the figure that changes between frames (x0, z0, x1, z1): the LV (with
        room for its motion) and the phase label; None when the values change too (all of
        the figure moves then)."""
        if self.per_phase:
            return None
        return (-1.0, -0.5, LV_X + LV_W / 2 + 0.08, LV_Z + LV_H / 2 + 0.08)

    def attribute_of(self, phase: int) -> str:
        return re.sub(r"_p\d\d", f"_p{phase:02d}", self.attribute) if self.per_phase else self.attribute

    def notes(self) -> list:
        moving = self.wall.data.shape_keys is not None
        changing = False
        if self.per_phase:
            seen = set()
            for ph in range(self.info.get("phases", 1)):
                name = self.attribute_of(ph)
                if name in self.wall.data.attributes:
                    a = np.empty(len(self.wall.data.vertices), np.float32)
                    self.wall.data.attributes[name].data.foreach_get("value", a)
                    if np.isfinite(a).any():
                        seen.add(ph)
            changing = len(seen) > 1
        if moving or changing:
            return []
        return ["the animation's frames are identical: the study has both contours in one phase only, so the wall "
                "neither moves nor changes color over the cycle (contour every phase to see it beat)"]

    def show(self, phase: int) -> None:
        self.label.data.body = phase_label(self.info, phase)
        if not self.per_phase:
            return
        name = self.attribute_of(phase)
        shape, flat = self.mats
        shape.node_tree.nodes["Parameter"].attribute_name = name
        flat.node_tree.nodes["Parameter"].attribute_name = name + ("_aha" if self.segments else "")
        if self.segments:
            lo, hi = self.span
            values = _segment_values(self.bull, name)
            for number, (value, label) in self.value_texts.items():
                v = values.get(number, float("nan"))
                value.data.body = value_text(v, lo, hi)
                under = tuple(colormap.colors(np.array([v]), lo, hi, self.o.color_range, self.o.mapping,
                                              self.o.steps)[0]) if np.isfinite(v) else (0.5, 0.5, 0.5)
                mat = self.labels.dark if ink_on(under) == INK else self.labels.light
                for t in (value, label):
                    if t is not None and t.data.materials:
                        t.data.materials[0] = mat


def _render(fig, o: FigureOptions, out: str, info, frames: _Frames | None = None, labels=None) -> str:
    if labels is not None:
        labels.make_plates()              # (texts placed since the legends: an animation's phase label)
    fig.camera(2.0, 1.0, int(o.size), o.dpi, o.engine, o.samples)
    scene, r = fig.scene, fig.scene.render
    if not o.animate:
        return fig.render_still(out)
    path = os.path.abspath(out)
    count, r.fps = animation_timing(info, o.fps)
    scene.frame_start, scene.frame_end = 1, count
    whole = animation_kind(path) != "folder"      # one file (video, GIF, APNG) made from the frames
    folder = tempfile.mkdtemp(prefix=".volumina-frames-", dir=os.path.dirname(path)) if whole else path
    os.makedirs(folder, exist_ok=True)
    try:
        stills = []
        for k in (range(1, count + 1) if whole else check_frames(o.only_frames, count)):
            scene.frame_set(k)                       # the walls' shape keys: phase k
            frames.show(k - 1)
            name = os.path.join(folder, frame_name(k))
            box = frames.moving()
            # the first frame whole; then only what moves, over it (a still's pixels elsewhere)
            stills.append(fig.render_region(name, stills[0], box) if stills and box else fig.render_still(name))
        if not whole:
            return path
        return frames_to_animation(stills, path, r.fps, cycles_for(count, r.fps, o.cycles))
    finally:
        if whole:
            shutil.rmtree(folder, ignore_errors=True)
