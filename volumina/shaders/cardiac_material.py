"""Materials for the LV wall and bull's-eye (thesis 4.3): a parameter attribute through Map
Range (linear / stepped / smooth step, as core/cardiac/colormap.py) and a Color Ramp holding
the color range's stops, and optionally the lens of 4.3.1: inside a sphere around an Empty
(radius = the Empty's scale, so scaling the Empty resizes the lens) a second parameter
shows with its own range. On the flat bull's-eye the sphere cuts a circle.

Node names ('Parameter', 'Mapping', 'Color range', and 'Lens parameter', 'Lens mapping',
'Lens colors', 'Lens') are what the panel edits.

Shading (``SHADINGS``): 'lit' (a Principled BSDF, for working in the scene), 'unlit' (the
color map's colors exactly, as emission: bull's-eye plots and legends), 'shape' (the
color times a Lambert factor from a fixed light, as emission: the surface reads as a
shape while every color keeps its hue and saturation; for figures).
"""
from __future__ import annotations

import bpy

from ..core.cardiac import colormap
from ..core.ticks import printed_decimals
from ..core.vocabulary import Term, Vocabulary
from .node_builder import NodeBuilder

SHADINGS = Vocabulary("surface shading", [
    Term("lit", "Lit", "Principled BSDF: lights and the world shade it"),
    Term("unlit", "Unlit", "The color map's colors exactly (emission)"),
    Term("shape", "Shape", "Colors darkened by a fixed light for shape, hue kept (emission)"),
])
SHAPE_LIGHT = (-0.5, -0.6, 0.6)        # world direction towards the figure's light: upper left, in front
SHAPE_AMBIENT = 0.3                    # the darkest a surface facing away gets
_L = [c / sum(v * v for v in SHAPE_LIGHT) ** 0.5 for c in SHAPE_LIGHT]
_KEY_MAX = 0.6 + 0.4 * max(0.0, -_L[1])      # the key term where the normal is the light (n . v = l . v)


def set_ramp(ramp, range_name):
    stops = colormap.color_range(range_name)
    els = ramp.color_ramp.elements
    while len(els) > 1:
        els.remove(els[-1])
    els[0].position, els[0].color = 0.0, (*stops[0], 1.0)
    for i, c in enumerate(stops[1:], start=1):
        els.new(i / (len(stops) - 1)).color = (*c, 1.0)
    ramp.color_ramp.color_mode, ramp.color_ramp.interpolation = "RGB", "LINEAR"


def set_mapping(mr, lo, hi, mapping, steps=5, p_left=None, p_right=None):
    """The Map Range node doing what colormap.position does (with the value rounded as
    printed before a discrete mapping's classes: the '... printed' nodes before it)."""
    mr.clamp = True
    prefix = mr.name[:-len("mapping")] if mr.name.endswith("mapping") else mr.name[:-len("Mapping")]
    nodes = mr.id_data.nodes
    if f"{prefix}Printed scale" in nodes:
        scale = 10.0 ** printed_decimals(lo, hi) if mapping == "discrete" else 1e6
        nodes[f"{prefix}Printed scale"].inputs[1].default_value = scale
        nodes[f"{prefix}Printed unscale"].inputs[1].default_value = scale
        nodes[f"{prefix}Printed nudge"].inputs[1].default_value = (colormap.CLASS_NUDGE * (hi - lo)
                                                                   if mapping == "discrete" else 0.0)
    if mapping == "smoothstep":
        pl = lo if p_left is None else p_left
        pr = hi if p_right is None else p_right
        mr.interpolation_type = "SMOOTHSTEP"
        # p_left = p_right is a step: a very narrow smooth step
        mr.inputs["From Min"].default_value, mr.inputs["From Max"].default_value = pl, max(pr, pl + 1e-6)
    else:
        mr.interpolation_type = "STEPPED" if mapping == "discrete" else "LINEAR"
        mr.inputs["From Min"].default_value, mr.inputs["From Max"].default_value = lo, hi
        if mapping == "discrete":
            mr.inputs["Steps"].default_value = steps - 1


