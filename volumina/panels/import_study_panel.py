"""The Study panel (import, samples, which study the panels edit, its facts and pictures)
and its Structures sub-panel: the face of operators/import_study.py."""
from __future__ import annotations

import bpy

from ..core.labels import default_color
from ..core.volume import true_length
from ..services import previews
from ..services.study import Study, active_study, is_study
from ..services.study_object import study_histogram_name, study_thumbnail_name, swatch_name
from .common import VoluminaSidebar


class VOLUMINA_PT_study(VoluminaSidebar, bpy.types.Panel):
    bl_label = "Study"
    bl_idname = "VOLUMINA_PT_study"

    def draw(self, context):
        layout = self.layout
        row = layout.row(align=True)
        row.operator("volumina.import_volume", text="Import", icon="IMPORT")
        row.operator("volumina.load_sample", text="Sample", icon="VOLUME_DATA")
        obj = active_study(context)
        if obj is None:
            layout.label(text="No study in the scene", icon="INFO")
            return
        studies = [o for o in context.scene.objects if is_study(o)]
        if len(studies) > 1:             # which one the panels edit: pick it here
            col = layout.column(align=True)
            for other in studies:
                thumbnail = previews.icon(study_thumbnail_name(other.name))
                icon = {"icon": "OUTLINER_OB_VOLUME"} if thumbnail is None else {"icon_value": thumbnail}
                col.operator("volumina.select_study", text=other.name, depress=other == obj,
                             **icon).name = other.name
        s = obj.volumina
        thumbnail = previews.icon(study_thumbnail_name(obj.name))
        if thumbnail is not None:                # a projection, as a radiograph
            layout.template_icon(icon_value=thumbnail, scale=5.0)
        col = layout.column(align=True)
        col.label(text=obj.name, icon="OUTLINER_OB_VOLUME")
        col.label(text=f"{s.modality or 'unknown modality'} from {s.source or '?'}")
        col.label(text="Voxels {} x {} x {}".format(*s.dims)
                  + (f", {s.frames} frames" if s.frames > 1 else ""))
        enlarged = s.length_scale or 1.0
        col.label(text="Spacing " + " x ".join(true_length(v / enlarged) for v in s.spacing))
        if enlarged > 1.0:
            col.label(text=f"Shown {enlarged:.0e} times enlarged", icon="ZOOM_IN")
        col.label(text=f"Values {s.value_min:.6g} to {s.value_max:.6g} {s.unit}")
        removed = (Study(obj).facts() or {}).get("table_removed")
        if removed:                                  # (core/body_mask.py: left out at import)
            row = layout.row(align=True)
            row.label(text="Table and head rest left out", icon="MOD_MASK")
            again = row.operator("volumina.import_volume", text="Keep", icon="IMPORT")
            again.filepath, again.keep_table = s.source, True
        icon = previews.icon(study_histogram_name(obj.name))
        if icon is not None:
            layout.template_icon(icon_value=icon, scale=2.5)


STRUCTURES_SHOWN = 24


class VOLUMINA_PT_structures(VoluminaSidebar, bpy.types.Panel):
    """The study's segmented structures: names and colors, as trees (label:<name>) and the
    Labels preset use them."""
    bl_label = "Structures"
    bl_idname = "VOLUMINA_PT_structures"
    bl_parent_id = "VOLUMINA_PT_study"
    bl_options = {"DEFAULT_CLOSED"}

    @classmethod
    def poll(cls, context):
        obj = active_study(context)
        return obj is not None and bool(Study(obj).atlas or Study(obj).labels)

    def draw(self, context):
        study = Study(active_study(context))
        table = study.atlas_table()
        col = self.layout.column(align=True)
        for name in study.labels:              # masks that came with the study (InVesalius)
            col.label(text=name, icon="MOD_MASK")
        for number, entry in list(table.items())[:STRUCTURES_SHOWN]:
            rgb = entry.color if entry.color is not None else default_color(number)
            icon = previews.icon(swatch_name(rgb))
            kw = {"icon": "LAYER_USED"} if icon is None else {"icon_value": icon}
            col.label(text=f"{number}  {entry.name}", **kw)
        if len(table) > STRUCTURES_SHOWN:
            col.label(text=f"... and {len(table) - STRUCTURES_SHOWN} more (trees name them label:<name>)")
        row = self.layout.row(align=True)            # (the Surfaces sub-panel holds the options and iso-surfaces)
        row.operator("volumina.make_surfaces", text="Make Surfaces", icon="MESH_ICOSPHERE").use_iso = False
        row.operator("volumina.export_surfaces", text="", icon="EXPORT").use_iso = False


CLASSES = (VOLUMINA_PT_study, VOLUMINA_PT_structures)
