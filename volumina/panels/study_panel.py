"""The Volumina sidebar tab in the 3D view, in the order of the work: Study, Appearance (its
tree editor a sub-panel, classify_panel.py), Lighting, Render (Outlines and Post-processing
sub-panels), then Assess and Cardiac."""
from __future__ import annotations

import bpy

from ..core.engines import BLENDER_ENGINES, USER_ENGINES
from ..core.labels import default_color
from ..core.volume import true_length
from ..services import previews
from ..services.cutters import cutters
from ..services.render import ui_output_path
from ..services.study import Study, active_study, is_study
from ..services.study_object import study_histogram_name, study_thumbnail_name, swatch_name
from ..shaders.looks import LIGHT_NAMES


class VoluminaSidebar:
    """Where every Volumina panel lives: the 3D view's sidebar, tab 'Volumina'."""
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Volumina"


def aligned(layout):
    """``layout`` with labels in a column beside the controls (Blender's property split)."""
    layout.use_property_split = True
    layout.use_property_decorate = False
    return layout


def analyze(layout, param: str, point: int = 0) -> None:
    """The small Analyze button next to a parameter (thesis 5.5: the graph slider shows in
    the Assess panel)."""
    op = layout.operator("volumina.analyze_parameter", text="", icon="GRAPH")
    op.param, op.point = param, point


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


class VOLUMINA_PT_appearance(VoluminaSidebar, bpy.types.Panel):
    """How the study looks: the look, its transfer function and opacity (the tree editor is
    the sub-panel below)."""
    bl_label = "Appearance"
    bl_idname = "VOLUMINA_PT_appearance"

    @classmethod
    def poll(cls, context):
        return active_study(context) is not None

    def draw(self, context):
        layout = aligned(self.layout)
        layout.prop(context.scene.volumina_render, "look")
        s = active_study(context).volumina
        layout.prop(s, "preset")
        row = layout.row(align=True)
        row.prop(s, "opacity_scale")
        analyze(row, "opacity_scale")
        study = Study(active_study(context))
        row = layout.row(align=True)
        row.label(text="Cutters")
        row.operator("volumina.add_cutter", text="Plane", icon="MOD_BOOLEAN").kind = "plane"
        row.operator("volumina.add_cutter", text="Sphere", icon="SPHERE").kind = "sphere"
        row.operator("volumina.add_cutter", text="Box", icon="CUBE").kind = "box"
        made = cutters(study)
        if made:
            row.operator("volumina.remove_cutters", text="", icon="X")
            for empty in made:
                layout.label(text=f"{empty.name}: move, rotate or keyframe it", icon="EMPTY_AXIS")


class VOLUMINA_PT_lighting(VoluminaSidebar, bpy.types.Panel):
    """Volumina's lights (placed by the look) and the background."""
    bl_label = "Lighting"
    bl_idname = "VOLUMINA_PT_lighting"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        layout = aligned(self.layout)
        s = context.scene.volumina_render
        layout.prop(s, "background")
        layout.prop(s, "transparent")
        lights = [context.scene.objects[n] for n in LIGHT_NAMES if n in context.scene.objects]
        for light in lights:
            layout.prop(light.data, "energy", text=light.name)
        if not lights:
            layout.label(text="The look places Volumina's lights", icon="INFO")


class VOLUMINA_PT_render(VoluminaSidebar, bpy.types.Panel):
    bl_label = "Render"
    bl_idname = "VOLUMINA_PT_render"

    def draw(self, context):
        layout = aligned(self.layout)
        s = context.scene.volumina_render
        row = layout.row(align=True)
        for engine in offered_engines(s):
            row.prop_enum(s, "renderer", engine)
        if s.renderer in BLENDER_ENGINES:
            layout.prop(context.scene, "volumina_quality", text="Quality")
        else:
            row = layout.row(align=True)
            row.prop(s, "step_voxels")
            analyze(row, "step_size")
            if s.renderer == "volumina-gpu":
                layout.prop(s, "slice_mode")
                if s.slice_mode != "NONE":
                    layout.prop(s, "slice_count")
        layout.prop(s, "output_path")
        layout.label(text=f"-> {ui_output_path(context.scene)}")
        layout.prop(s, "output_size")
        row = layout.row(align=True)
        row.operator("volumina.frame_study", icon="VIEW_CAMERA")
        space = getattr(context, "space_data", None)
        row.operator("volumina.preview_study", icon="SHADING_RENDERED",
                     depress=space is not None and space.type == "VIEW_3D" and space.shading.type == "RENDERED")
        op = row.operator("volumina.render_study", icon="RENDER_STILL")
        op.engine, op.quality, op.size = s.renderer, context.scene.volumina_quality, s.output_size
        row = layout.row(align=True)
        op = row.operator("volumina.render_study_figure", icon="IMAGE_DATA")
        op.engine, op.quality = s.renderer, context.scene.volumina_quality
        op = row.operator("volumina.render_turntable", icon="FILE_MOVIE")
        op.engine, op.quality = s.renderer, context.scene.volumina_quality


class VOLUMINA_PT_outlines(VoluminaSidebar, bpy.types.Panel):
    bl_label = "Outlines"
    bl_idname = "VOLUMINA_PT_outlines"
    bl_parent_id = "VOLUMINA_PT_render"
    bl_options = {"DEFAULT_CLOSED"}

    def draw_header(self, context):
        self.layout.prop(context.scene.volumina_render, "use_outline", text="")

    def draw(self, context):
        layout = aligned(self.layout)
        s = context.scene.volumina_render
        layout.active = s.use_outline
        row = layout.row(align=True)
        row.prop(s, "outline_thickness")
        analyze(row, "outline")
        layout.prop(s, "outline_mode", expand=True)
        layout.prop(s, "outline_color")


class VOLUMINA_PT_post(VoluminaSidebar, bpy.types.Panel):
    bl_label = "Post-processing"
    bl_idname = "VOLUMINA_PT_post"
    bl_parent_id = "VOLUMINA_PT_render"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        layout = aligned(self.layout)
        s = context.scene.volumina_render
        layout.prop(s, "post")
        if s.post == "HIGHPASS":
            layout.prop(s, "post_m")


def offered_engines(settings) -> tuple:
    """The engines the Render panel offers: Cycles, EEVEE and Volumina's preview; the
    reference engine only with the developer option (or while it is the one chosen)."""
    extra = ("volumina-ref",) if settings.developer or settings.renderer == "volumina-ref" else ()
    return USER_ENGINES + extra


class VOLUMINA_PT_developer(VoluminaSidebar, bpy.types.Panel):
    bl_label = "Developer"
    bl_idname = "VOLUMINA_PT_developer"
    bl_parent_id = "VOLUMINA_PT_render"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        self.layout.prop(context.scene.volumina_render, "developer")


# registration order is the sidebar's order: the workflow (Assess and Cardiac follow)
CLASSES = (VOLUMINA_PT_study, VOLUMINA_PT_structures, VOLUMINA_PT_appearance, VOLUMINA_PT_lighting, VOLUMINA_PT_render,
           VOLUMINA_PT_outlines, VOLUMINA_PT_post, VOLUMINA_PT_developer)
