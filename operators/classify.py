"""Derived fields and multidimensional transfer functions on a study object."""
from __future__ import annotations

import json

import bpy
import numpy as np
from mathutils import Vector

from ..core import transfer_tree as tt
from ..core import vdb
from ..core.derived import FieldOptions, compute_fields
from ..core.errors import VoluminaError
from ..core.transfer_tree import FIELDS
from ..shaders.tree_material import (MODELS, build_preclassified_material, build_tree_material,
                                     tree_with_current_values)
from .study_read import study_time_series, study_volume
from .study_object import active_study, cache_dir, progress_reporter

FIELD_ITEMS = [(f, f.replace("_", " ").capitalize(), f"Derived field '{f}'") for f in FIELDS if f != "scalar"] + [
    ("normal", "Normal", "Unit gradient vectors as a vector grid 'normal' (object space), for shading and outlines")]


def _repoint(obj, path: str) -> None:
    """Point the study at a newly written .vdb; if Blender cannot load it, go back."""
    data = obj.data
    old = data.filepath
    data.filepath = path
    data.grids.load()
    if not data.grids.is_loaded:
        message = data.grids.error_message
        data.filepath = old
        data.grids.load()
        raise VoluminaError(f"Blender could not load the new grids: {message}")


def attached_fields(obj) -> dict:
    """{field: (min, max)} of the fields attached to a study object ('scalar' always)."""
    s = obj.volumina
    ranges = {"scalar": (s.value_min, s.value_max)}
    ranges.update({k: tuple(v) for k, v in json.loads(obj.get("volumina_fields", "{}")).items()})
    ranges.update({f"label:{name}": (0.0, 1.0) for name in json.loads(obj.get("volumina_labels", "{}"))})
    return ranges


def grid_names(obj) -> dict:
    """Field name -> grid name for the fields whose grid is not named like the field."""
    return {"scalar": "value",
            **{f"label:{n}": g for n, g in json.loads(obj.get("volumina_labels", "{}")).items()}}


def _with_gpu_edt(options: FieldOptions | None, names) -> FieldOptions:
    """The options with the GPU distance-transform pass (shaders/gpu_edt.py) when asked for
    (``gpu_edt``), a distance to an iso-surface or a mesh is wanted and Blender's gpu module
    works here; the NumPy pass otherwise (same results). Opt-in: on this project's
    software OpenGL (llvmpipe) it is no faster than core/edt.py, and it is untested on
    hardware drivers."""
    import dataclasses
    o = options or FieldOptions()
    if (not o.gpu_edt or "distance" not in names or o.distance_kind not in ("isosurface", "mesh")
            or o.line_pass is not None):
        return o
    from ..shaders.gpu_raycast import GPUUnavailable
    try:
        from ..shaders.gpu_edt import GPULinePass
        return dataclasses.replace(o, line_pass=GPULinePass())
    except GPUUnavailable:
        return o


def attach_fields(context, obj, names, options: FieldOptions | None = None) -> dict:
    """Compute ``names`` and rewrite the object's grids with them (cached by content).
    Nothing on the object changes unless every step succeeds."""
    names = [n for n in names if n not in ("scalar",) and not n.startswith("label:")]
    if not names:
        return attached_fields(obj)
    wm = context.window_manager
    wm.progress_begin(0.0, 1.0)
    try:
        volume = study_time_series(obj) if obj.data.is_sequence else study_volume(obj)
        keep = {k: None for k in json.loads(obj.get("volumina_fields", "{}"))}
        wanted = list(dict.fromkeys([*keep, *names]))
        options = _with_gpu_edt(options, wanted)
        arrays = compute_fields(volume, wanted, options, progress=progress_reporter(wm))
        manifest = vdb.cached_study(volume, cache_dir(), progress=progress_reporter(wm), extra=arrays)
    finally:
        wm.progress_end()
    _repoint(obj, manifest["files"][0])
    obj["volumina_fields"] = json.dumps(manifest["ranges"])
    return attached_fields(obj)


def apply_tree(context, obj, tree: dict, model: str = "emission-absorption",
               options: FieldOptions | None = None, opacity_scale: float | None = None):
    """Classify ``obj`` with a multidimensional transfer function, computing the fields it
    needs first. The previous material stays if anything fails."""
    tt.validate(tree)
    missing = [f for f in tt.fields_used(tree) if f.startswith("label:") and f not in attached_fields(obj)]
    if missing:
        have = [f for f in attached_fields(obj) if f.startswith("label:")]
        raise VoluminaError(f"the study has no {', '.join(missing)} (its labels: "
                            f"{', '.join(have) or 'none'}); import a study with that segmentation")
    check_live_empties(tree)
    need = [f for f in tt.grid_fields(tree) if f not in attached_fields(obj)]
    ranges = attach_fields(context, obj, need, options) if need else attached_fields(obj)
    scale = obj.volumina.opacity_scale if opacity_scale is None else opacity_scale
    mat = build_tree_material(f"Volumina tree {obj.name}", tree, ranges, scale, model,
                              grid_names=grid_names(obj), units_per_mm=obj.volumina.mm_to_units)
    if obj.data.materials:
        obj.data.materials[0] = mat
    else:
        obj.data.materials.append(mat)
    obj["volumina_tree"] = json.dumps(tree)
    return mat


