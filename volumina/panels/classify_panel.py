"""The Appearance panel (look, preset, opacity, the cutters' row) and its sub-panel of
fields and the multidimensional transfer function: the attached fields, the tree's
components and its weights and thresholds (the material's own node sockets, so they are
live and animatable): the face of operators/classify.py."""
from __future__ import annotations

import bpy

from ..core import transfer_tree as tt
from ..services.study import Study, active_study
from .common import VoluminaSidebar, aligned, analyze
from .cutters_panel import draw_cutters
from .tree_edit_panel import draw_component_editor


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
        draw_cutters(layout, Study(active_study(context)))


class VOLUMINA_PT_classification(VoluminaSidebar, bpy.types.Panel):
    bl_label = "Fields and transfer-function tree"
    bl_idname = "VOLUMINA_PT_classification"
    bl_parent_id = "VOLUMINA_PT_appearance"
    bl_options = {"DEFAULT_CLOSED"}

    @classmethod
    def poll(cls, context):
        return active_study(context) is not None

    def draw(self, context):
        layout = self.layout
        study = Study(active_study(context))
        box = layout.box()
        box.label(text="Fields", icon="OUTLINER_DATA_VOLUME")
        for name, (lo, hi) in study.fields.items():
            box.label(text=f"{name.replace('_', ' ')}: {lo:.4g} to {hi:.4g}")
        box.operator("volumina.compute_fields", icon="ADD")
        box = layout.box()
        box.label(text="Transfer function", icon="NODE_MATERIAL")
        row = box.row(align=True)
        row.operator("volumina.load_transfer_tree", text="Load", icon="FILE_FOLDER")
        row.operator("volumina.save_transfer_tree", text="Save", icon="FILE_TICK")
        if study.tree is not None:
            row.operator("volumina.preclassify", text="Bake", icon="RENDER_RESULT")
        mat = study.material
        tree = study.tree
        if mat is None or "volumina_tunables" not in mat:
            box.label(text="pre-classified (baked)" if tree is not None else "the 1D preset above")
            box.operator("volumina.add_component", icon="ADD")
            return
        items = tt.root_inputs(tree)
        col = box.column(align=True)
        col.label(text=tt.describe(tree) if len(items) > 1 else "one component")
        for i, node in enumerate(items):
            row = col.row(align=True)
            row.label(text=f"{i + 1}. {tt.describe(node)}")
            up = row.operator("volumina.move_component", text="", icon="TRIA_UP")
            up.index, up.offset = i, -1
            down = row.operator("volumina.move_component", text="", icon="TRIA_DOWN")
            down.index, down.offset = i, 1
            row.operator("volumina.remove_component", text="", icon="X").index = i
            if node.get("type") == "component":
                row.operator("volumina.edit_component", text="", icon="GREASEPENCIL").index = i
        box.operator("volumina.add_component", icon="ADD")
        e = context.scene.volumina_component_edit
        if 0 <= e.index < len(items) and items[e.index].get("type") == "component" \
                and items[e.index].get("field") == e.field:
            draw_component_editor(layout, e)
        nodes = mat.node_tree.nodes
        for t in tt.tunables(tree):
            if t.label in nodes:
                row = box.row(align=True)
                row.prop(nodes[t.label].inputs[1], "default_value", text=t.label)
                analyze(row, t.kind, t.number)


CLASSES = (VOLUMINA_PT_appearance, VOLUMINA_PT_classification)
