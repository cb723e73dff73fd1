"""The Assess sidebar panel: analyse a parameter, see its graph slider, drag the rescaled
slider. Draw only: results and pictures are made by services/assessment.py when they
change."""
from __future__ import annotations

import bpy

from ..services import assessment, previews
from ..services.study import active_study
from .common import VoluminaSidebar


class VOLUMINA_PT_assess(VoluminaSidebar, bpy.types.Panel):
    bl_label = "Assess"
    bl_idname = "VOLUMINA_PT_assess"

    @classmethod
    def poll(cls, context):
        return active_study(context) is not None

    def draw(self, context):
        layout = self.layout
        row = layout.row(align=True)
        for param, label in (("step_size", "Step"), ("opacity_scale", "Opacity"), ("outline", "Outline")):
            row.operator("volumina.analyze_parameter", text=label).param = param
        row = layout.row(align=True)
        row.operator("volumina.analyze_parameter", text="Point position").param = "tf_x"
        row.operator("volumina.analyze_parameter", text="Point opacity").param = "tf_opacity"
        layout.operator("volumina.analyze_stability", text="Stability map", icon="LIGHTPROBE_GRID")
        stab = assessment.stability_result(context.scene)
        icon = previews.icon(assessment.STABILITY_PREVIEW)
        if stab is not None and icon is not None:
            layout.label(text=f"Control point {stab.point}: blue stable, red unstable")
            layout.template_icon(icon_value=icon, scale=8.0)
        res = assessment.slider_result(context.scene)
        icon = previews.icon(assessment.SLIDER_PREVIEW)
        if res is None or icon is None:
            layout.label(text="Analyze a parameter to see its graph slider", icon="INFO")
            return
        s = context.scene.volumina_assess
        layout.label(text=f"{res.param}" + (f" {res.point}" if res.param.startswith(("tf_", "threshold", "weight"))
                                            else ""))
        layout.prop(s, "scaling", expand=True)
        if s.scaling == "CLAMPED":
            row = layout.row(align=True)
            row.prop(s, "clamp_low")
            row.prop(s, "clamp_high")
            layout.prop(s, "clamp_share", slider=True)
        layout.template_icon(icon_value=icon, scale=6.0)
        layout.prop(s, "position", slider=True)
        hint = " (move the point there in its editor)" if res.param.startswith("tf_") else ""
        layout.label(text=f"value {res.value:.4g}{hint}")


CLASSES = (VOLUMINA_PT_assess,)
