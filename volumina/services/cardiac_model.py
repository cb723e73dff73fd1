"""The color-coded LV as a model file and a web page, for the command line
(``cardiac-figure --export-mesh FILE --html FILE``) and the Cardiac panel's Export Model
alike: read from the LV objects as build_lv made them (the parameter the wall's material
shows, at the figure's mapping and colors), closed into one wall (core/cardiac/lv_model.py).

- .glb: vertex colors (linear floats), the phases as morph targets in a looping animation
  (core/io/gltf_model.py); a page (core/io/model_page.py) plays it;
- .ply: vertex colors (sRGB bytes: what mesh viewers and slicers for color printers read);
- .stl, .obj: the closed wall alone, to print in one color.

Beside a .glb or .ply the legend is written as ``<name>_legend.png`` (core/io/legend_image.py),
since a mesh file cannot carry one. Millimetres (glTF: metres)."""
from __future__ import annotations

import json
import os

import numpy as np

from ..core.cardiac import colormap
from ..core.cardiac.geometry import FACING_WALL_DEG, facing_view
from ..core.cardiac.lv_model import LVModel, lv_model
from ..core.cardiac.parameters import PARAMETERS
from ..core.errors import VoluminaError
from ..core.io.atomic import write_atomically
from ..core.io.gltf_model import model_glb
from ..core.io.legend_image import legend_png, write_legend_png
from ..core.io.mesh_files import closed_note, srgb8
from ..core.io.model_page import write_model_page
from ..core.lazy import lazy_module
from .cardiac import lv_info
from .cardiac_figure_layout import figure_range, legend_ticks

trimesh = lazy_module("trimesh")

MODEL_FORMATS = (".glb", ".ply", ".stl", ".obj")


def check_model_path(path: str | None, what: str = "--export-mesh") -> None:
    """Refuse a model file of a kind this does not write, before anything is computed."""
    if path and os.path.splitext(path)[1].lower() not in MODEL_FORMATS:
        raise VoluminaError(f"{what} writes {', '.join(MODEL_FORMATS)} files (glTF and PLY with the colors), "
                            f"not '{os.path.basename(path)}'")


def _wall(obj, units_per_mm: float, shape=None):
    """(vertices mm, triangles) of a wall object's mesh (``shape``: a shape key's points)."""
    me = obj.data
    co = np.empty(len(me.vertices) * 3, np.float32)
    (shape.data if shape is not None else me.vertices).foreach_get("co", co)
    me.calc_loop_triangles()
    tris = np.empty(len(me.loop_triangles) * 3, np.int32)
    me.loop_triangles.foreach_get("vertices", tris)
    return co.reshape(-1, 3).astype(float) / units_per_mm, tris.reshape(-1, 3)


def _values(obj, name: str) -> np.ndarray:
    attr = obj.data.attributes.get(name)
    if attr is None or attr.domain != "POINT":
        raise VoluminaError(f"the LV has no per-point values '{name}': build it again (Build LV) to export it")
    out = np.empty(len(attr.data), np.float32)
    attr.data.foreach_get("value", out)
    return out.astype(float)


def _phases(epi, endo) -> list:
    keys = [(o.data.shape_keys.key_blocks if o.data.shape_keys else {}) for o in (epi, endo)]
    names = [k for k in (keys[0].keys() if keys[0] else []) if k.startswith("phase ") and k in keys[1]]
    return [(n, keys[0][n], keys[1][n]) for n in names]


