"""Rendering a study: camera and light framing, engine and quality, writing the image."""
from __future__ import annotations

import math
import os

import bpy
from mathutils import Vector

from ..core.errors import VoluminaError
from ..properties import QUALITY_ITEMS
from ..shaders.render_presets import apply_quality, fit_eevee_range
from .study_object import active_study

from ..properties import RENDERER_ITEMS as ENGINE_ITEMS
VIEW_DIRECTION = Vector((0.55, -1.0, 0.3)).normalized()  # from the study toward the camera


def world_bounds(obj):
    corners = [obj.matrix_world @ Vector(c) for c in obj.bound_box]
    lo = Vector([min(c[i] for c in corners) for i in range(3)])
    hi = Vector([max(c[i] for c in corners) for i in range(3)])
    return lo, hi


def frame_study(scene, obj, fov_deg: float = 30.0):
    """Aim a "Volumina Camera" and a key light at ``obj``, fitting its bounding box.
    Returns the camera and the (near, far) distances that enclose the study."""
    lo, hi = world_bounds(obj)
    centre, radius = (lo + hi) / 2, (hi - lo).length / 2
    cam = bpy.data.objects.get("Volumina Camera")
    if cam is None or cam.type != "CAMERA":
        cam = bpy.data.objects.new("Volumina Camera", bpy.data.cameras.new("Volumina Camera"))
    if cam.name not in scene.collection.objects:
        scene.collection.objects.link(cam)
    cam.data.angle = math.radians(fov_deg)
    rot = (-VIEW_DIRECTION).to_track_quat("-Z", "Y")
    # Closest distance at which all eight bounding-box corners fit the (square) frame.
    right, up = rot @ Vector((1, 0, 0)), rot @ Vector((0, 1, 0))
    tan_half = math.tan(cam.data.angle / 2) / 1.06          # 6 % margin
    distance = 0.0
    for c in (Vector((x, y, z)) for x in (lo.x, hi.x) for y in (lo.y, hi.y) for z in (lo.z, hi.z)):
        rel = c - centre
        towards = rel.dot(VIEW_DIRECTION)
        spread = max(abs(rel.dot(right)), abs(rel.dot(up)))
        distance = max(distance, towards + spread / tan_half)
    cam.location = centre + VIEW_DIRECTION * distance
    cam.rotation_euler = rot.to_euler()
    cam.data.clip_start = distance * 0.01
    cam.data.clip_end = distance * 4
    scene.camera = cam
    sun = bpy.data.objects.get("Volumina Key Light")
    if sun is None or sun.type != "LIGHT":
        sun = bpy.data.objects.new("Volumina Key Light", bpy.data.lights.new("Volumina Key Light", "SUN"))
    if sun.name not in scene.collection.objects:
        scene.collection.objects.link(sun)
    sun.data.energy = 4.0
    key = Vector((-0.4, -1.0, 0.8)).normalized()
    sun.rotation_euler = (-key).to_track_quat("-Z", "Y").to_euler()
    set_world_background(scene, (0.02, 0.02, 0.025), 1.0)
    return cam, (distance - radius, distance + radius)


def set_world_background(scene, color, strength: float) -> None:
    """The world's background color and strength (a world is made when the scene has none)."""
    if scene.world is None:
        scene.world = bpy.data.worlds.new("Volumina World")
    bg = scene.world.node_tree.nodes.get("Background")
    if bg is not None:
        bg.inputs["Color"].default_value = (*color, 1.0)
        bg.inputs["Strength"].default_value = strength


