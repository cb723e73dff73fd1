"""Surfaces written as files people print, put on slides and open in a browser, each written
atomically:

- STL (binary, millimetres: what slicers for 3D printers expect), every mesh checked closed
  and manifold (trimesh) first: one that is not is written with a note of what is open;
- OBJ with its MTL (one object and material per structure, Kd its color), millimetres;
- PLY (binary) with each vertex's color (sRGB bytes), millimetres;
- glTF binary (.glb): metres and +Y up as glTF says (patient left +X, superior +Y, anterior
  +Z), one node per structure with its name and a PBR material of its color (linear
  baseColorFactor), written by trimesh.

Surfaces come in patient LPS millimetres (core/surfaces.py Surface: name, linear color,
vertices, faces) or as trimesh meshes with vertex colors (the LV model)."""
from __future__ import annotations

import os

import numpy as np

from ..errors import ParameterError
from ..lazy import lazy_module
from .atomic import write_atomically
from .png import to_srgb8

trimesh = lazy_module("trimesh")

MESH_FORMATS = (".stl", ".obj", ".ply", ".glb")
LPS_TO_GLTF = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])   # (x, z, -y): Y up, Z to the viewer


def srgb8(linear) -> np.ndarray:
    """Linear RGB (..., 3) in 0-1 -> display sRGB bytes (png.to_srgb8's encoding)."""
    c = np.asarray(linear, float)
    return to_srgb8(c.reshape(1, -1, 3)).reshape(c.shape)


def mesh_of(surface):
    """A trimesh of a Surface (vertices merged, nothing else changed)."""
    return trimesh.Trimesh(np.asarray(surface.vertices, float), np.asarray(surface.faces, np.int64), process=True)


def closed_note(mesh, name: str) -> str | None:
    """None for a closed, manifold, consistently wound mesh (what a printer needs), else a
    note saying what is open."""
    if mesh.is_watertight and mesh.is_winding_consistent:
        return None
    edges = mesh.edges_sorted
    _, counts = np.unique(edges, axis=0, return_counts=True)
    open_edges = int((counts == 1).sum())
    over = int((counts > 2).sum())
    return (f"{name} is not closed: {open_edges} open edge(s), {over} edge(s) shared by more than two triangles; "
            "a printer's slicer may need it repaired")


def write_stl(path: str, surfaces, notes: list) -> str:
    """All ``surfaces`` in one binary STL (millimetres), each checked closed first."""
    meshes = [mesh_of(s) for s in surfaces]
    for m, s in zip(meshes, surfaces):
        note = closed_note(m, s.name)
        if note:
            notes.append(note)
    joined = trimesh.util.concatenate(meshes) if len(meshes) > 1 else meshes[0]
    return write_atomically(path, lambda tmp: joined.export(tmp, file_type="stl"), ".stl")


def write_obj(path: str, surfaces) -> str:
    """An OBJ (millimetres) with its MTL beside it: one object and material a structure."""
    mtl_path = os.path.splitext(path)[0] + ".mtl"
    names = _unique([s.name for s in surfaces])

    def obj(tmp):
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(f"# Volumina surfaces, patient millimetres (LPS)\nmtllib {os.path.basename(mtl_path)}\n")
            base = 1
            for s, name in zip(surfaces, names):
                f.write(f"o {name}\nusemtl {name}\n")
                f.write(_rows("v %.5f %.5f %.5f\n", s.vertices))
                f.write(_rows("f %d %d %d\n", np.asarray(s.faces, np.int64) + base))
                base += len(s.vertices)

    def mtl(tmp):
        with open(tmp, "w", encoding="utf-8") as f:
            for s, name in zip(surfaces, names):
                r, g, b = (float(c) for c in s.color)
                f.write(f"newmtl {name}\nKd {r:.4f} {g:.4f} {b:.4f}\nKa 0 0 0\nd 1\nillum 1\n\n")
    write_atomically(mtl_path, mtl, ".mtl")
    return write_atomically(path, obj, ".obj")