def lv_model_of(objs: dict, parameter: str, o, phase: int | None = None) -> tuple[LVModel, dict]:
    """(the closed model of the LV ``objs`` colored by the values its wall shows through
    ``o``'s mapping, colors and steps (a FigureOptions), in the shape of ``phase`` (from 0;
    default the one it was built at), its legend {lo, hi, ticks, labels, caption, colors_at,
    study, view})."""
    epi, endo = objs.get("epicardium"), objs.get("endocardium")
    if epi is None or endo is None:
        raise VoluminaError("the LV has no epicardium and endocardium to export: build it (Build LV) first")
    if epi.get("volumina_bands"):
        raise VoluminaError("this LV shows stress bands (a color per band, not per point): build it without stress "
                            "bands to export its model")
    info = lv_info(epi)
    units = float(epi.get("volumina_units_per_mm", 0.001))
    shown = epi.data.materials[0].node_tree.nodes["Parameter"].attribute_name
    lo, hi = figure_range(json.loads(epi["volumina_ranges"]), parameter, o)

    def colors_at(values):
        return colormap.colors(values, lo, hi, o.color_range, o.mapping, o.steps)
    colors = colors_at(np.concatenate([_values(epi, shown), _values(endo, shown)]))
    phases = _phases(epi, endo)
    phase = int(info.get("phase", 0)) if phase is None else int(phase)
    base = phases[phase] if 0 <= phase < len(phases) else None
    walls = [_wall(ob, units, key) for ob, key in ((epi, base and base[1]), (endo, base and base[2]))]
    if walls[0][0].shape != walls[1][0].shape:
        raise VoluminaError("the LV's walls differ in layout (an LV of an older Volumina): build it again to export it")
    shapes = [(n, _wall(epi, units, a)[0], _wall(endo, units, b)[0]) for n, a, b in phases] if len(phases) > 1 else []
    ms = info.get("times_ms") or [i * (info.get("phase_ms") or 50.0) for i in range(len(shapes))]
    model = lv_model(f"LV {PARAMETERS[parameter].label.lower()}", *walls, colors, int(info.get("points", 0)),
                     shapes, [t / 1000.0 for t in ms[:len(shapes)]])
    points = int(info.get("points", 0))
    rows = len(walls[0][0]) // points
    up, toward = facing_view(walls[0][0][:rows * points].reshape(rows, points, 3), int(info.get("septum_sign", 1)),
                             FACING_WALL_DEG)
    ticks, labels = legend_ticks(lo, hi, o)
    term = PARAMETERS[parameter]
    caption = f"{term.label} ({term.unit})"
    return model, {"lo": lo, "hi": hi, "ticks": ticks, "labels": labels, "caption": caption, "colors_at": colors_at,
                   "study": info.get("study", ""), "view": (toward, up)}


def export_lv_model(objs: dict, parameter: str, o, path: str | None, html: str | None = None,
                    phase: int | None = None) -> list[str]:
    """Write the LV's model (lv_model_of) at ``path`` (MODEL_FORMATS; a .glb or .ply with
    its legend PNG beside it) and/or its web page at ``html``; returns the files written."""
    check_model_path(path)
    model, legend = lv_model_of(objs, parameter, o, phase)
    written = []
    bar = (legend["colors_at"], legend["lo"], legend["hi"], legend["ticks"], legend["labels"], legend["caption"])
    if path:
        path = os.path.abspath(path)
        ext = os.path.splitext(path)[1].lower()
        if ext == ".glb":
            data = model_glb(model)
            written.append(write_atomically(path, lambda tmp: _write_bytes(tmp, data), ".glb"))
        else:
            mesh = trimesh.Trimesh(model.vertices, model.faces, process=False)
            note = closed_note(mesh, model.name)
            if note:
                raise VoluminaError(f"the LV model came out open ({note}); please report it with the study")
            if ext == ".ply":
                rgba = np.concatenate([srgb8(model.colors), np.full((len(model.colors), 1), 255, np.uint8)], axis=1)
                mesh.visual.vertex_colors = rgba
            written.append(write_atomically(path, lambda tmp: mesh.export(tmp, file_type=ext[1:]), ext))
        if ext in (".glb", ".ply"):
            written.append(write_legend_png(os.path.splitext(path)[0] + "_legend.png", *bar))
    if html:
        png = legend_png(*bar)
        phases = f"; the cycle plays ({len(model.targets)} phases)" if model.targets else ""
        written.append(write_model_page(os.path.abspath(html), model_glb(model), f"{legend['study']}: the left "
                                        f"ventricle", [], caption=f"colored by {legend['caption'].lower()}{phases}",
                                        legend_png=png, view=legend["view"]))
    return written


def _write_bytes(tmp: str, data: bytes) -> None:
    with open(tmp, "wb") as f:
        f.write(data)

