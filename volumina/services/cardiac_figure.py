"""A patient-education figure: the color-coded LV (long axis up, base at the top), its
bull's-eye plot and a color legend with the parameter's name and units, rendered in one
image by Cycles or EEVEE. The legend is a strip carrying the same attribute and material
as the LV, so its colors are the figure's colors by construction.
"""
from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass

import bpy
import numpy as np
from mathutils import Matrix

from ..core.cardiac.geometry import to_trimesh, wall_mesh
from ..core.cardiac.parameters import PARAMETERS
from ..core.errors import VoluminaError
from .cardiac import CardiacSource, build_lv, default_phase, study_parameters
from .framing import set_world_background
from .meshes import float_attribute, mesh_from_arrays

FIGURE_OBJECTS = ("LV figure camera", "LV figure light", "LV legend", "LV legend title",
                  "LV legend low", "LV legend high", "LV legend lens")


def _upright(obj, planes, facing_deg=0.0):
    """Rotate/translate the wall so the slices' normal is +z (base up), it is centred, and
    the wall point at ``facing_deg`` (from the reference direction) faces the camera."""
    u, v = planes[0, 1], planes[0, 2]
    n = np.cross(u, v)
    base, apex = planes[0, 0] @ n, planes[-1, 0] @ n
    if base < apex:                      # base must end up on top
        n, v = -n, -v
    a = np.radians(facing_deg) + np.pi / 2             # that direction -> -y (towards the camera)
    spin = np.array([[np.cos(-a), -np.sin(-a), 0], [np.sin(-a), np.cos(-a), 0], [0, 0, 1]])
    rot = spin @ np.stack([u, v, n])     # rows: patient -> figure axes
    co = np.empty(len(obj.data.vertices) * 3)
    obj.data.vertices.foreach_get("co", co)
    mw = np.array(obj.matrix_world)
    centre = (co.reshape(-1, 3) @ mw[:3, :3].T + mw[:3, 3]).mean(axis=0)
    m = np.eye(4)
    m[:3, :3] = rot
    m[:3, 3] = -rot @ centre
    obj.matrix_world = Matrix(m.tolist()) @ obj.matrix_world


def _text(name, body, location, size, color=(0.05, 0.05, 0.05)):
    curve = bpy.data.curves.new(name, "FONT")
    curve.body = body
    curve.size = size
    curve.align_x = "CENTER"
    obj = bpy.data.objects.new(name, curve)
    obj.location = location
    obj.rotation_euler = (math.pi / 2, 0.0, 0.0)           # face the camera (looking along +y)
    mat = bpy.data.materials.get("Volumina figure text") or bpy.data.materials.new("Volumina figure text")
    nt = mat.node_tree
    nt.nodes.clear()
    em = nt.nodes.new("ShaderNodeEmission")
    em.inputs["Color"].default_value = (*color, 1.0)
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    nt.links.new(em.outputs[0], out.inputs["Surface"])
    curve.materials.append(mat)
    return obj


def most_deviant_angle(values: np.ndarray) -> float:
    """Degrees round the wall where the slice-averaged parameter deviates most from its
    median: the side the figure turns towards the viewer."""
    profile = np.nanmean(np.asarray(values, float), axis=0)
    if not np.isfinite(profile).any():
        return 0.0
    dev = np.abs(profile - np.nanmedian(profile))
    return float(360.0 * np.nanargmax(dev) / len(profile))


def compose_figure(context, objs, study, parameter, lo, hi, lens_parameter=None, facing_deg=0.0):
    """Place the LV, bull's-eye, legend, camera and light for :func:`render_figure`; the
    wall point at ``facing_deg`` faces the viewer."""
    scene = context.scene
    for name in FIGURE_OBJECTS:
        old = bpy.data.objects.get(name)
        if old is not None:
            bpy.data.objects.remove(old)
    context.view_layer.update()
    for key in ("epicardium", "endocardium"):
        _upright(objs[key], study.planes, facing_deg)
    objs["endocardium"].hide_render = True           # inside the epicardium: not seen
    if "aha" in objs:
        objs["aha"].hide_render = True               # the figure shows the continuous map
    bull = objs["bullseye"]
    bull.rotation_euler = (math.pi / 2, 0.0, 0.0)
    bull.location = (0.13, 0.0, 0.0)
    if "lens" in objs:
        objs["lens"].location = bull.location
    # legend: a strip from lo (bottom) to hi (top) with the parameter as its attribute
    rows = 32
    z = np.linspace(-0.05, 0.05, rows + 1)
    verts = np.concatenate([np.stack([np.full(rows + 1, x), np.zeros(rows + 1), z], axis=1)
                            for x in (0.215, 0.23)])
    k = np.arange(rows)
    faces = np.stack([k, k + rows + 1, k + rows + 2, k + 1], axis=1)
    me = mesh_from_arrays("LV legend", verts * 1000.0, faces, 0.001)
    material = objs["epicardium"].data.materials[0]
    attribute = material.node_tree.nodes["Parameter"].attribute_name
    values = np.concatenate([lo + (hi - lo) * (z + 0.05) / 0.1] * 2)
    float_attribute(me, attribute, values, "POINT")
    if "Lens parameter" in material.node_tree.nodes:
        float_attribute(me, material.node_tree.nodes["Lens parameter"].attribute_name, values, "POINT")
    me.materials.append(material)
    legend = bpy.data.objects.new("LV legend", me)
    term = PARAMETERS[parameter]
    texts = [legend, _text("LV legend title", f"{term.label} ({term.unit})", (0.13, -0.001, 0.068), 0.009),
             _text("LV legend low", f"{lo:.3g}", (0.2225, -0.001, -0.062), 0.007),
             _text("LV legend high", f"{hi:.3g}", (0.2225, -0.001, 0.055), 0.007)]
    if lens_parameter:
        texts.append(_text("LV legend lens", f"inside the lens: {PARAMETERS[lens_parameter].label.lower()}",
                           (0.13, -0.001, -0.074), 0.006))
    cam = bpy.data.objects.new("LV figure camera", bpy.data.cameras.new("LV figure camera"))
    cam.data.type, cam.data.ortho_scale = "ORTHO", 0.32
    cam.location = (0.095, -1.0, 0.0)
    cam.rotation_euler = (math.pi / 2, 0.0, 0.0)          # looking along +y, z up
    cam.data.clip_start, cam.data.clip_end = 0.1, 3.0
    sun = bpy.data.objects.new("LV figure light", bpy.data.lights.new("LV figure light", "SUN"))
    sun.data.energy = 3.0
    sun.rotation_euler = (math.radians(70), 0.0, math.radians(-20))
    for o in (*texts, cam, sun):
        scene.collection.objects.link(o)
    scene.camera = cam
    set_world_background(scene, (1.0, 1.0, 1.0), 0.6)
    return cam


