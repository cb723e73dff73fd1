"""The cutters' row (add a plane, sphere or box cutter; remove them; the Empties that move
them), drawn in the Appearance panel: the face of operators/cutters.py."""
from __future__ import annotations

from ..services.cutters import cutters
from ..services.study import Study


def draw_cutters(layout, study: Study) -> None:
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