def write_ply(path: str, surfaces) -> str:
    """One binary PLY (millimetres) with every vertex's color (sRGB bytes) of its structure
    (or the vertex colors a mesh carries)."""
    meshes = []
    for s in surfaces:
        m = s if hasattr(s, "visual") else mesh_of(s)
        if not hasattr(s, "visual"):
            rgba = np.concatenate([srgb8(s.color), [255]]).astype(np.uint8)
            m.visual.vertex_colors = np.tile(rgba, (len(m.vertices), 1))
        meshes.append(m)
    joined = trimesh.util.concatenate(meshes) if len(meshes) > 1 else meshes[0]
    return write_atomically(path, lambda tmp: joined.export(tmp, file_type="ply", encoding="binary"), ".ply")


def glb_scene(surfaces):
    """The trimesh Scene a .glb holds (metres, +Y up): one node per structure with its name
    and a PBR material of its color; meshes with vertex colors keep them."""
    scene = trimesh.Scene()
    for s, name in zip(surfaces, _unique([getattr(s, "name", None) or "surface" for s in surfaces])):
        if hasattr(s, "visual"):
            m = s.copy()
            m.vertices = (np.asarray(m.vertices) * 1e-3) @ LPS_TO_GLTF.T
        else:
            m = trimesh.Trimesh((np.asarray(s.vertices) * 1e-3) @ LPS_TO_GLTF.T, np.asarray(s.faces), process=True)
            rgba = [float(c) for c in s.color] + [1.0]
            m.visual = trimesh.visual.TextureVisuals(material=trimesh.visual.material.PBRMaterial(
                name=name, baseColorFactor=rgba, metallicFactor=0.0, roughnessFactor=0.6, doubleSided=False))
        scene.add_geometry(m, node_name=name, geom_name=name)
    return scene


def glb_bytes(surfaces) -> bytes:
    """The binary glTF of ``surfaces`` (glb_scene) as bytes."""
    return glb_scene(surfaces).export(file_type="glb")


def write_glb(path: str, surfaces) -> str:
    """A binary glTF of ``surfaces`` (glb_bytes) at ``path``."""
    data = glb_bytes(surfaces)

    def write(tmp):
        with open(tmp, "wb") as f:
            f.write(data)
    return write_atomically(path, write, ".glb")


def write_surfaces(path: str, surfaces, notes: list) -> list[str]:
    """Write ``surfaces`` to ``path`` by its extension (MESH_FORMATS); a folder gets each
    structure's STL and the whole as surfaces.glb, .obj, .ply. Returns the files written."""
    if not surfaces:
        raise ParameterError("no surface to write")
    low = path.lower()
    if os.path.isdir(path) or not low.endswith(MESH_FORMATS):
        if os.path.splitext(low)[1]:
            raise ParameterError(f"write surfaces as {', '.join(MESH_FORMATS)}, or give a folder; not "
                                 f"'{os.path.basename(path)}'")
        os.makedirs(path, exist_ok=True)
        out = [write_stl(os.path.join(path, f"{name}.stl"), [s], notes)
               for s, name in zip(surfaces, _unique([_file_name(s.name) for s in surfaces]))]
        return out + [write_glb(os.path.join(path, "surfaces.glb"), surfaces),
                      write_obj(os.path.join(path, "surfaces.obj"), surfaces),
                      write_ply(os.path.join(path, "surfaces.ply"), surfaces)]
    if low.endswith(".stl"):
        return [write_stl(path, surfaces, notes)]
    if low.endswith(".obj"):
        return [write_obj(path, surfaces), os.path.splitext(path)[0] + ".mtl"]
    if low.endswith(".ply"):
        return [write_ply(path, surfaces)]
    return [write_glb(path, surfaces)]


def _rows(line: str, array) -> str:
    """Every row of ``array`` formatted by ``line`` (one %-format for the whole array: C
    speed, where np.savetxt formats row by row in Python)."""
    a = np.asarray(array)
    return (line * len(a)) % tuple(a.ravel().tolist())


def _file_name(name: str) -> str:
    keep = "".join(c if c.isalnum() or c in "-_." else "_" for c in name.strip())
    return keep.strip("._") or "surface"


def _unique(names) -> list[str]:
    out, seen = [], {}
    for n in names:
        seen[n] = seen.get(n, 0) + 1
        out.append(n if seen[n] == 1 else f"{n} {seen[n]}")
    return out
