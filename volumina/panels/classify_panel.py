"""The Classification panel: attached fields, and the multidimensional transfer function's
weights and thresholds (the material's own node sockets, so they are live and animatable)."""
from __future__ import annotations

import bpy

from ..core import transfer_tree as tt
from ..services import previews, tree_editing
from ..services.study import Study, active_study
from .study_panel import VoluminaSidebar, analyze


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



def draw_component_editor(layout, e):
    """The edited component: histogram of its field, Color Ramp, opacity points, Apply."""
    box = layout.box()
    box.label(text=f"Component {e.index + 1} on {e.field.replace('_', ' ')}: {e.lo:.4g} to {e.hi:.4g}",
              icon="GREASEPENCIL")
    icon = previews.icon(tree_editing.HISTOGRAM_PREVIEW)
    if icon is not None:
        box.template_icon(icon_value=icon, scale=3.0)
    ramp = bpy.data.node_groups.get(tree_editing.EDITOR_GROUP)
    if ramp is not None and "Color" in ramp.nodes:
        box.template_color_ramp(ramp.nodes["Color"], "color_ramp", expand=True)
    row = box.row()
    row.template_list("VOLUMINA_UL_points", "", e, "points", e, "active", rows=4)
    col = row.column(align=True)
    col.operator("volumina.component_point", text="", icon="ADD").action = "ADD"
    col.operator("volumina.component_point", text="", icon="REMOVE").action = "REMOVE"
    box.operator("volumina.apply_component", icon="CHECKMARK")




class VOLUMINA_UL_points(bpy.types.UIList):
    """Opacity control points: value and opacity side by side."""

    def draw_item(self, context, layout, data, item, icon, active_data, active_propname, index=0):
        row = layout.row(align=True)
        row.prop(item, "value", text="")
        row.prop(item, "opacity", text="")


CLASSES = (VOLUMINA_UL_points, VOLUMINA_PT_classification)
