"""Surfaces of the study: its structures (the Structures list's 'Make Surfaces') or an
iso-value, as mesh objects in the scene, or as files (STL for printing, OBJ, PLY, glTF).
Both run services/surfaces.py, as the command line's 'surfaces' does."""
from __future__ import annotations

import os

import bpy

from ..core.surfaces import SurfaceOptions
from ..services.study import Study
from ..services.surfaces import add_surface_objects, export_surfaces, study_surfaces
from .common import NeedsStudy, VoluminaOperator


class SurfaceSettings:
    """The options every surface operator takes (core/surfaces.py SurfaceOptions)."""
    use_iso: bpy.props.BoolProperty(name="Iso-surface", default=False,
                                    description="The surface where the values cross the iso-value, instead of the "
                                                "study's structures")
    iso: bpy.props.FloatProperty(name="Iso-value", default=300.0,
                                 description="Where the surface lies in the study's values (bone: 300 HU)")
    smooth: bpy.props.IntProperty(name="Smoothing", default=10, min=0, max=200,
                                  description="Taubin smoothing iterations (the enclosed volume is kept)")
    fill_holes: bpy.props.BoolProperty(name="Fill holes", default=False,
                                       description="Fill a structure's enclosed cavities")
    largest: bpy.props.BoolProperty(name="Largest part only", default=False,
                                    description="Keep each surface's largest connected part (drops a CT's table)")
    max_triangles: bpy.props.IntProperty(name="Triangle budget", default=0, min=0,
                                         description="At most this many triangles a surface (0: no limit)")

    def surfaces(self, context):
        study = Study.require(context)
        options = SurfaceOptions(smooth=self.smooth, fill_holes=self.fill_holes, largest=self.largest,
                                 max_triangles=self.max_triangles or None)
        return study, study_surfaces(context, study, None, self.iso if self.use_iso else None, options)


class VOLUMINA_OT_make_surfaces(NeedsStudy, SurfaceSettings, VoluminaOperator, bpy.types.Operator):
    """Make a mesh object of each structure (or of the iso-surface), named and in its color"""
    bl_idname = "volumina.make_surfaces"
    bl_label = "Make Surfaces"
    bl_options = {"REGISTER", "UNDO"}

    def run(self, context):
        study, surfaces = self.surfaces(context)
        objects = add_surface_objects(context, study, surfaces)
        return f"{len(objects)} surface(s): {', '.join(o.name for o in objects[:6])}" + \
            (" ..." if len(objects) > 6 else "")


class VOLUMINA_OT_export_surfaces(NeedsStudy, SurfaceSettings, VoluminaOperator, bpy.types.Operator):
    """Write the structures' (or the iso-value's) surfaces: STL for printing (mm), OBJ, PLY, glTF (.glb)"""
    bl_idname = "volumina.export_surfaces"
    bl_label = "Export Surfaces"

    filepath: bpy.props.StringProperty(subtype="FILE_PATH", default="//surfaces.stl")
    filter_glob: bpy.props.StringProperty(default="*.stl;*.obj;*.ply;*.glb", options={"HIDDEN"})
    web_page: bpy.props.BoolProperty(name="Web page too", default=False,
                                     description="Also a self-contained .html beside the file that shows the surfaces "
                                                 "in a browser (no network needed)")

    def run(self, context):
        study, surfaces = self.surfaces(context)
        path = bpy.path.abspath(self.filepath)
        html = os.path.splitext(path)[0] + ".html" if self.web_page else None
        paths, notes = export_surfaces(study.name, study.settings.length_scale, surfaces, path, html)
        return f"wrote {paths[0]}" + (f" and {len(paths) - 1} more" if len(paths) > 1 else "") + \
            "".join(f"; {n}" for n in notes[:3])

    def invoke(self, context, event):
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}


CLASSES = (VOLUMINA_OT_make_surfaces, VOLUMINA_OT_export_surfaces)
