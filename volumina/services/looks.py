"""Applying a look (shaders/looks.py) to a study and its scene: the material's ambient,
albedo and anisotropy, Volumina's lights placed relative to the camera, the color
management, and for 'surface' the iso-surface modifier on the study object (removed again
for the other looks). Lights the user made are never touched; Volumina's own lights that a
look does not use are removed."""
from __future__ import annotations

import bpy
import numpy as np
from mathutils import Vector

from ..core.errors import VoluminaError
from ..core.transfer import TransferFunction1D
from ..shaders.looks import LIGHT_NAMES, LOOKS, surface_node_group
from ..shaders.volume_material import set_material_look
from .framing import set_world_background
from .study import Study, active_study
from .study_object import ambient_of

SURFACE_MODIFIER = "Volumina surface"


def surface_threshold(tf: TransferFunction1D) -> tuple[float, tuple]:
    """(threshold, color): where the function first reaches half its largest opacity, and
    its color a little above there (the tissue the surface shows)."""
    xs = np.linspace(min(x for x, _ in tf.opacity_points), max(x for x, _ in tf.opacity_points), 4096)
    a = tf.opacity(xs)
    if a.max() <= 0:
        raise VoluminaError("the transfer function is transparent everywhere: no surface to show")
    i = int(np.argmax(a >= 0.5 * a.max()))
    j = min(len(xs) - 1, i + int(np.argmax(a[i:] >= 0.95 * a.max())))
    return float(xs[i]), tuple(float(c) for c in tf.color(xs[j]))


def place_lights(scene, look: str) -> list:
    """The look's lights as suns placed relative to the scene camera (or to the world's
    front view without one); Volumina lights the look does not use are removed."""
    settings = LOOKS.value(look)
    wanted = {name for name, _, _ in settings.lights}
    for name in LIGHT_NAMES:
        obj = bpy.data.objects.get(name)
        if obj is not None and name not in wanted and obj.type == "LIGHT":
            bpy.data.objects.remove(obj)
    cam = scene.camera
    rot = cam.matrix_world.to_3x3().normalized() if cam is not None else None
    made = []
    for name, energy, towards in settings.lights:
        obj = bpy.data.objects.get(name)
        if obj is None or obj.type != "LIGHT":
            obj = bpy.data.objects.new(name, bpy.data.lights.new(name, "SUN"))
        if obj.name not in scene.collection.objects:
            scene.collection.objects.link(obj)
        obj.data.energy = energy
        d = Vector(towards).normalized()
        world = rot @ d if rot is not None else Vector((d.x, -d.z, d.y))   # front view: camera at -y
        obj.rotation_euler = (-world).to_track_quat("-Z", "Y").to_euler()
        made.append(obj)
    return made


def set_surface(study: Study, enabled: bool) -> None:
    """Add (or update) the iso-surface modifier on the study object, or remove it."""
    obj = study.obj
    old = obj.modifiers.get(SURFACE_MODIFIER)
    if old is not None:
        group = old.node_group
        obj.modifiers.remove(old)
        if group is not None and group.users == 0:
            bpy.data.node_groups.remove(group)
    if not enabled:
        return
    tf = study.preset_tf()
    threshold, color = surface_threshold(tf)
    mod = obj.modifiers.new(SURFACE_MODIFIER, "NODES")
    mod.node_group = surface_node_group(threshold - study.settings.value_offset, color)


def apply_look(context, study: Study, look: str) -> None:
    """The look on the study's material, the scene's lights and color management."""
    settings = LOOKS.value(look)
    scene = context.scene
    mat = study.material
    if mat is not None:
        ambient = settings.ambient
        if ambient is None:
            ambient = ambient_of(study.preset_tf()) if study.tree is None else 0.25
        set_material_look(mat, ambient, settings.albedo, settings.anisotropy)
    set_surface(study, look == "surface")
    place_lights(scene, look)
    scene.view_settings.view_transform = settings.view_transform
    scene.view_settings.look = settings.view_look
    scene.cycles.volume_bounces = max(scene.cycles.volume_bounces, settings.volume_bounces)


def apply_scene_look(context) -> None:
    """The look, background and transparency chosen in the scene's Volumina settings, on the
    scene and its active study: what choosing them in the panel does at once (one property
    change, so one undo step), with every piece (material, lights, world, color management)
    still editable afterwards."""
    settings = context.scene.volumina_render
    obj = active_study(context)
    if obj is not None:
        apply_look(context, Study(obj), settings.look)
    else:
        place_lights(context.scene, settings.look)
    set_world_background(context.scene, tuple(settings.background), 1.0)
    context.scene.render.film_transparent = settings.transparent
