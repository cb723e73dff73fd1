"""The component editor drawn in the tree's panel (histogram, Color Ramp, opacity points,
Apply) and its list of points: the face of operators/tree_edit.py."""
from __future__ import annotations

import bpy

from ..services import previews, tree_editing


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


CLASSES = (VOLUMINA_UL_points,)
