"""Classifying a study: its 1D preset or multidimensional transfer function (a tree), the
derived fields a tree reads (computed and attached as grids), and what each renderer
needs to draw the same classification (Cycles/EEVEE through the material, Volumina's ray
casters through arrays). Every change leaves the previous material in place if it fails.
"""
from __future__ import annotations

import dataclasses
import hashlib
import os
from dataclasses import dataclass

import bpy
import numpy as np
from mathutils import Vector

from ..core import transfer_tree as tt
from ..core import vdb
from ..core.cast_settings import Preclassified
from ..core.classifier import field_array
from ..core.derived import FieldOptions, compute_fields
from ..core.distance import distance_in_frame
from ..core.errors import ParameterError, VoluminaError
from ..core.io.atomic import write_atomically
from ..core.labels import LABELS_FIELD, labels_function, table_colors
from ..core.transfer import TransferFunction1D
from ..shaders.gpu_common import GPUUnavailable
from ..shaders.gpu_edt import GPULinePass
from ..shaders.tree_material import build_preclassified_material, build_tree_material, tree_with_current_values
from ..shaders.volume_material import MATERIAL_LUT_SIZE, build_volume_material, set_density_scale, set_lut
from .blender_data import progress
from .study import Study, cache_dir
from .study_object import ambient_of

MAX_TREE_FILE_BYTES = 4 << 20     # a transfer-function JSON file is small; anything larger is not one


def _with_gpu_edt(options: FieldOptions | None, names) -> FieldOptions:
    """The options with the GPU distance-transform pass (shaders/gpu_edt.py) when asked for
    (``gpu_edt``), a distance to an iso-surface or a mesh is wanted and Blender's gpu module
    works here; the NumPy pass otherwise (same results). Opt-in: on this project's
    software OpenGL (llvmpipe) it is no faster than core/edt.py, and it is untested on
    hardware drivers."""
    o = options or FieldOptions()
    if (not o.gpu_edt or "distance" not in names or o.distance_kind not in ("isosurface", "mesh")
            or o.line_pass is not None):
        return o
    try:
        return dataclasses.replace(o, line_pass=GPULinePass())
    except GPUUnavailable:
        return o


def attach_fields(context, study: Study, names, options: FieldOptions | None = None) -> dict:
    """Compute ``names`` and rewrite the study's grids with them (cached by content, and
    found again without computing when the same study asked for the same fields with the
    same options before); the fields already attached are kept. Nothing on the object
    changes unless every step succeeds. Returns the study's field ranges. (The UI runs the
    three halves below: the middle one in a worker thread.)"""
    job = fields_job(study, names, options)
    if job is None:
        return study.ranges()
    work, args = job
    with progress(context.window_manager) as report:
        manifest = work(*args, progress=report)
    return attach_field_grids(study, manifest)


def fields_job(study: Study, names, options: FieldOptions | None = None):
    """What computing ``names`` needs, read from the study on the main thread: (function,
    its arguments) for the worker, or None when there is nothing to compute. When an
    earlier run made these fields of this study's cache entry with these options, the
    function only hands back that entry: no voxel is read and no field computed."""
    names = [n for n in names if n != "scalar" and not tt.is_label_field(n) and not tt.is_channel_field(n)]
    if not names:
        return None
    wanted = list(dict.fromkeys([*study.fields, *names]))
    options = _with_gpu_edt(options, wanted)
    if options.background is None and study.background is not None:       # (a picked background stays)
        options = dataclasses.replace(options, background=study.background)
    key = fields_key(study, wanted, options)
    known = vdb.recall_source(cache_dir(), key, need_facts=False) if key else None
    if known is not None:
        return _known_entry, (known,)
    return field_grids, (study.time_series(), wanted, options, key)


