"""Labelled figures from picture arrays: each panel is an image (core/assess/draw.py output)
with a title and axis labels, laid out in a row and rendered by EEVEE in a scene of its own
that is removed afterwards (the user's scene and data stay as they were)."""
from __future__ import annotations

import math
import os

import bpy
import numpy as np

from .blender_data import remove_made

UNIT = 0.01      # Blender units per 100 pixels of a panel


def _image(name, arr):
    h, w = arr.shape[:2]
    img = bpy.data.images.new(name, w, h, float_buffer=True, alpha=True)
    img.colorspace_settings.name = "sRGB"      # the pictures hold display colors
    img.pixels.foreach_set(np.ascontiguousarray(arr[::-1], np.float32).ravel())
    img.pack()
    return img


def _plane(name, img, x, width, height, made):
    me = bpy.data.meshes.new(name)
    hw, hh = width / 2, height / 2
    me.from_pydata([(-hw, 0, -hh), (hw, 0, -hh), (hw, 0, hh), (-hw, 0, hh)], [], [(0, 1, 2, 3)])
    uv = me.uv_layers.new()
    uv.data.foreach_set("uv", [0, 0, 1, 0, 1, 1, 0, 1])
    mat = bpy.data.materials.new(name)
    nt = mat.node_tree
    nt.nodes.clear()
    tex = nt.nodes.new("ShaderNodeTexImage")
    tex.image, tex.interpolation = img, "Closest"
    em = nt.nodes.new("ShaderNodeEmission")
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    nt.links.new(tex.outputs["Color"], em.inputs["Color"])
    nt.links.new(em.outputs[0], out.inputs["Surface"])
    me.materials.append(mat)
    obj = bpy.data.objects.new(name, me)
    obj.location = (x, 0, 0)
    made += [me, mat, obj]
    return obj


def _text(name, body, loc, size, made, rot=0.0, align="CENTER"):
    curve = bpy.data.curves.new(name, "FONT")
    curve.body, curve.size, curve.align_x, curve.align_y = body, size, align, "CENTER"
    obj = bpy.data.objects.new(name, curve)
    obj.location = loc
    obj.rotation_euler = (math.pi / 2, rot, 0.0)
    mat = bpy.data.materials.new(name)
    nt = mat.node_tree
    nt.nodes.clear()
    em = nt.nodes.new("ShaderNodeEmission")
    em.inputs["Color"].default_value = (0.92, 0.92, 0.92, 1.0)
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    nt.links.new(em.outputs[0], out.inputs["Surface"])
    curve.materials.append(mat)
    made += [curve, mat, obj]
    return obj


def render_board(panels, path: str, pixels_per_unit: float = 100 / UNIT) -> str:
    """``panels``: [(image (h, w, 4), title, x label, y label or "")]; one PNG at ``path``."""
    made = []
    scene = bpy.data.scenes.new("Volumina figure")
    made_scene = scene
    try:
        px = 1.0 / pixels_per_unit
        gap = 70 * px                                   # between panels, room for y labels
        widths = [p[0].shape[1] * px for p in panels]
        heights = [p[0].shape[0] * px for p in panels]
        total = sum(widths) + gap * (len(panels) + 1)
        x = -total / 2 + gap
        objs = []
        text = 15 * px
        for i, (arr, title, xlabel, ylabel) in enumerate(panels):
            w, h = widths[i], heights[i]
            cx = x + w / 2
            objs.append(_plane(f"panel {i}", _image(f"panel {i}", arr), cx, w, h, made))
            objs.append(_text(f"title {i}", title, (cx, -0.001, h / 2 + 1.6 * text), text * 1.2, made))
            if xlabel:
                objs.append(_text(f"x {i}", xlabel, (cx, -0.001, -h / 2 - 1.3 * text), text, made))
            if ylabel:
                objs.append(_text(f"y {i}", ylabel, (cx - w / 2 - 1.2 * text, -0.001, 0.0), text, made,
                                  rot=math.pi / 2))
            x += w + gap
        for o in objs:
            scene.collection.objects.link(o)
        cam = bpy.data.objects.new("figure camera", bpy.data.cameras.new("figure camera"))
        made += [cam.data, cam]
        cam.data.type = "ORTHO"
        span_h = max(heights) + 6 * text
        cam.data.ortho_scale = max(total * 1.04, span_h * total / max(span_h, 1e-9))
        cam.location = (0, -1, 0)
        cam.rotation_euler = (math.pi / 2, 0, 0)
        scene.collection.objects.link(cam)
        scene.camera = cam
        scene.world = bpy.data.worlds.new("figure world")
        made.append(scene.world)
        scene.world.node_tree.nodes["Background"].inputs["Color"].default_value = (0.08, 0.08, 0.09, 1)
        scene.render.engine = "BLENDER_EEVEE"
        scene.eevee.taa_render_samples = 4
        scene.view_settings.view_transform = "Standard"
        res_x = int(round(total * pixels_per_unit * 1.04))
        scene.render.resolution_x = res_x
        scene.render.resolution_y = int(round(span_h * pixels_per_unit * 1.04))
        cam.data.sensor_fit = "HORIZONTAL"
        scene.render.resolution_percentage = 100
        scene.render.image_settings.file_format = "PNG"
        os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
        scene.render.filepath = os.path.abspath(path)
        with bpy.context.temp_override(scene=scene):
            bpy.ops.render.render(write_still=True, scene=scene.name)
        return os.path.abspath(path)
    finally:
        bpy.data.scenes.remove(made_scene)
        remove_made(made)
        for img in [i for i in bpy.data.images if i.name.startswith("panel ")]:
            bpy.data.images.remove(img)
