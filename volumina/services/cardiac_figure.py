"""A patient-education figure of a left ventricle built by services/cardiac.py: the LV
(long axis up, base at the top, shaded for shape without changing its colors), its
bull's-eye plot in AHA's layout (anterior at the top, septum on the left) with the
17-segment grid and numbers and the anatomical directions, a legend with nice ticks and
the unit, an optional lens legend, and a title with the parameter, its unit, the phase
(end-diastole / end-systole) and the study. Rendered by Cycles or EEVEE, as a PNG (with
its DPI) or, with ``animate``, the cycle as an MP4 (Blender's FFmpeg) or a folder of PNG frames.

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
from dataclasses import dataclass, field

import bpy
import numpy as np
from mathutils import Matrix

from ..core.cardiac import aha, colormap
from ..core.cardiac.geometry import to_trimesh, wall_mesh
from ..core.cardiac.parameters import PARAMETERS
from ..core.cardiac.report import report as cardiac_report
from ..core.errors import VoluminaError
from ..core.io.atomic import write_atomically
from ..core.io.png import to_srgb8
from ..core.ticks import nice_ticks, tick_label
from ..shaders.cardiac_material import cardiac_material
from .blender_data import Made, remove_made
from .cardiac import CardiacSource, build_lv, current_lv, default_parameter, default_phase, lv_info, study_parameters
from .figure_scene import FigureScene
from .meshes import float_attribute, mesh_from_arrays
from .video import check_frames, frame_name, write_mp4

BULL_X, BULL_Z, BULL_R = 0.08, -0.04, 0.29      # figure units: the frame is 2 x 1
LV_X, LV_Z, LV_H, LV_W = -0.64, -0.05, 0.56, 0.5
LEGEND_X, LEGEND_Z0, LEGEND_Z1, LEGEND_W = 0.56, -0.3, 0.26, 0.035
CYCLE_PARAMETERS = ("thickening", "mmt", "speed")


@dataclass
class FigureOptions:
    """What a cardiac figure shows and how (the CLI's options, the panel's choices)."""
    parameter: str | None = None        # None: what the study can give (default_parameter)
    mapping: str = "linear"
    color_range: str = "red-blue"
    steps: int = 5
    lens: str | None = None
    stress_bands: bool = False
    level: int = 0
    phase: int | None = None            # 0-based; None: default_phase
    points: int = 128
    engine: str = "BLENDER_EEVEE"
    size: int = 900                     # width in pixels; the height is half
    dpi: int = 150
    aha_grid: bool = True
    background: tuple = (1.0, 1.0, 1.0)
    transparent: bool = False
    samples: int = 16
    export_mesh: str | None = None
    report: str | None = None           # also write the report (JSON) here
    animate: str | None = None          # an .mp4 or a folder of PNG frames: the cycle instead of a still
    only_frames: tuple | None = None    # with a folder: just these frames (from 1)


@dataclass
class FigureResult:
    path: str
    notes: list = field(default_factory=list)
    mesh: str | None = None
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
    if o.export_mesh and os.path.splitext(o.export_mesh)[1].lower() not in (".stl", ".ply", ".obj"):
        raise VoluminaError("--export-mesh writes .stl, .ply or .obj files")
    if o.only_frames and not o.animate:
        raise VoluminaError("only some frames: that is for an animation (--animate FOLDER)")
    if o.only_frames and o.animate.lower().endswith(".mp4"):
        raise VoluminaError("rendering only some frames writes them into a folder: give --animate a folder, "
                            "not an .mp4")


def export_epicardium(params, level: int, phase: int, path: str) -> str:
    """The closed epicardium of one phase (patient mm) as .stl, .ply or .obj (trimesh)."""
    pts = params.epi_points[level, phase]
    pts = pts[~np.isnan(pts).any(axis=(1, 2))]
    if len(pts) < 2:
        raise VoluminaError(f"phase {phase + 1} has epicardia on fewer than two slices: no mesh to export")
    mesh = to_trimesh(*wall_mesh(pts, apex_cap=True, base_cap=True))
    return write_atomically(os.path.abspath(path), mesh.export, os.path.splitext(path)[1].lower())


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
    phase = default_phase(study, params, o.points) if o.phase is None else o.phase
    if not 0 <= o.level < study.levels or not 0 <= phase < study.phases:
        raise VoluminaError(f"the study has {study.levels} stress level(s) and {study.phases} phases "
                            f"(numbered from 1); phase {phase + 1} and level {o.level + 1} do not exist")
    mesh_path = export_epicardium(params, o.level, phase, o.export_mesh) if o.export_mesh else None
    objs = build_lv(context, study, params, parameter, o.level, phase, o.color_range, o.mapping, o.steps,
                    stress_bands=o.stress_bands, lens_parameter=o.lens)
    shown = params.thickness[o.level, phase] if parameter == "thickness" else getattr(params, parameter)[o.level]
    doc = cardiac_report(study, params, o.level)
    doc["notes"] = notes + doc["notes"]
    path, legend = render_lv_figure(context, objs, parameter, o, out, facing_deg=most_deviant_angle(shown))
    doc["legend"] = legend
    if o.report:
        write_report(doc, o.report)
    frames, fps = animation_timing(lv_info(objs["epicardium"])) if o.animate else (0, 0)
    return FigureResult(path, doc["notes"], mesh_path, doc, frames, fps)


def animation_timing(info) -> tuple[int, int]:
    """(frames, frames per second) of the beating LV: one frame per phase, at the study's
    phase interval (4 to 30 fps; 20 fps when the study does not say)."""
    ms = info.get("phase_ms") or 50.0
    return max(int(info.get("phases", 1)), 1), int(min(30, max(4, round(1000.0 / ms))))


def write_report(doc: dict, path: str) -> str:
    """The report as indented JSON, written atomically."""
    def write(tmp):
        with open(tmp, "w") as f:
            json.dump(doc, f, indent=1)
    return write_atomically(os.path.abspath(path), write, ".json.tmp")


def most_deviant_angle(values: np.ndarray) -> float:
    """Degrees round the wall where the slice-averaged parameter deviates most from its
    median: the side the figure turns towards the viewer."""
    profile = np.nanmean(np.asarray(values, float), axis=0) if np.isfinite(values).any() else None
    if profile is None or not np.isfinite(profile).any():
        return 0.0
    dev = np.abs(profile - np.nanmedian(profile))
    return float(360.0 * np.nanargmax(dev) / len(profile))


# --- composing ------------------------------------------------------------------------------

def _circle(cx, cz, r, n=180):
    a = np.linspace(0, 2 * np.pi, n + 1)
    pts = np.stack([cx + r * np.cos(a), cz + r * np.sin(a)], axis=1)
    return list(zip(pts[:-1], pts[1:]))


def _fit_lv(wall, info, facing_deg):
    """The epicardium's matrix in the figure: its long axis (apex to base) up, the wall at
    ``facing_deg`` (point 360 k / N of its slices) towards the viewer, fitted into the LV
    box. A rotation and a uniform scale: the LV is never mirrored."""
    co = np.empty(len(wall.data.vertices) * 3)
    wall.data.vertices.foreach_get("co", co)
    pts = co.reshape(-1, 3)
    n_slices = len(info["rings"])
    points = (len(pts) - 1) // max(n_slices, 1)
    rings = pts[:n_slices * points].reshape(n_slices, points, 3)
    centres = rings.mean(axis=1)
    # up: the slices' normal (the base ring's plane, by SVD), pointing from apex to base, so
    # the base rim is seen edge-on whatever way the stack of centres leans
    up = np.linalg.svd(rings[0] - centres[0])[2][2]
    if up @ (centres[0] - centres[-1]) < 0:
        up = -up
    mid = n_slices // 2
    toward = rings[mid, int(round(facing_deg / 360.0 * points)) % points] - centres[mid]
    toward -= up * (toward @ up)
    toward /= max(np.linalg.norm(toward), 1e-12)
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
    return Matrix(m.tolist()), scale * span[2] / 2


def scene_lv_objects(context=None) -> dict:
    """The LV the Cardiac panel edits (services/cardiac.current_lv), or a clear error."""
    objs = current_lv(context or bpy.context)
    if not objs:
        raise VoluminaError("there is no left ventricle in the scene; build one first (Build Left Ventricle)")
    return {k: v for k, v in objs.items() if k in ("epicardium", "endocardium", "bullseye", "lens")}


def figure_of_scene(context, out: str, options: FigureOptions | None = None) -> str:
    """The figure of the LV in the scene as the Cardiac panel shows it (its parameter,
    mapping, colors, phase and lens): the UI's road to the same figure as the CLI's."""
    o = options or FigureOptions()
    s = context.scene.volumina_cardiac
    o.parameter, o.mapping, o.color_range, o.steps = s.parameter, s.mapping, s.color_range, s.steps
    o.lens = None if s.lens_parameter == "NONE" else s.lens_parameter
    check_options(o)
    objs = scene_lv_objects(context)
    if o.lens and "lens" not in objs:
        o.lens = None
    wall = objs["epicardium"]
    attr = wall.data.materials[0].node_tree.nodes["Parameter"].attribute_name
    values = np.empty(len(wall.data.vertices), np.float32)
    wall.data.attributes[attr].data.foreach_get("value", values)
    n_slices = len(lv_info(wall).get("rings", [1]))
    per_point = values[:(len(values) - 1) // n_slices * n_slices].reshape(n_slices, -1)
    return render_lv_figure(context, objs, o.parameter, o, out, facing_deg=most_deviant_angle(per_point),
                            phase=s.phase - 1)[0]


def render_lv_figure(context, objs, parameter, o: FigureOptions, out: str, facing_deg: float = 0.0,
                     phase: int | None = None):
    """Compose and render the figure of the LV ``objs`` (build_lv's) showing ``parameter``
    (at ``phase``, default the one built); returns (path, legend {'colors': sRGB 0-255 as
    drawn, 'ticks'})."""
    wall, bull = objs["epicardium"], objs["bullseye"]
    context.view_layer.update()          # world matrices of objects just made are current only after this
    info = lv_info(wall)
    if phase is not None:
        info["phase"] = min(max(phase, 0), info.get("phases", 1) - 1)
    ranges = json.loads(wall["volumina_ranges"])
    lo, hi = ranges[parameter]
    term = PARAMETERS[parameter]
    shown_attr = wall.data.materials[0].node_tree.nodes["Parameter"].attribute_name
    saved = [(ob, ob.matrix_world.copy(), [slot.material for slot in ob.material_slots], ob.hide_render)
             for ob in (wall, bull, *([objs["lens"]] if "lens" in objs else []))]
    made = Made()
    try:
        fig = FigureScene(made, o.background, o.transparent, "Volumina cardiac figure")
        lens = None
        if o.lens and "lens" in objs:
            llo, lhi = ranges[o.lens]
            lens_attr = wall.data.materials[0].node_tree.nodes["Lens parameter"].attribute_name
            lens = dict(empty=objs["lens"], attribute=lens_attr, lo=llo, hi=lhi, range_name="dark-yellow")
        shape = cardiac_material("Volumina figure LV", shown_attr, lo, hi, o.color_range, o.mapping, o.steps,
                                 lens=None, shading="shape")
        flat = cardiac_material("Volumina figure bull's-eye", shown_attr, lo, hi, o.color_range, o.mapping,
                                o.steps, lens=lens, shading="unlit")
        made += [shape, flat]
        wall_matrix, half_height = _fit_lv(wall, info, facing_deg)
        for ob, mat in ((wall, shape), (bull, flat)):
            fig.link(ob)
            ob.material_slots[0].material = mat
            ob.hide_render = False
        wall.matrix_world = wall_matrix
        bull_old = bull.matrix_world.copy()
        bull_m = (Matrix.Translation((BULL_X, 0.0, BULL_Z)) @ Matrix.Rotation(math.pi / 2, 4, "X")
                  @ Matrix.Scale(BULL_R / 0.06, 4))
        bull.matrix_world = bull_m
        if lens is not None:
            empty = objs["lens"]
            fig.link(empty)
            empty.matrix_world = bull_m @ bull_old.inverted() @ empty.matrix_world
        _title(fig, info, parameter, term)
        _lv_labels(fig, half_height, aha.wall_at(facing_deg, info.get("septum_sign", 1)))
        _bullseye_labels(fig, info, o.aha_grid)
        legend = _legend(fig, made, shown_attr, lo, hi, o, LEGEND_X, f"{term.unit}")
        if lens is not None:
            lterm = PARAMETERS[o.lens]
            lopts = FigureOptions(mapping="linear", color_range="dark-yellow")
            _legend(fig, made, lens["attribute"], lens["lo"], lens["hi"], lopts, LEGEND_X + 0.2,
                    f"inside the lens:\n{lterm.label.lower()}\n({lterm.unit})")
        return _render(fig, o, out, info), legend
    finally:
        for ob, matrix, mats, hidden in saved:
            ob.matrix_world = matrix
            for slot, mat in zip(ob.material_slots, mats):
                slot.material = mat
            ob.hide_render = hidden
        remove_made(made)


def _title(fig, info, parameter, term):
    when = "over the cardiac cycle" if parameter in CYCLE_PARAMETERS else _phase_text(info)
    fig.text(f"{term.label} ({term.unit}), {when}", 0.0, 0.44, 0.05)
    where = info.get("orientation", "")
    fig.text(f"{info.get('study', '')}  ·  {where[:1].upper()}{where[1:]}", 0.0, 0.385, 0.024, mat=fig.grey)


def _phase_text(info):
    ph = info.get("phase", 0)
    return "end-diastole" if ph == info.get("ed") else "end-systole" if ph == info.get("es") else f"phase {ph + 1}"


def _lv_labels(fig, half_height, facing_wall: str):
    fig.text("Base", LV_X, LV_Z + half_height + 0.04, 0.03, mat=fig.grey)
    fig.text("Apex", LV_X, LV_Z - half_height - 0.045, 0.03, mat=fig.grey)
    # the wall turned towards the viewer (where the parameter deviates most): a flat-colored
    # wall shows no depth, so the reader is told which side they see
    fig.text(f"{facing_wall} wall in front", LV_X, LV_Z - half_height - 0.09, 0.024, mat=fig.grey)


def _bullseye_labels(fig, info, grid: bool):
    r, cx, cz = BULL_R, BULL_X, BULL_Z
    for body, x, z, align in (("Anterior", cx, cz + r + 0.035, "CENTER"), ("Inferior", cx, cz - r - 0.04, "CENTER"),
                              ("Septal", cx - r - 0.02, cz, "RIGHT"), ("Lateral", cx + r + 0.02, cz, "LEFT")):
        fig.text(body, x, z, 0.028, align=align, mat=fig.grey)
    if not grid:
        return
    rings = info["rings"]
    S = len(rings)
    radius = [r * (1 - s / S) for s in range(S + 1)]      # slice s spans radius[s] .. radius[s + 1]
    segs = list(_circle(cx, cz, r))
    spans = {}
    for s, ring in enumerate(rings):
        lo_r, hi_r = radius[s + 1], radius[s]
        a, b = spans.get(ring, (hi_r, lo_r))
        spans[ring] = (max(a, hi_r), min(b, lo_r))
    for ring, (outer, inner) in spans.items():
        if ring < 3:
            segs += _circle(cx, cz, inner)
            angles = range(0, 360, 60) if ring < 2 else range(45, 360, 90)
            for deg in angles:
                a = math.radians(deg)
                segs.append(((cx + inner * math.cos(a), cz + inner * math.sin(a)),
                             (cx + outer * math.cos(a), cz + outer * math.sin(a))))
        mid = (outer + inner) / 2
        numbers = ([(1 + 6 * ring + i, 90 + 60 * i) for i in range(6)] if ring < 2 else
                   [(13, 90), (14, 180), (15, 270), (16, 0)] if ring == 2 else [(17, None)])
        for number, deg in numbers:
            x, z = (cx, cz) if deg is None else (cx + mid * math.cos(math.radians(deg)),
                                                 cz + mid * math.sin(math.radians(deg)))
            fig.disc("segment number", x, z, 0.021)
            fig.text(str(number), x, z - 0.002, 0.026)
    fig.lines("AHA grid", segs, 0.004)


def _legend(fig, made, attribute, lo, hi, o, x, title):
    """A vertical strip from lo (bottom) to hi (top) showing ``attribute`` through the same
    mapping as the plot, ticks and labels to its right, ``title`` above."""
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
    if o.mapping == "discrete":
        ticks = [lo + (hi - lo) * i / o.steps for i in range(o.steps + 1)]
        if len(ticks) > 7:
            ticks = ticks[::2]
        shown = nice_ticks(lo, hi)[2] if len(ticks) < 2 else ticks
        mids = [lo + (hi - lo) * (i + 0.5) / o.steps for i in range(o.steps)]
        colors = colormap.colors(np.array(mids), lo, hi, o.color_range, "discrete", o.steps)
    else:
        shown = nice_ticks(lo, hi)[2]
        shown = [t for t in shown if lo - 1e-9 <= t <= hi + 1e-9]
        colors = colormap.colors(np.array(shown), lo, hi, o.color_range, o.mapping, o.steps)
    marks = []
    for t in shown:
        zt = LEGEND_Z0 + (t - lo) / (hi - lo) * (LEGEND_Z1 - LEGEND_Z0)
        marks.append(((x + LEGEND_W, zt), (x + LEGEND_W + 0.012, zt)))
        fig.text(tick_label(t, shown), x + LEGEND_W + 0.02, zt, 0.026, align="LEFT")
    frame = [((x, LEGEND_Z0), (x + LEGEND_W, LEGEND_Z0)), ((x + LEGEND_W, LEGEND_Z0), (x + LEGEND_W, LEGEND_Z1)),
             ((x + LEGEND_W, LEGEND_Z1), (x, LEGEND_Z1)), ((x, LEGEND_Z1), (x, LEGEND_Z0))]
    fig.lines("legend ticks", marks + frame, 0.003)
    fig.text(title, x + LEGEND_W / 2, LEGEND_Z1 + 0.045 + 0.03 * title.count("\n"), 0.026, mat=fig.grey)
    srgb = to_srgb8(np.asarray(colors, float).reshape(1, -1, 3))[0]
    return {"colors": srgb.astype(int).tolist(), "ticks": [float(t) for t in shown]}


def _render(fig, o: FigureOptions, out: str, info) -> str:
    fig.camera(2.0, 1.0, int(o.size), o.dpi, o.engine, o.samples)
    scene, r = fig.scene, fig.scene.render
    if not o.animate:
        return fig.render_still(out)
    path = os.path.abspath(out)
    frames, r.fps = animation_timing(info)
    scene.frame_start, scene.frame_end = 1, frames
    if path.lower().endswith(".mp4"):
        os.makedirs(os.path.dirname(path), exist_ok=True)
        return write_mp4(scene, path)
    os.makedirs(path, exist_ok=True)
    for k in check_frames(o.only_frames, frames):     # a still per frame: the frames the video has
        scene.frame_set(k)
        fig.render_still(os.path.join(path, frame_name(k)))
    return path
