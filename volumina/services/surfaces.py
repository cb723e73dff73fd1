"""Surfaces of a study (core/surfaces.py) for the UI and the command line alike: made from its
structures or an iso-value (of the study in the scene, or of the file alone read by the
command line: no grids to write, so a 512^3 label map needs a fraction of an import's
memory), then either objects in the scene (one mesh a structure, in its
color, in a collection of the study's, parented to the study so they move with it) or files
(core/io/mesh_files.py: STL, OBJ, PLY, glTF), in true millimetres (a study shown enlarged is
written at its own size)."""
from __future__ import annotations

import bpy

from ..core.errors import VoluminaError
from ..core.io.mesh_files import glb_bytes, srgb8, write_surfaces
from ..core.io.model_page import write_model_page
from ..core.surfaces import Surface, SurfaceOptions, iso_surface, structure_surfaces
from ..core.vdb import openvdb_version
from ..shaders.surface_material import surface_material
from .blender_data import Made, progress
from .meshes import mesh_from_triangles
from .study import Study


def make_surfaces(volume, names=None, iso: float | None = None, options: SurfaceOptions | None = None,
                  progress=None) -> list[Surface]:
    """The surfaces of ``volume``: of its structures (``names``, else all), or at ``iso`` of
    its values, in its grid's millimetres (patient LPS)."""
    if openvdb_version() == "none":
        raise VoluminaError("surfaces are meshed by Blender's OpenVDB, which is not available here")
    if iso is not None:
        return [iso_surface(volume, float(iso), options=options)]
    return structure_surfaces(volume, names, options, progress=progress)


def study_surfaces(context, study: Study, names=None, iso: float | None = None,
                   options: SurfaceOptions | None = None) -> list[Surface]:
    """make_surfaces of a study in the scene (the UI's road; the command line reads the
    file alone, services/ingest.py read_surface_study, as no grid is needed)."""
    volume = study.volume()
    with progress(context.window_manager) as report:
        return make_surfaces(volume, names, iso, options, report)


def add_surface_objects(context, study: Study, surfaces) -> list:
    """One mesh object a surface, named and colored, in the collection '<study> surfaces'
    (made under the study's own collection), parented to the study; objects of the same
    names made before are replaced. Nothing is added when anything fails."""
    home = study.obj.users_collection[0] if study.obj.users_collection else context.scene.collection
    name = f"{study.name} surfaces"
    with Made() as made:
        coll = bpy.data.collections.get(name)
        if coll is None:
            coll = bpy.data.collections.new(name)
            made.append(coll)
            home.children.link(coll)
        objects = []
        for s in surfaces:
            old = coll.objects.get(s.name)
            if old is not None:
                bpy.data.objects.remove(old)
            me = mesh_from_triangles(s.name, s.vertices, s.faces)
            made.append(me)
            mat = surface_material(f"Volumina surface {s.name}", s.color)
            made.append(mat)
            me.materials.append(mat)
            obj = bpy.data.objects.new(s.name, me)
            made.append(obj)
            obj.parent = study.obj                   # (its vertices are in the study's grid millimetres)
            coll.objects.link(obj)
            objects.append(obj)
    return objects


def export_surfaces(name: str, enlarged: float, surfaces, path: str | None,
                    html: str | None = None) -> tuple[list[str], list[str]]:
    """(files written, notes) of ``surfaces`` of the study ``name`` at ``path`` (a file by
    its extension, or a folder), in true millimetres (a study shown ``enlarged`` times is
    written at its own size); ``html``: also a self-contained web page showing them
    (core/io/model_page.py), their names in their colors."""
    notes: list[str] = []
    scale = 1.0 / float(enlarged or 1.0)
    if scale != 1.0:
        notes.append(f"the study is shown {1 / scale:.0e} times enlarged; its surfaces are written at its own size")
    true = [Surface(s.name, s.color, s.vertices * scale, s.faces, s.notes) for s in surfaces]
    for s in true:
        notes += s.notes
    paths = write_surfaces(path, true, notes) if path else []
    if html:
        legend = [(s.name, srgb8(s.color) / 255.0) for s in true]
        paths.append(write_model_page(html, glb_bytes(true), name, legend,
                                      caption=f"{len(true)} surface(s), from {name}"))
    return paths, notes
