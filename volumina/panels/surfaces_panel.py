"""The Surfaces sub-panel of the Study panel: the study's structures or an iso-surface as
meshes in the scene or files; the face of operators/surfaces.py."""
from __future__ import annotations

import bpy

from ..services.study import Study, active_study
from .common import VoluminaSidebar


class VOLUMINA_PT_surfaces(VoluminaSidebar, bpy.types.Panel):
    """Surfaces to print, put on slides or open in a browser."""
    bl_label = "Surfaces"
    bl_idname = "VOLUMINA_PT_surfaces"
    bl_parent_id = "VOLUMINA_PT_study"
    bl_options = {"DEFAULT_CLOSED"}

    @classmethod
    def poll(cls, context):
        return active_study(context) is not None

    def draw(self, context):
        obj = active_study(context)
        s = obj.volumina
        study = Study(obj)
        layout = self.layout
        if study.atlas or study.labels:
            row = layout.row(align=True)
            row.operator("volumina.make_surfaces", text="Make Surfaces", icon="MESH_ICOSPHERE").use_iso = False
            row.operator("volumina.export_surfaces", text="", icon="EXPORT").use_iso = False
        col = layout.column(align=True)
        col.prop(s, "surface_iso")
        row = col.row(align=True)
        make = row.operator("volumina.make_surfaces", text="Iso-surface", icon="MESH_ICOSPHERE")
        make.use_iso, make.iso, make.largest = True, s.surface_iso, True
        export = row.operator("volumina.export_surfaces", text="", icon="EXPORT")
        export.use_iso, export.iso, export.largest = True, s.surface_iso, True


CLASSES = (VOLUMINA_PT_surfaces,)