def _chain(b: NodeBuilder, prefix, attribute, lo, hi, range_name, mapping, steps, p_left, p_right):
    """Attribute -> Map Range -> Color Ramp: the parameter's color (the names the panel edits)."""
    value = b.attribute(attribute, f"{prefix} parameter" if prefix else "Parameter").outputs["Fac"]
    # rounded as printed (core/ticks.py as_printed: floor(x + 0.5)), then nudged into the class
    # above a printed edge, as colormap.position does; set_mapping sets the numbers
    named = f"{prefix} " if prefix else ""
    value = b.math("MULTIPLY", value, 1e6, name=f"{named}Printed scale")
    value = b.math("FLOOR", b.math("ADD", value, 0.5))
    value = b.math("DIVIDE", value, 1e6, name=f"{named}Printed unscale")
    value = b.math("ADD", value, 0.0, name=f"{named}Printed nudge")
    mr = b.node("ShaderNodeMapRange", f"{prefix} mapping" if prefix else "Mapping", {"Value": value})
    set_mapping(mr, lo, hi, mapping, steps, p_left, p_right)
    ramp = b.node("ShaderNodeValToRGB", f"{prefix} colors" if prefix else "Color range", {"Fac": mr.outputs["Result"]})
    set_ramp(ramp, range_name)
    return ramp.outputs["Color"]


def cardiac_material(name, attribute, lo, hi, range_name=colormap.DEFAULT_RANGE, mapping="linear", steps=5,
                     p_left=None, p_right=None, lens=None, shading="lit"):
    """``lens``: None or dict(empty=Object, attribute=, lo=, hi=, range_name=, mapping=, steps=);
    ``shading`` one of SHADINGS."""
    SHADINGS[shading]
    mat = bpy.data.materials.new(name)      # each LV and figure its own (a second does not restyle the first)
    b = NodeBuilder(mat.node_tree, clear=True)
    color = _chain(b, "", attribute, lo, hi, range_name, mapping, steps, p_left, p_right)
    if lens is not None:
        inner = _chain(b, "Lens", lens["attribute"], lens["lo"], lens["hi"], lens.get("range_name", "dark-yellow"),
                       lens.get("mapping", "linear"), lens.get("steps", 5), None, None)
        here = b.node("ShaderNodeTexCoord", "Lens", object=lens["empty"]).outputs["Object"]
        inside = b.math("LESS_THAN", b.vector("LENGTH", here), 1.0)      # the Empty's unit sphere
        color = b.mix_color(inside, color, inner, name="Lens mix")
    out = b.node("ShaderNodeOutputMaterial")
    if shading == "lit":
        bsdf = b.node("ShaderNodeBsdfPrincipled", inputs={"Base Color": color, "Emission Color": color,
                                                          "Emission Strength": 0.5, "Roughness": 0.6})
        b.link(bsdf.outputs["BSDF"], out.inputs["Surface"])
        return mat
    if shading == "shape":
        color = _shape_shaded(b, color)
    em = b.node("ShaderNodeEmission", "Figure color", {"Color": color, "Strength": 1.0})
    b.link(em.outputs["Emission"], out.inputs["Surface"])
    return mat


def _shape_shaded(b: NodeBuilder, color):
    """color x (ambient + (1 - ambient) (0.6 max(0, n . l) + 0.4 max(0, n . v)) / KEY_MAX), n the normal
    on the side the camera sees (inside the open base too), l the light, v towards the
    figure's camera: one factor for all three channels, so every pixel keeps its color's hue
    and chromaticity."""
    geo = b.node("ShaderNodeNewGeometry")
    flip = b.math("MULTIPLY_ADD", geo.outputs["Backfacing"], -2.0, 1.0)   # 1 - 2 backfacing: +1 in front, -1 behind
    seen = b.vector("SCALE", geo.outputs["Normal"], scale=flip)
    light = b.vector("NORMALIZE", b.node("ShaderNodeCombineXYZ", inputs=dict(zip("XYZ", SHAPE_LIGHT))).outputs[0])
    lam = b.math("MAXIMUM", b.vector("DOT_PRODUCT", seen, light), 0.0, clamp=True)          # max(0, n . l)
    # a facing term darkens the silhouette (as Workbench's matcaps do): the outline reads
    # as a rounded surface even where the key light falls evenly
    towards_camera = b.node("ShaderNodeCombineXYZ", inputs={"Y": -1.0}).outputs[0]
    face = b.math("MAXIMUM", b.vector("DOT_PRODUCT", seen, towards_camera), 0.0, clamp=True)
    facing = b.node("ShaderNodeMapRange", inputs={"Value": face, "To Min": 0.0, "To Max": 0.4}).outputs["Result"]
    key = b.math("MULTIPLY_ADD", lam, 0.6, facing)                                          # 0.6 key + 0.4 facing
    # scaled so the surface facing the light shows its color exactly (factor 1) and the rest
    # darkens from there: the shading spans ambient..1, not ambient..0.89
    key = b.math("DIVIDE", key, _KEY_MAX)
    factor = b.math("MULTIPLY_ADD", key, 1.0 - SHAPE_AMBIENT, SHAPE_AMBIENT, name="Shape light")
    return b.vector("SCALE", color, scale=factor)
