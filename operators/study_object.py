"""Turning a core Volume into a Blender volume object (the one place this happens)."""
from __future__ import annotations

import json
import os

import bpy

from ..core import vdb
from ..core.errors import VoluminaError
from ..core.transfer import preset as tf_preset
from ..shaders.volume_material import LUT_SIZE, build_volume_material, set_density_scale, set_lut

ROOT_PACKAGE = __package__.rpartition(".")[0]


def cache_dir() -> str:
    """The OpenVDB cache: ``VOLUMINA_CACHE`` if set, else the extension's user directory
    (a user-writable folder outside the install folder that survives upgrades)."""
    env = os.environ.get("VOLUMINA_CACHE")
    if env:
        os.makedirs(env, exist_ok=True)
        return env
    if ROOT_PACKAGE.startswith("bl_ext."):
        return bpy.utils.extension_path_user(ROOT_PACKAGE, path="cache", create=True)
    # Loaded as a plain package (bpy module scripts, tests): the same place it would have
    # as an extension of the user repository.
    path = bpy.utils.user_resource("EXTENSIONS", path=os.path.join(".user", "user_default",
                                                                     "volumina", "cache"))
    os.makedirs(path, exist_ok=True)
    return path


def progress_reporter(wm):
    def report(fraction, what):
        wm.progress_update(min(max(fraction, 0.0), 1.0))
        if bpy.app.background:
            print(f"volumina: {what} {100 * fraction:.0f}%", flush=True)
    return report


def create_study_object(context, volume, preset: str = "ct-bone", opacity_scale: float = 1.0,
                        mm_to_units: float = 0.001) -> bpy.types.Object:
    """Write (or reuse) the study's grids and add a volume object with its material to the
    active collection. On any failure every datablock made here is removed again."""
    tf = tf_preset(preset)  # fails before anything is made
    if mm_to_units <= 0:
        raise VoluminaError("units per mm must be positive")
    wm = context.window_manager
    wm.progress_begin(0.0, 1.0)
    made = []
    try:
        manifest = vdb.cached_study(volume, cache_dir(), progress=progress_reporter(wm))
        data = bpy.data.volumes.new(volume.name)
        made.append(data)
        data.filepath = manifest["files"][0]
        # Density and step size in object space: the object's units are the grid's
        # millimetres, so extinction stays per mm whatever the scene scale.
        data.render.space = "OBJECT"
        data.grids.load()  # checks the first file; a sequence's frames load per scene frame
        if not data.grids.is_loaded or "density" not in {g.name for g in data.grids}:
            raise VoluminaError(f"Blender could not load the written grids: "
                                f"{data.grids.error_message or 'no density grid'}")
        if len(manifest["files"]) > 1:
            data.is_sequence = True
            data.frame_start = 1   # scene frame f shows file _000f
            data.frame_duration = len(manifest["files"])
            data.sequence_mode = "REPEAT"
        obj = bpy.data.objects.new(volume.name, data)
        made.append(obj)
        obj.scale = (mm_to_units,) * 3
        s = obj.volumina
        s.is_study = True
        s.source = volume.meta.get("source", "")
        s.modality, s.unit = volume.modality, volume.unit
        s.dims = tuple(reversed(volume.shape))
        s.frames = len(manifest["files"])
        s.spacing = tuple(reversed(volume.spacing))
        s.value_min, s.value_max = manifest["domain"]
        s.mm_to_units = mm_to_units
        obj["volumina_labels"] = json.dumps(manifest.get("labels", {}))
        s.preset = preset              # no material yet, so these updates rebuild nothing
        s.opacity_scale = opacity_scale
        mat = build_volume_material(f"Volumina {obj.name}",
                                    tf.lut(LUT_SIZE, manifest["domain"]),
                                    opacity_scale, _ambient(tf))
        made.append(mat)
        made.append(mat.node_tree.nodes["Transfer function"].image)
        data.materials.append(mat)
        context.collection.objects.link(obj)
        return obj
    except BaseException:
        remove_made(made)
        raise
    finally:
        wm.progress_end()


def _ambient(tf) -> float:
    return 0.25 if not tf.shading else 2.5 * tf.shading.get("ambient", 0.1)


def _remove(block) -> None:
    """Remove one datablock this add-on made (objects, volumes, meshes, curves, materials,
    images, cameras, lights, worlds); one already gone with its owner is skipped."""
    coll = {bpy.types.Object: bpy.data.objects, bpy.types.Volume: bpy.data.volumes,
            bpy.types.Mesh: bpy.data.meshes, bpy.types.Curve: bpy.data.curves,
            bpy.types.Material: bpy.data.materials, bpy.types.Image: bpy.data.images,
            bpy.types.Camera: bpy.data.cameras, bpy.types.Light: bpy.data.lights,
            bpy.types.World: bpy.data.worlds}
    for kind, where in coll.items():
        if isinstance(block, kind):
            try:
                where.remove(block)
            except ReferenceError:
                return  # already gone with its owner (a material's image, say)
            return


def remove_made(blocks) -> None:
    """Undo a half-finished build: remove ``blocks``, the last made first."""
    for block in reversed(list(blocks)):
        _remove(block)


def refresh_material(obj, preset_changed: bool = False) -> None:
    """Follow the panel: a new preset (re)builds the 1D material, replacing any
    multidimensional one; a new opacity scale updates whichever material the study has."""
    s = obj.volumina
    if not s.is_study or not obj.data.materials:
        return
    mat = obj.data.materials[0]
    is_1d = mat is not None and "Transfer function" in mat.node_tree.nodes
    if preset_changed or mat is None or (not is_1d and "volumina_tree" not in obj):
        tf = tf_preset(s.preset)
        lut = tf.lut(LUT_SIZE, (s.value_min, s.value_max))
        if is_1d:
            set_lut(mat, lut)
            set_density_scale(mat, s.opacity_scale)
        else:
            obj.data.materials[0] = build_volume_material(f"Volumina {obj.name}", lut,
                                                          s.opacity_scale, _ambient(tf))
            if "volumina_tree" in obj:
                del obj["volumina_tree"]
        return
    if is_1d:
        set_density_scale(mat, s.opacity_scale)
        return
    from .classify import rebuild_tree_material   # a tree or pre-classified material
    rebuild_tree_material(obj)


def active_study(context):
    obj = context.active_object
    if obj is not None and obj.type == "VOLUME" and obj.volumina.is_study:
        return obj
    for obj in context.scene.objects:
        if obj.type == "VOLUME" and obj.volumina.is_study:
            return obj
    return None