def fields_key(study: Study, wanted, options: FieldOptions) -> str | None:
    """The identity of a field computation: the study's cache entry (named by its content
    key), the fields it will hold and the options that change them; None for a study
    whose grids are not a cache entry (nothing then says what they hold)."""
    entry = vdb.entry_of(study.frame_files()[0], cache_dir())
    if entry is None or vdb.cache_entry(entry) is None:
        return None
    return "fields-" + hashlib.blake2b(f"{os.path.basename(entry)} {options.identity(wanted)} "
                                       f"{list(wanted)}".encode(), digest_size=16).hexdigest()


def _known_entry(manifest: dict, progress=None) -> dict:
    return manifest


def field_grids(volume, wanted, options: FieldOptions, key: str | None = None, progress=None) -> dict:
    """The core half: the fields computed and the study's grids with them written (cached
    by content, and noted under ``key``, fields_key's identity); no Blender data is
    touched (a worker thread may run it, unless ``options.gpu_edt``: the GPU works on the
    main thread). Returns the cache manifest."""
    arrays = compute_fields(volume, wanted, options, progress=progress)
    manifest = vdb.cached_study(volume, cache_dir(), progress=progress, extra=arrays)
    if key:
        vdb.remember_source(cache_dir(), key, manifest["key"])
    return manifest


def attach_field_grids(study: Study, manifest: dict) -> dict:
    """The Blender half: the study reads its new grids. Returns its field ranges."""
    study.repoint(manifest["files"][0])
    study.fields = manifest["ranges"]
    return study.ranges()


# --- the 1D preset and the opacity scale (the panel's properties follow these) -----------

def apply_preset(study: Study) -> None:
    """The study renders its 1D preset: the 1D material gets the preset's table, or
    replaces a tree or pre-classified material (whose tree is then forgotten)."""
    s = study.settings
    tf = study.preset_tf()
    lut = tf.lut(MATERIAL_LUT_SIZE, study.domain)
    mat = study.material
    if mat is not None and "Transfer function" in mat.node_tree.nodes:
        set_lut(mat, lut)
        set_density_scale(mat, s.opacity_scale)
    else:
        study.material = build_volume_material(f"Volumina {study.name}", lut, s.opacity_scale, ambient_of(tf),
                                               value_span=study.domain[1] - study.domain[0])
    study.tree = None


def apply_opacity_scale(study: Study) -> None:
    """The material follows the study's opacity scale: one socket, nothing rebuilt."""
    if study.material is not None:
        set_density_scale(study.material, study.settings.opacity_scale)


# --- trees ---------------------------------------------------------------------------------

def check_live_empties(tree: dict) -> None:
    """A tree whose Empties were deleted is an error, not a silent change of the image."""
    missing = sorted(n for n in tt.live_empties(tree) if bpy.data.objects.get(n) is None)
    if missing:
        raise VoluminaError(f"the Empty {', '.join(repr(m) for m in missing)} that drives a "
                            "distance cut or lens no longer exists; add it back or load another "
                            "transfer function")


def current_tree(study: Study) -> dict | None:
    """The study's tree with the weights and thresholds as its material's sockets hold
    them now (the panel's sliders edit and animate those), or None for a 1D preset."""
    tree = study.tree
    mat = study.material
    if tree is None or mat is None or "volumina_tunables" not in mat:
        return tree
    return tree_with_current_values(mat, tree)


def is_preclassified(study: Study) -> bool:
    mat = study.material
    return study.tree is not None and mat is not None and "volumina_tunables" not in mat


