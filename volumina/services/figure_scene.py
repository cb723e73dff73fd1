"""A figure's own scene: text, lines, filled shapes and pictures in the x-z plane, seen by
an orthographic camera looking along +y, rendered to a PNG (with its DPI) or an MP4.

Everything is emission (unlit) under the Standard view transform, so a pixel shows the
color it was given. Every datablock made is recorded in ``made`` (a blender_data.Made), so
the caller removes the scene and all of it afterwards: the user's scene is never changed.
Used by the cardiac figure, the study figure (orientation letters, scale bar, color bar)
and the assessment boards.
"""
from __future__ import annotations

import math
import os

import bpy
import numpy as np

from ..core.io.atomic import write_atomically
from ..core.io.png import png_complete
from ..core.lazy import lazy_module
from ..shaders.figure_materials import picture_material, unlit_material
from . import cancel
from .blender_data import blender_filepath
from .meshes import mesh_from_arrays

Image = lazy_module("PIL.Image")

INK = (0.0, 0.0, 0.0)              # text and lines on light paper (linear RGB; black: on a mid-tone color
                                   # the better of black and white then reaches WCAG's 4.5:1, as near black did not)
GREY = (0.06, 0.06, 0.065)         # secondary text (a dark grey on screen)
PAPER = (1.0, 1.0, 1.0)
LIGHT_INK = (0.85, 0.85, 0.85)     # text and lines on dark paper


def emission(name, color, made):
    """An unlit material of ``color`` (linear RGB), noted in ``made``."""
    mat = unlit_material(name, color)
    made.append(mat)
    return mat


def relative_luminance(rgb) -> float:
    """WCAG 2 relative luminance of a linear RGB color."""
    r, g, b = (float(c) for c in rgb[:3])
    return 0.2126 * r + 0.7152 * g + 0.0722 * b


def contrast_ratio(a, b) -> float:
    """WCAG 2 contrast ratio (1 to 21) of two linear RGB colors."""
    la, lb = sorted((relative_luminance(a), relative_luminance(b)))
    return (lb + 0.05) / (la + 0.05)


def is_dark(color) -> bool:
    """Whether text on ``color`` (linear RGB) should be light: white contrasts more than black."""
    return contrast_ratio(PAPER, color) > contrast_ratio(INK, color)


MIN_CONTRAST = 4.5     # WCAG AA for text: every label and value on whatever lies under it


def inks_on(background) -> tuple:
    """(ink, secondary ink) linear RGB for text on ``background``: the softer inks (LIGHT_INK,
    the greys) where they keep MIN_CONTRAST, else black or white, whichever contrasts more."""
    dark = is_dark(background)
    ink = LIGHT_INK if dark else INK
    if contrast_ratio(ink, background) < MIN_CONTRAST:
        ink = PAPER if dark else INK
    grey = (0.5, 0.5, 0.5) if dark else GREY
    return ink, grey if contrast_ratio(grey, background) >= MIN_CONTRAST else ink


