"""The Classification panel: attached fields, and the multidimensional transfer function's
weights and thresholds (the material's own node sockets, so they are live and animatable)."""
from __future__ import annotations

import json

import bpy

from ..core import transfer_tree as tt
from ..operators.study_object import active_study
from .study_panel import VoluminaSidebar


class VOLUMINA_PT_classification(VoluminaSidebar, bpy.types.Panel):
    bl_label = "Classification"
    bl_idname = "VOLUMINA_PT_classification"
    bl_options = {"DEFAULT_CLOSED"}

    @classmethod
    def poll(cls, context):
        return active_study(context) is not None

    def draw(self, context):
        layout = self.layout
        obj = active_study(context)
        box = layout.box()
        box.label(text="Fields", icon="OUTLINER_DATA_VOLUME")
        for name, (lo, hi) in json.loads(obj.get("volumina_fields", "{}")).items():
            box.label(text=f"{name.replace('_', ' ')}: {lo:.4g} to {hi:.4g}")
        box.operator("volumina.compute_fields", icon="ADD")
        box = layout.box()
        box.label(text="Transfer function", icon="NODE_MATERIAL")
        row = box.row(align=True)
        row.operator("volumina.load_transfer_tree", text="Load", icon="FILE_FOLDER")
        row.operator("volumina.save_transfer_tree", text="Save", icon="FILE_TICK")
        mat = obj.data.materials[0] if obj.data.materials else None
        if mat is None or "volumina_tunables" not in mat:
            box.label(text="pre-classified (baked)" if "volumina_tree" in obj else "1D preset (see Study)")
            box.operator("volumina.add_component", icon="ADD")
            return
        tree = json.loads(obj["volumina_tree"])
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
        box.operator("volumina.add_component", icon="ADD")
        nodes = mat.node_tree.nodes
        for name in mat["volumina_tunables"]:
            if name in nodes:
                box.prop(nodes[name].inputs[1], "default_value", text=name)


CLASSES = (VOLUMINA_PT_classification,)