def apply_tree(context, study: Study, tree: dict, model: str = "emission-absorption",
               options: FieldOptions | None = None, opacity_scale: float | None = None):
    """Classify the study with a multidimensional transfer function, computing the fields
    it needs first. The previous material stays if anything fails."""
    tt.validate(tree)
    ranges = study.ranges()
    missing = [f for f in tt.fields_used(tree) if tt.is_label_field(f) and not study.has_label(f)]
    if missing:
        have = [f[6:] for f in ranges if f.startswith("label:")]
        shown = ", ".join(have[:12]) + (f", ... ({len(have)} in all)" if len(have) > 12 else "")
        raise VoluminaError(f"the study has no {', '.join(missing)} (its labels: "
                            f"{shown or 'none'}); name one of them or its number (label:17), or import "
                            "a study with that segmentation")
    check_live_empties(tree)
    need = [f for f in tt.grid_fields(tree) if f not in ranges]
    ranges = attach_fields(context, study, need, options) if need else ranges
    scale = study.settings.opacity_scale if opacity_scale is None else opacity_scale
    label_fields = study.label_fields(tt.fields_used(tree))
    ranges = {**ranges, **{f: (0.0, 1.0) for f in label_fields if f != tt.LABELS_FIELD}}
    mat = build_tree_material(f"Volumina tree {study.name}", tree, ranges, scale, model,
                              grid_names=study.grid_names(), study=study.obj,
                              offsets=study.offsets(), label_fields=label_fields)
    study.material = mat
    study.tree = tree
    return mat


def apply_tree_preclassified(context, study: Study, tree: dict, options: FieldOptions | None = None,
                             opacity_scale: float | None = None):
    """Pre-classification (3.1.1): evaluate ``tree`` in NumPy at the data's resolution and
    bake color and extinction into grids; the material then only reads them."""
    tt.validate(tree)
    if tt.live_empties(tree):
        raise VoluminaError("live Empty distances exist only in the shader: use post-classification")
    with progress(context.window_manager) as report:
        volume = study.volume()
        names = sorted(tt.grid_fields(tree))
        fields = compute_fields(volume, names, _with_gpu_edt(options, names))
        fields.update({n: field_array(volume, fields, n) for n in tt.fields_used(tree) if n not in fields})
        color, sigma = tt.preclassify(tree, fields)
        manifest = vdb.cached_study(volume, cache_dir(), progress=report,
                                    extra={"pre_color": color, "pre_sigma": sigma})
    study.repoint(manifest["files"][0])
    scale = study.settings.opacity_scale if opacity_scale is None else opacity_scale
    study.material = build_preclassified_material(f"Volumina pre {study.name}", scale)
    study.fields = {}
    study.tree = tree
    return study.material


def labels_tree(study: Study, opacity: float = 1.0) -> dict:
    """The 'labels' preset as a tree: every structure of the study's atlas in its table's
    color (core.labels.labels_function)."""
    table = study.atlas_table()
    if not table:
        raise VoluminaError("the 'labels' preset colors a label atlas, and this study has none; import it "
                            "with its label map (--labels, or the import dialog's Label map)")
    return tt.component(LABELS_FIELD, labels_function(table_colors(table), opacity))


def apply_labels(context, study: Study, opacity: float = 1.0):
    """Color the study's atlas structure by structure (the 'labels' preset), every engine."""
    return apply_tree(context, study, labels_tree(study, opacity))


def read_tree_file(path: str) -> dict:
    """A transfer-function tree from a JSON file, or a clear error."""
    try:
        if os.path.getsize(path) > MAX_TREE_FILE_BYTES:
            raise VoluminaError(f"'{path}' is larger than a transfer-function file can be "
                                f"({MAX_TREE_FILE_BYTES >> 20} MB); choose its JSON file")
        with open(path, "rb") as f:
            raw = f.read()
    except OSError as err:
        raise VoluminaError(f"cannot read '{path}': {err.strerror}") from err
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise VoluminaError(f"'{path}' is not a text file (not UTF-8 JSON); choose a "
                            "transfer-function .json file") from err
    try:
        return tt.from_json(text)
    except ParameterError as err:
        raise ParameterError(f"'{path}': {err}") from err


def save_tree(study: Study, path: str) -> str:
    """Write the study's tree, with its current weights and thresholds, as JSON."""
    tree = current_tree(study)
    if tree is None:
        raise VoluminaError("the study has no multidimensional transfer function to save")
    text = tt.to_json(tree)

    def write(tmp):
        with open(tmp, "w") as f:
            f.write(text)
    try:
        return write_atomically(path, write, ".json.tmp")
    except OSError as err:
        raise VoluminaError(f"cannot write '{path}': {err.strerror}") from err


