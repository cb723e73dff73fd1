"""The Assess sidebar panel: analyse a parameter, see its graph slider, drag the rescaled
slider (draw only; the pictures come from operators/assess.py)."""
from __future__ import annotations

import bpy

from .study_panel import VoluminaSidebar


class VOLUMINA_PT_assess(VoluminaSidebar, bpy.types.Panel):
    bl_label = "Assess"
    bl_idname = "VOLUMINA_PT_assess"

    def draw(self, context):
        from ..core.errors import VoluminaError
        from ..operators.assess import (analysis_picture, current_map, preview_icon, stability_picture,
                                        stored_result, stored_stability)
        layout = self.layout
        row = layout.row(align=True)
        for param, label in (("step_size", "Step"), ("opacity_scale", "Opacity"), ("outline", "Outline")):
            row.operator("volumina.analyze_parameter", text=label).param = param
        row = layout.row(align=True)
        op = row.operator("volumina.analyze_parameter", text="Point position")
        op.param = "tf_x"
        op = row.operator("volumina.analyze_parameter", text="Point opacity")
        op.param = "tf_opacity"
        layout.operator("volumina.analyze_stability", text="Stability map", icon="LIGHTPROBE_GRID")
        stab = stored_stability(context.scene)
        if stab is not None:
            layout.label(text=f"Control point {stab[1]}: blue stable, red unstable")
            layout.template_icon(icon_value=preview_icon("stability", stability_picture(stab)), scale=8.0)
        stored = stored_result(context.scene)
        if stored is None:
            layout.label(text="Analyze a parameter to see its graph slider", icon="INFO")
            return
        param, point, result = stored
        s = context.scene.volumina_assess
        layout.label(text=f"{param}" + (f" {point}" if param.startswith(("tf_", "threshold")) else ""))
        layout.prop(s, "scaling", expand=True)
        if s.scaling == "CLAMPED":
            row = layout.row(align=True)
            row.prop(s, "clamp_low")
            row.prop(s, "clamp_high")
        try:
            m = current_map(s, result)
        except VoluminaError:
            m = None
        picture = analysis_picture(result, s.scaling == "AUTOMATIC", float(m.value(s.position)) if m else None)
        layout.template_icon(icon_value=preview_icon("graph_slider", picture), scale=6.0)
        layout.prop(s, "position", slider=True)
        if m is not None:
            hint = " (move the point there in its editor)" if param.startswith("tf_") else ""
            layout.label(text=f"value {float(m.value(s.position)):.4g}{hint}")


CLASSES = (VOLUMINA_PT_assess,)