def check_live_empties(tree: dict) -> None:
    missing = sorted(n for n in tt.live_empties(tree) if bpy.data.objects.get(n) is None)
    if missing:
        raise VoluminaError(f"the Empty {', '.join(repr(m) for m in missing)} that drives a "
                            "distance cut or lens no longer exists; add it back or load another "
                            "transfer function")


def check_study_material(obj) -> None:
    """Before rendering: a tree whose Empties were deleted is an error, not a silent
    change of the image."""
    if "volumina_tree" in obj:
        check_live_empties(json.loads(obj["volumina_tree"]))


def apply_tree_preclassified(context, obj, tree: dict, options: FieldOptions | None = None,
                             opacity_scale: float | None = None):
    """Pre-classification (3.1.1): evaluate ``tree`` in NumPy at the data's resolution and
    bake color and extinction into grids; the material then only reads them."""
    tt.validate(tree)
    if tt.live_empties(tree):
        raise VoluminaError("live Empty distances exist only in the shader: use post-classification")
    wm = context.window_manager
    wm.progress_begin(0.0, 1.0)
    try:
        volume = study_volume(obj)
        names = sorted(tt.grid_fields(tree))
        fields = compute_fields(volume, names, _with_gpu_edt(options, names))
        fields["scalar"] = volume.data
        fields.update({f"label:{n}": m for n, m in volume.labels.items()})
        color, sigma = tt.preclassify(tree, fields)
        manifest = vdb.cached_study(volume, cache_dir(), progress=progress_reporter(wm),
                                    extra={"pre_color": color, "pre_sigma": sigma})
    finally:
        wm.progress_end()
    _repoint(obj, manifest["files"][0])
    scale = obj.volumina.opacity_scale if opacity_scale is None else opacity_scale
    mat = build_preclassified_material(f"Volumina pre {obj.name}", scale)
    obj.data.materials[0] = mat
    obj["volumina_fields"] = "{}"
    obj["volumina_tree"] = json.dumps(tree)
    return mat


def rebuild_tree_material(obj) -> None:
    """Rebuild a study's tree (or pre-classified) material for a new opacity scale, keeping
    the weights and thresholds as they are now on its sockets. No field is recomputed."""
    mat = obj.data.materials[0]
    tree = json.loads(obj["volumina_tree"])
    scale = obj.volumina.opacity_scale
    if "volumina_tunables" in mat:
        tree = tree_with_current_values(mat, tree)
        new = build_tree_material(mat.name, tree, attached_fields(obj), scale,
                                  mat.get("volumina_model", "emission-absorption"),
                                  grid_names=grid_names(obj), units_per_mm=obj.volumina.mm_to_units)
        obj["volumina_tree"] = json.dumps(tree)
    else:
        new = build_preclassified_material(mat.name, scale)
    obj.data.materials[0] = new


def mesh_in_study_space(context, study, mesh_obj) -> tuple:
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
    m = np.array(study.matrix_world.inverted() @ mesh_obj.matrix_world)
    verts = verts.reshape(-1, 3) @ m[:3, :3].T + m[:3, 3]
    return verts, faces.reshape(-1, 3)


def camera_direction(scene) -> tuple:
    if scene.camera is None:
        raise VoluminaError("the scene has no active camera to bake visibility for")
    d = scene.camera.matrix_world.to_3x3() @ Vector((0.0, 0.0, -1.0))
    return tuple(d.normalized())


