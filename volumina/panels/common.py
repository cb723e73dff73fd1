"""What every Volumina panel shares: the sidebar they live in and small drawing helpers."""
from __future__ import annotations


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