def field_options(context, study: Study, tree_or_fields, **kw) -> FieldOptions:
    """FieldOptions for computing fields of ``study`` (a tree, or field names): the
    study's preset for visibility, the scene camera's direction when visibility is wanted."""
    names = tt.fields_used(tree_or_fields) if isinstance(tree_or_fields, dict) else set(tree_or_fields)
    opts = FieldOptions(visibility_preset=study.settings.preset, **kw)
    if "visibility" in names:
        opts.view_direction = camera_direction(context.scene)
    return opts


def mesh_in_study_space(context, study: Study, mesh_obj) -> tuple:
    """(vertices (n, 3) mm, faces (m, 3)) of ``mesh_obj`` as evaluated (modifiers applied),
    in the study's own space (its grids' world mm), triangulated."""
    if mesh_obj is None or mesh_obj.type != "MESH":
        raise VoluminaError("distance to a mesh needs a mesh object: pick one in 'Mesh'")
    evaluated = mesh_obj.evaluated_get(context.evaluated_depsgraph_get())
    mesh = evaluated.to_mesh()
    try:
        mesh.calc_loop_triangles()
        verts = np.empty(len(mesh.vertices) * 3)
        mesh.vertices.foreach_get("co", verts)
        faces = np.empty(len(mesh.loop_triangles) * 3, np.int64)
        mesh.loop_triangles.foreach_get("vertices", faces)
    finally:
        evaluated.to_mesh_clear()
    if faces.size == 0:
        raise VoluminaError(f"the mesh '{mesh_obj.name}' has no faces")
    m = np.array(study.obj.matrix_world.inverted() @ mesh_obj.matrix_world)
    verts = verts.reshape(-1, 3) @ m[:3, :3].T + m[:3, 3]
    return verts, faces.reshape(-1, 3)


def camera_direction(scene) -> tuple:
    """The world direction the scene camera looks along."""
    if scene.camera is None:
        raise VoluminaError("the scene has no active camera to bake visibility for")
    d = scene.camera.matrix_world.to_3x3() @ Vector((0.0, 0.0, -1.0))
    return tuple(d.normalized())


# --- what Volumina's ray casters render ------------------------------------------------------

@dataclass
class Classification:
    """One of ``tf``, ``tree``, ``preclassified`` is set; ``fields`` holds the arrays a tree
    reads (live Empty distances included, measured as the material measures them)."""
    tf: TransferFunction1D | None = None
    tree: dict | None = None
    fields: dict = dataclasses.field(default_factory=dict)
    preclassified: Preclassified | None = None


def live_distance_fields(study: Study, volume, specs) -> dict:
    """The distance arrays of a tree's live Empties ({'empty', 'kind'} each, in the order of
    core.transfer_tree.with_live_fields), as Cycles and EEVEE compute them in the shader
    (core.distance.distance_in_frame: the Empty's whole transform, the study object's
    current transform)."""
    out = {}
    for i, spec in enumerate(specs):
        empty = bpy.data.objects[spec["empty"]]
        to_frame = np.array(empty.matrix_world.inverted() @ study.obj.matrix_world)
        out[tt.live_field(i)] = distance_in_frame(volume, to_frame, spec["kind"], study.units_per_mm)
    return out


def for_renderers(study: Study, volume, frame: int = 0) -> Classification:
    """What the study's material renders at its frame ``frame``, as arrays for core.raycast
    and the GPU caster."""
    mat = study.material
    if mat is None or study.tree is None:
        return Classification(tf=study.preset_tf())
    if is_preclassified(study):
        color, sigma = study.preclassified_arrays(frame)
        return Classification(preclassified=Preclassified.from_extinction(color, sigma))
    tree = current_tree(study)
    check_live_empties(tree)
    fields = study.field_arrays(tt.grid_fields(tree), frame)
    tree, specs = tt.with_live_fields(tree)
    fields.update(live_distance_fields(study, volume, specs))
    return Classification(tree=tree, fields=fields)