def render_figure(context, path: str, engine: str = "BLENDER_EEVEE", width: int = 900, samples: int = 16) -> str:
    if width < 64 or width > 8192:
        raise VoluminaError(f"figure width {width} is out of range (64 to 8192 pixels)")
    scene = context.scene
    scene.render.engine = engine
    scene.render.resolution_x, scene.render.resolution_y = int(width), int(width // 2)
    scene.render.resolution_percentage = 100
    scene.camera.data.sensor_fit = "HORIZONTAL"
    scene.render.film_transparent = False
    scene.view_settings.view_transform = "Standard"
    scene.render.image_settings.file_format = "PNG"
    scene.cycles.samples = samples
    scene.cycles.device = "CPU"
    scene.eevee.taa_render_samples = samples
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    scene.render.filepath = os.path.abspath(path)
    bpy.ops.render.render(write_still=True)
    return os.path.abspath(path)


@dataclass
class FigureOptions:
    """What a cardiac figure shows and how (the CLI's options, the panel's choices)."""
    parameter: str = "thickening"
    mapping: str = "linear"
    color_range: str = "red-blue"
    steps: int = 5
    lens: str | None = None
    stress_bands: bool = False
    level: int = 0
    phase: int | None = None            # 0-based; None: default_phase
    points: int = 128
    engine: str = "BLENDER_EEVEE"
    size: int = 900
    export_mesh: str | None = None


def export_epicardium(params, level: int, phase: int, path: str) -> str:
    """The closed epicardium of one phase (patient mm) as .stl, .ply or .obj (trimesh)."""
    if os.path.splitext(path)[1].lower() not in (".stl", ".ply", ".obj"):
        raise VoluminaError("the LV mesh is written as .stl, .ply or .obj")
    pts = params.epi_points[level, phase]
    pts = pts[~np.isnan(pts).any(axis=(1, 2))]
    if len(pts) < 2:
        raise VoluminaError(f"phase {phase + 1} has epicardia on fewer than two slices: no mesh to export")
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    to_trimesh(*wall_mesh(pts, apex_cap=True, base_cap=True)).export(path)
    return os.path.abspath(path)


def cardiac_figure(context, source: CardiacSource, out: str, options: FigureOptions | None = None):
    """Read ``source``, compute its wall parameters, build the LV and render the figure to
    ``out``. Returns (figure path, notes, mesh path or None)."""
    o = options or FigureOptions()
    PARAMETERS[o.parameter]
    if o.lens:
        PARAMETERS[o.lens]
    if o.export_mesh and os.path.splitext(o.export_mesh)[1].lower() not in (".stl", ".ply", ".obj"):
        raise VoluminaError("--export-mesh writes .stl, .ply or .obj files")
    study, params = study_parameters(source, o.points)
    phase = default_phase(study, params, o.points) if o.phase is None else o.phase
    if not 0 <= o.level < study.levels or not 0 <= phase < study.phases:
        raise VoluminaError(f"the study has {study.levels} stress level(s) and {study.phases} phases "
                            f"(numbered from 1); phase {phase + 1} and level {o.level + 1} do not exist")
    mesh_path = export_epicardium(params, o.level, phase, o.export_mesh) if o.export_mesh else None
    objs = build_lv(context, study, params, o.parameter, o.level, phase, o.color_range, o.mapping, o.steps,
                    stress_bands=o.stress_bands, lens_parameter=o.lens)
    lo, hi = json.loads(objs["epicardium"]["volumina_ranges"])[o.parameter]
    shown = getattr(params, o.parameter)[o.level] if o.parameter != "thickness" else params.thickness[o.level, phase]
    compose_figure(context, objs, study, o.parameter, lo, hi, o.lens, facing_deg=most_deviant_angle(shown))
    return render_figure(context, out, o.engine, o.size), list(params.notes), mesh_path