def render_study(context, filepath: str, engine: str = "CYCLES", size: int = 512,
                 samples: int = 0, quality: str = "preview", frame: bool = True) -> str:
    scene = context.scene
    obj = active_study(context)
    if obj is None:
        raise VoluminaError("there is no Volumina study in the scene; import one or load a sample first")
    from .classify import check_study_material
    check_study_material(obj)
    if size < 8 or size > 8192:
        raise VoluminaError(f"image size {size} is out of range (8 to 8192 pixels)")
    folder = os.path.dirname(os.path.abspath(filepath))
    os.makedirs(folder, exist_ok=True)
    if engine in ("VOLUMINA_GPU", "VOLUMINA_REF"):
        from .volumina_render import render_volumina
        if frame or scene.camera is None:
            context.view_layer.update()
            frame_study(scene, obj)
        context.view_layer.update()   # the camera's world matrix follows its new placement
        return render_volumina(context, obj, engine, os.path.abspath(filepath), int(size))
    scene.render.engine = engine
    apply_quality(scene, quality, samples or None)
    if frame or scene.camera is None:
        context.view_layer.update()   # a study created by a script has no world matrix yet
        _, (near, far) = frame_study(scene, obj)
        fit_eevee_range(scene, near, far)
    scene.volumina_quality = quality
    scene.render.resolution_x = scene.render.resolution_y = int(size)
    scene.render.resolution_percentage = 100
    scene.render.image_settings.file_format = "PNG"
    scene.render.filepath = os.path.abspath(filepath)
    from ..shaders.compositor import post_compositor
    from .volumina_render import post_spec
    settings = scene.volumina_render
    with post_compositor(scene, post_spec(settings) if settings.post != "NONE" else None), \
            outlined(context, obj, settings):
        bpy.ops.render.render(write_still=True)
    return os.path.abspath(filepath)


class outlined:
    """Context manager: the study's material draws outlines (shaders/outline_nodes.py) for
    one render when the scene asks for them, and is put back afterwards. The 'normal' and
    'curvature' fields they read are computed (and kept, cached) when missing."""

    def __init__(self, context, obj, settings):
        self.context, self.obj, self.settings = context, obj, settings
        self.mat = None

    def __enter__(self):
        if not self.settings.use_outline:
            return self
        from .classify import attached_fields, attach_fields
        need = [f for f in ("normal", "curvature") if f not in attached_fields(self.obj)
                and f not in self.obj.get("volumina_vectors", "")]
        if need:
            attach_fields(self.context, self.obj, need)
        from ..shaders.outline_nodes import apply_outline
        self.mat = self.obj.data.materials[0]
        s = self.settings
        apply_outline(self.mat, self.context.scene.camera, s.outline_thickness, s.outline_mode == "SHARP",
                      tuple(s.outline_color))
        return self

    def __exit__(self, *exc):
        if self.mat is not None:
            from ..shaders.outline_nodes import remove_outline
            remove_outline(self.mat)
        return False


class VOLUMINA_OT_render_study(bpy.types.Operator):
    """Render the study to an image file with a framed camera"""
    bl_idname = "volumina.render_study"
    bl_label = "Render Study"
    bl_options = {"REGISTER"}

    filepath: bpy.props.StringProperty(name="Output", subtype="FILE_PATH", default="//volumina.png")
    engine: bpy.props.EnumProperty(name="Engine", items=ENGINE_ITEMS, default="CYCLES")
    size: bpy.props.IntProperty(name="Size", default=512, min=8, max=8192)
    samples: bpy.props.IntProperty(name="Samples", default=0, min=0,
                                   description="0 keeps the quality preset's samples")
    quality: bpy.props.EnumProperty(name="Quality", items=QUALITY_ITEMS, default="preview")
    frame: bpy.props.BoolProperty(name="Frame camera", default=True)

    def execute(self, context):
        try:
            path = render_study(context, bpy.path.abspath(self.filepath), self.engine, self.size,
                                self.samples, self.quality, self.frame)
        except VoluminaError as err:
            self.report({"ERROR"}, f"Volumina: {err}")
            return {"CANCELLED"}
        if self.engine in ("VOLUMINA_GPU", "VOLUMINA_REF"):
            # Blender's render window does not show our engines' images: keep the result as
            # an image datablock to open in an Image Editor
            img = bpy.data.images.load(path, check_existing=True)
            img.reload()
        self.report({"INFO"}, f"Volumina: rendered {path}")
        return {"FINISHED"}


class VOLUMINA_OT_apply_quality(bpy.types.Operator):
    """Set Cycles and EEVEE volume quality from a preset"""
    bl_idname = "volumina.apply_quality"
    bl_label = "Apply Render Quality"
    bl_options = {"REGISTER", "UNDO"}

    quality: bpy.props.EnumProperty(name="Quality", items=QUALITY_ITEMS, default="preview")

    def execute(self, context):
        apply_quality(context.scene, self.quality)
        context.scene.volumina_quality = self.quality
        return {"FINISHED"}


CLASSES = (VOLUMINA_OT_render_study, VOLUMINA_OT_apply_quality)