class FigureScene:
    """The figure's scene and what goes into it (every datablock recorded in ``made``)."""

    def __init__(self, made, background=PAPER, transparent: bool = False, name: str = "Volumina figure"):
        self.made = made
        self.scene = bpy.data.scenes.new(name)
        made.append(self.scene)
        self.ink_rgb, self.grey_rgb = inks_on(background)
        self.ink = emission("Volumina figure ink", self.ink_rgb, made)
        self.grey = emission("Volumina figure grey", self.grey_rgb, made)
        self.paper = emission("Volumina figure paper", PAPER, made)
        world = bpy.data.worlds.new("Volumina figure world")
        made.append(world)
        world.node_tree.nodes["Background"].inputs["Color"].default_value = (*background[:3], 1.0)
        world.node_tree.nodes["Background"].inputs["Strength"].default_value = 1.0
        self.scene.world = world
        self.scene.render.film_transparent = transparent
        self.dynamic = set()         # text objects whose text changes between renders (kept as text)

    def link(self, obj):
        self.scene.collection.objects.link(obj)
        return obj

    def disc(self, name, x, z, r, y=-0.003, n=32, mat=None):
        """A filled circle (under a label), in front of the plot."""
        a = np.linspace(0, 2 * np.pi, n, endpoint=False)
        verts = np.concatenate([[[x, y, z]], np.stack([x + r * np.cos(a), np.full(n, y), z + r * np.sin(a)], 1)])
        k = np.arange(n)
        faces = np.stack([np.zeros(n, int), 1 + k, 1 + (k + 1) % n, np.zeros(n, int)], axis=1)
        return self._mesh_object(name, verts, faces, mat or self.paper)

    def _mesh_object(self, name, verts, faces, mat):
        """A mesh object of ``verts``/``faces`` in ``mat``, owned by the figure and shown in it."""
        me = mesh_from_arrays(name, verts, faces, 1.0)
        self.made.append(me)
        me.materials.append(mat)
        obj = bpy.data.objects.new(name, me)
        self.made.append(obj)
        return self.link(obj)

    def text(self, body, x, z, size, align="CENTER", mat=None, rotation=0.0):
        """Text centred vertically at (x, z); ``rotation`` (radians) turns it in the plane."""
        curve = bpy.data.curves.new("figure text", "FONT")
        self.made.append(curve)
        curve.body, curve.size, curve.align_x, curve.align_y = body, size, align, "CENTER"
        curve.materials.append(mat or self.ink)
        obj = bpy.data.objects.new("figure text", curve)
        self.made.append(obj)
        obj.location = (x, -0.005, z)
        obj.rotation_euler = (math.pi / 2, -rotation, 0.0)     # face the camera (looking along +y)
        return self.link(obj)

    def merge_text(self, keep=()):
        """Turn every text object (but those in ``keep``, whose text changes) into one mesh
        per material: EEVEE draws each text object on its own, and eighty labels cost a
        10-second render on software OpenGL where six meshes cost two."""
        texts = [o for o in self.scene.objects if o.type == "FONT" and o not in keep]
        if not texts:
            return
        layer = self.scene.view_layers[0]
        layer.update()
        depsgraph = layer.depsgraph
        groups: dict = {}
        for obj in texts:
            me = bpy.data.meshes.new_from_object(obj.evaluated_get(depsgraph))
            # its own placement (texts have no parent): matrix_world can be stale here after the
            # scene's frame_set (an animation's frames), which left every label flat at the origin
            me.transform(obj.matrix_basis)
            mat = obj.data.materials[0] if obj.data.materials else self.ink
            groups.setdefault(mat, []).append(me)
            self.scene.collection.objects.unlink(obj)
        for mat, meshes in groups.items():
            verts, loops, starts, totals, offset, base = [], [], [], [], 0, 0
            for me in meshes:
                n_v, n_l, n_p = len(me.vertices), len(me.loops), len(me.polygons)
                v = np.empty(n_v * 3, np.float32)
                me.vertices.foreach_get("co", v)
                li = np.empty(n_l, np.int32)
                me.loops.foreach_get("vertex_index", li)
                st, tt = np.empty(n_p, np.int32), np.empty(n_p, np.int32)
                me.polygons.foreach_get("loop_start", st)
                me.polygons.foreach_get("loop_total", tt)
                verts.append(v.reshape(-1, 3))
                loops.append(li + offset)
                starts.append(st + base)
                totals.append(tt)
                offset, base = offset + n_v, base + n_l
                bpy.data.meshes.remove(me)
            merged = bpy.data.meshes.new("figure text")
            self.made.append(merged)
            v, li = np.concatenate(verts), np.concatenate(loops)
            merged.vertices.add(len(v))
            merged.vertices.foreach_set("co", v.ravel())
            merged.loops.add(len(li))
            merged.loops.foreach_set("vertex_index", li)
            merged.polygons.add(int(sum(len(t) for t in totals)))
            merged.polygons.foreach_set("loop_start", np.concatenate(starts))
            merged.polygons.foreach_set("loop_total", np.concatenate(totals))
            merged.update(calc_edges=True)
            merged.materials.append(mat)
            obj = bpy.data.objects.new("figure text", merged)
            self.made.append(obj)
            self.link(obj)

    def quads(self, name, quads, mat=None, y=-0.002):
        """Filled quads in the x-z plane (lines, ticks), each ((x, z) * 4)."""
        q = np.asarray(quads, float).reshape(-1, 4, 2)
        verts = np.stack([q[..., 0], np.full(q.shape[:2], y), q[..., 1]], axis=-1).reshape(-1, 3)
        faces = np.arange(len(verts)).reshape(-1, 4)
        return self._mesh_object(name, verts, faces, mat or self.ink)

    def lines(self, name, segments, width, mat=None):
        """Line segments ((x0, z0), (x1, z1)) drawn ``width`` wide."""
        quads = []
        for (x0, z0), (x1, z1) in segments:
            d = np.array([x1 - x0, z1 - z0])
            n = np.array([-d[1], d[0]]) / max(np.linalg.norm(d), 1e-12) * width / 2
            p0, p1 = np.array([x0, z0]), np.array([x1, z1])
            quads.append([p0 - n, p1 - n, p1 + n, p0 + n])
        return self.quads(name, quads, mat)

    def frame(self, name, x0, z0, x1, z1, width, mat=None):
        """The outline of a rectangle."""
        return self.lines(name, [((x0, z0), (x1, z0)), ((x1, z0), (x1, z1)), ((x1, z1), (x0, z1)),
                                 ((x0, z1), (x0, z0))], width, mat)

    def picture(self, name, image, x, z, width, height, y=0.0):
        """A picture centred at (x, z), ``width`` x ``height``: ``image`` is a PNG path or an
        (h, w, 3|4) array of display (sRGB) values in 0-1, top row first. Its pixels are
        shown as they are (nearest texel, straight alpha over the paper)."""
        if isinstance(image, str):
            img = bpy.data.images.load(image, check_existing=False)
        else:
            arr = np.asarray(image, np.float32)
            if arr.shape[2] == 3:
                arr = np.concatenate([arr, np.ones(arr.shape[:2] + (1,), np.float32)], axis=2)
            img = bpy.data.images.new(name, arr.shape[1], arr.shape[0], alpha=True, float_buffer=True)
            img.colorspace_settings.name = "sRGB"        # the values are display colors
            img.pixels.foreach_set(np.ascontiguousarray(arr[::-1]).ravel())
            img.pack()
        self.made.append(img)
        me = bpy.data.meshes.new(name)
        self.made.append(me)
        hw, hh = width / 2, height / 2
        me.from_pydata([(-hw, 0, -hh), (hw, 0, -hh), (hw, 0, hh), (-hw, 0, hh)], [], [(0, 1, 2, 3)])
        me.uv_layers.new().data.foreach_set("uv", [0, 0, 1, 0, 1, 1, 0, 1])
        mat = picture_material(name, img)
        self.made.append(mat)
        me.materials.append(mat)
        obj = bpy.data.objects.new(name, me)
        self.made.append(obj)
        obj.location = (x, y, z)
        return self.link(obj)

    def camera(self, width: float, height: float, res_x: int, dpi: float = 150.0, engine: str = "BLENDER_EEVEE",
               samples: int = 16, centre=(0.0, 0.0)):
        """An orthographic camera seeing ``width`` x ``height`` around ``centre``; the render
        ``res_x`` pixels wide (the height follows), ``dpi`` written into the image."""
        cam = bpy.data.objects.new("figure camera", bpy.data.cameras.new("figure camera"))
        self.made += [cam.data, cam]
        cam.data.type, cam.data.sensor_fit = "ORTHO", "HORIZONTAL"
        cam.data.ortho_scale = width
        cam.location = (centre[0], -5.0, centre[1])
        cam.rotation_euler = (math.pi / 2, 0.0, 0.0)          # looking along +y, z up
        cam.data.clip_start, cam.data.clip_end = 0.1, 20.0
        self.link(cam)
        scene = self.scene
        scene.camera = cam
        r = scene.render
        r.engine = engine
        r.resolution_x = int(res_x)
        r.resolution_y = max(1, int(round(res_x * height / width)))
        r.resolution_percentage = 100
        r.ppm_factor, r.ppm_base = float(dpi), 0.0254            # pixels per inch, written into the PNG
        scene.view_settings.view_transform = "Standard"           # colors as authored
        scene.view_settings.look = "None"
        scene.cycles.samples, scene.cycles.use_denoising, scene.cycles.device = samples, False, "CPU"
        scene.eevee.taa_render_samples = samples
        return cam

    def render_region(self, path: str, base: str, box) -> str:
        """Render only ``box`` (x0, z0, x1, z1 in figure units) and write it over the figure
        ``base`` already rendered (a PNG) as the PNG ``path``: an animation's frames re-render
        only what moves (Cycles' border render), so each costs a part of a still."""
        self.merge_text(self.dynamic)
        r = self.scene.render
        cam = self.scene.camera
        width = cam.data.ortho_scale
        height = width * r.resolution_y / r.resolution_x
        x0, z0, x1, z1 = box
        fx = [min(max((x - cam.location.x) / width + 0.5, 0.0), 1.0) for x in (x0, x1)]
        fz = [min(max((z - cam.location.z) / height + 0.5, 0.0), 1.0) for z in (z0, z1)]
        r.use_border, r.use_crop_to_border = True, False
        r.border_min_x, r.border_max_x, r.border_min_y, r.border_max_y = fx[0], fx[1], fz[0], fz[1]
        part = path + ".part.png"
        try:
            self.render_still(part)
        finally:
            r.use_border = False
        with Image.open(base) as b, Image.open(part) as p:
            out, new = np.array(b), np.asarray(p.convert(b.mode))
            dpi = b.info.get("dpi")
        os.remove(part)
        W, H = r.resolution_x, r.resolution_y
        c0, c1 = int(round(fx[0] * W)) + 2, int(round(fx[1] * W)) - 2       # (2 px inside the border's edge)
        r0, r1 = int(round((1 - fz[1]) * H)) + 2, int(round((1 - fz[0]) * H)) - 2
        out[r0:r1, c0:c1] = new[r0:r1, c0:c1]
        return write_atomically(os.path.abspath(path), lambda tmp: Image.fromarray(out).save(
            tmp, format="PNG", **({"dpi": dpi} if dpi else {})), ".png")

    def render_still(self, path: str) -> str:
        """Render to the PNG ``path`` (written whole: Blender's own write, then a rename); the
        text but ``dynamic`` is merged into meshes first (merge_text)."""
        self.merge_text(self.dynamic)
        r = self.scene.render
        r.image_settings.file_format = "PNG"

        def write(tmp):
            r.filepath = blender_filepath(tmp)
            with bpy.context.temp_override(scene=self.scene):
                cancel.render(write_still=True, scene=self.scene.name)
        return write_atomically(os.path.abspath(path), write, ".png", complete=png_complete)