class VOLUMINA_OT_compute_fields(bpy.types.Operator):
    """Compute derived fields (gradient magnitude, curvature, distance, visibility) and attach them as grids"""
    bl_idname = "volumina.compute_fields"
    bl_label = "Compute Fields"
    bl_options = {"REGISTER", "UNDO"}

    fields: bpy.props.EnumProperty(name="Fields", items=FIELD_ITEMS, options={"ENUM_FLAG"},
                                   default={"gradient_magnitude"})
    gradient_method: bpy.props.EnumProperty(name="Gradient", items=[
        ("central", "Central (6)", "Central differences, Eq. 3.4"),
        ("sobel27", "27 neighbours", "Smoother 3x3x3 stencil")], default="sobel27")
    distance_kind: bpy.props.EnumProperty(name="Distance to", items=[
        ("point", "Point", "Focal point"), ("plane", "Plane", "Signed distance to a plane"),
        ("isosurface", "Iso-surface", "Signed distance to an iso-surface of the data"),
        ("mesh", "Mesh", "Distance to a mesh object (signed, negative inside, when it is closed)")],
        default="point")
    mesh_object: bpy.props.StringProperty(name="Mesh", description="Mesh object for distance to a mesh")
    distance_point: bpy.props.FloatVectorProperty(name="Point (mm)", size=3)
    distance_normal: bpy.props.FloatVectorProperty(name="Normal", size=3, default=(0, 0, 1))
    iso_value: bpy.props.FloatProperty(name="Iso value", default=300.0)
    gpu_edt: bpy.props.BoolProperty(
        name="GPU distance transform", default=False,
        description="Compute exact distances to iso-surfaces and meshes with a GPU compute shader "
                    "(same results; for hardware GPUs: on software OpenGL no faster than the CPU)")

    def execute(self, context):
        obj = active_study(context)
        if obj is None:
            self.report({"ERROR"}, "Volumina: no study in the scene")
            return {"CANCELLED"}
        try:
            opts = FieldOptions(gradient_method=self.gradient_method, distance_kind=self.distance_kind,
                                distance_point=tuple(self.distance_point),
                                distance_normal=tuple(self.distance_normal), iso_value=self.iso_value,
                                visibility_preset=obj.volumina.preset, gpu_edt=self.gpu_edt)
            if "visibility" in self.fields:
                opts.view_direction = camera_direction(context.scene)
            if "distance" in self.fields and self.distance_kind == "mesh":
                opts.mesh = mesh_in_study_space(context, obj, bpy.data.objects.get(self.mesh_object))
            ranges = attach_fields(context, obj, sorted(self.fields), opts)
        except VoluminaError as err:
            self.report({"ERROR"}, f"Volumina: {err}")
            return {"CANCELLED"}
        self.report({"INFO"}, f"Volumina: fields {', '.join(sorted(ranges))}")
        return {"FINISHED"}

    def draw(self, context):
        layout = self.layout
        for name in ("fields", "gradient_method", "distance_kind"):
            layout.prop(self, name)
        kind = self.distance_kind
        if kind in ("point", "plane"):
            layout.prop(self, "distance_point")
        if kind == "plane":
            layout.prop(self, "distance_normal")
        if kind == "isosurface":
            layout.prop(self, "iso_value")
        if kind == "mesh":
            layout.prop_search(self, "mesh_object", context.scene, "objects")


class VOLUMINA_OT_load_transfer_tree(bpy.types.Operator):
    """Classify the study with a multidimensional transfer function from a JSON file"""
    bl_idname = "volumina.load_transfer_tree"
    bl_label = "Load Transfer Function"
    bl_options = {"REGISTER", "UNDO"}

    filepath: bpy.props.StringProperty(subtype="FILE_PATH")
    model: bpy.props.EnumProperty(name="Optical model", items=[(m, m, m) for m in MODELS],
                                  default="emission-absorption")

    def execute(self, context):
        obj = active_study(context)
        try:
            if obj is None:
                raise VoluminaError("no study in the scene")
            try:
                with open(bpy.path.abspath(self.filepath)) as f:
                    text = f.read()
            except OSError as err:
                raise VoluminaError(f"cannot read '{self.filepath}': {err.strerror}") from err
            opts = FieldOptions(visibility_preset=obj.volumina.preset)
            if "visibility" in tt.fields_used(tt.from_json(text)):
                opts.view_direction = camera_direction(context.scene)
            apply_tree(context, obj, tt.from_json(text), self.model, opts)
        except VoluminaError as err:
            self.report({"ERROR"}, f"Volumina: {err}")
            return {"CANCELLED"}
        return {"FINISHED"}

    def invoke(self, context, event):
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}


class VOLUMINA_OT_save_transfer_tree(bpy.types.Operator):
    """Save the study's multidimensional transfer function, with its current weights and thresholds, as JSON"""
    bl_idname = "volumina.save_transfer_tree"
    bl_label = "Save Transfer Function"

    filepath: bpy.props.StringProperty(subtype="FILE_PATH", default="//transfer_function.json")

    def execute(self, context):
        obj = active_study(context)
        if obj is None or "volumina_tree" not in obj or not obj.data.materials:
            self.report({"ERROR"}, "Volumina: the study has no multidimensional transfer function to save")
            return {"CANCELLED"}
        tree = tree_with_current_values(obj.data.materials[0], json.loads(obj["volumina_tree"]))
        path = bpy.path.abspath(self.filepath)
        tmp = path + ".tmp"
        try:
            with open(tmp, "w") as f:
                f.write(tt.to_json(tree))
            import os
            os.replace(tmp, path)
        except OSError as err:
            self.report({"ERROR"}, f"Volumina: cannot write '{path}': {err.strerror}")
            return {"CANCELLED"}
        self.report({"INFO"}, f"Volumina: saved {path}")
        return {"FINISHED"}

    def invoke(self, context, event):
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}


CLASSES = (VOLUMINA_OT_compute_fields, VOLUMINA_OT_load_transfer_tree, VOLUMINA_OT_save_transfer_tree)
