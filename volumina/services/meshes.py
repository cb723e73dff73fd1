"""Blender meshes from NumPy arrays (vertices in mm, quads with a repeated vertex for
triangles) and their per-vertex or per-face attributes."""
from __future__ import annotations

import bpy
import numpy as np

from ..core.errors import VoluminaError


def mesh_from_arrays(name, verts, faces, units_per_mm):
    """A mesh from vertices (n, 3) mm and faces (m, 4) (a repeated vertex marks a triangle)."""
    faces = np.asarray(faces)
    # a repeated vertex marks a triangle: keep each corner once, in order
    loops = [f[np.r_[True, f[1:] != f[:-1]] & np.r_[np.ones(len(f) - 1, bool), f[-1] != f[0]]]
             if len(set(f)) < 4 else f for f in faces]
    sizes = np.array([len(loop) for loop in loops])
    me = bpy.data.meshes.new(name)
    me.vertices.add(len(verts))
    me.vertices.foreach_set("co", (np.asarray(verts, np.float32) * units_per_mm).ravel())
    me.loops.add(int(sizes.sum()))
    me.loops.foreach_set("vertex_index", np.concatenate(loops).astype(np.int32))
    me.polygons.add(len(loops))
    me.polygons.foreach_set("loop_start", np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int32))
    me.polygons.foreach_set("loop_total", sizes.astype(np.int32))
    me.update(calc_edges=True)
    if me.validate(verbose=False):
        raise VoluminaError(f"the {name} mesh had invalid geometry (Blender's validator fixed it); "
                            "check the contours")
    return me


def float_attribute(me, name, values, domain):
    a = me.attributes.new(name, "FLOAT", domain)
    a.data.foreach_set("value", np.nan_to_num(np.asarray(values, np.float32), nan=np.nan).ravel())


def color_attribute(me, name, rgb, domain):
    c = me.color_attributes.new(name, "FLOAT_COLOR", domain)
    rgba = np.concatenate([rgb, np.ones(rgb.shape[:-1] + (1,))], axis=-1).astype(np.float32)
    c.data.foreach_set("color", rgba.ravel())


def mesh_from_triangles(name, verts, tris, units_per_mm=1.0):
    """A mesh from vertices (n, 3) and triangles (m, 3), every array set at once (a surface
    of a million triangles in a second)."""
    tris = np.asarray(tris, np.int32)
    me = bpy.data.meshes.new(name)
    me.vertices.add(len(verts))
    me.vertices.foreach_set("co", (np.asarray(verts, np.float32) * units_per_mm).ravel())
    me.loops.add(tris.size)
    me.loops.foreach_set("vertex_index", tris.ravel())
    me.polygons.add(len(tris))
    me.polygons.foreach_set("loop_start", np.arange(0, tris.size, 3, dtype=np.int32))
    me.polygons.foreach_set("loop_total", np.full(len(tris), 3, np.int32))
    me.update(calc_edges=True)
    me.validate(verbose=False)
    return me
