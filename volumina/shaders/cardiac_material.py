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
from ..core.vocabulary import Term, Vocabulary

SHADINGS = Vocabulary("surface shading", [
    Term("lit", "Lit", "Principled BSDF: lights and the world shade it"),
    Term("unlit", "Unlit", "The color map's colors exactly (emission)"),
    Term("shape", "Shape", "Colors darkened by a fixed light for shape, hue kept (emission)"),
])
SHAPE_LIGHT = (-0.45, -0.75, 0.5)      # world direction towards the figure's light
SHAPE_AMBIENT = 0.55                   # the darkest a surface facing away gets


def _ramp(nt, name, range_name):
    ramp = nt.nodes.new("ShaderNodeValToRGB")
    ramp.name = ramp.label = name
    set_ramp(ramp, range_name)
    return ramp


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
    """The Map Range node doing what colormap.position does."""
    mr.clamp = True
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


def _chain(nt, prefix, attribute, lo, hi, range_name, mapping, steps, p_left, p_right):
    attr = nt.nodes.new("ShaderNodeAttribute")
    attr.attribute_type, attr.attribute_name = "GEOMETRY", attribute
    attr.name = attr.label = f"{prefix}parameter".capitalize() if not prefix else f"{prefix} parameter"
    mr = nt.nodes.new("ShaderNodeMapRange")
    mr.name = mr.label = "Mapping" if not prefix else f"{prefix} mapping"
    set_mapping(mr, lo, hi, mapping, steps, p_left, p_right)
    ramp = _ramp(nt, "Color range" if not prefix else f"{prefix} colors", range_name)
    nt.links.new(attr.outputs["Fac"], mr.inputs["Value"])
    nt.links.new(mr.outputs["Result"], ramp.inputs["Fac"])
    return ramp.outputs["Color"]


def cardiac_material(name, attribute, lo, hi, range_name="red-blue", mapping="linear", steps=5,
                     p_left=None, p_right=None, lens=None, shading="lit"):
    """``lens``: None or dict(empty=Object, attribute=, lo=, hi=, range_name=, mapping=, steps=);
    ``shading`` one of SHADINGS."""
    SHADINGS[shading]
    mat = bpy.data.materials.new(name)      # each LV and figure its own (a second does not restyle the first)
    nt = mat.node_tree
    nt.nodes.clear()
    color = _chain(nt, "", attribute, lo, hi, range_name, mapping, steps, p_left, p_right)
    if lens is not None:
        inner = _chain(nt, "Lens", lens["attribute"], lens["lo"], lens["hi"], lens.get("range_name", "dark-yellow"),
                       lens.get("mapping", "linear"), lens.get("steps", 5), None, None)
        tc = nt.nodes.new("ShaderNodeTexCoord")
        tc.object = lens["empty"]
        tc.name = tc.label = "Lens"
        length = nt.nodes.new("ShaderNodeVectorMath")
        length.operation = "LENGTH"
        inside = nt.nodes.new("ShaderNodeMath")
        inside.operation = "LESS_THAN"
        inside.inputs[1].default_value = 1.0
        nt.links.new(tc.outputs["Object"], length.inputs[0])
        nt.links.new(length.outputs["Value"], inside.inputs[0])
        mix = nt.nodes.new("ShaderNodeMix")
        mix.data_type = "RGBA"
        mix.name = mix.label = "Lens mix"
        nt.links.new(inside.outputs[0], mix.inputs["Factor"])
        nt.links.new(color, [s for s in mix.inputs if s.identifier == "A_Color"][0])
        nt.links.new(inner, [s for s in mix.inputs if s.identifier == "B_Color"][0])
        color = [s for s in mix.outputs if s.identifier == "Result_Color"][0]
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    if shading == "lit":
        bsdf = nt.nodes.new("ShaderNodeBsdfPrincipled")
        nt.links.new(color, bsdf.inputs["Base Color"])
        nt.links.new(color, bsdf.inputs["Emission Color"])
        bsdf.inputs["Emission Strength"].default_value = 0.5
        bsdf.inputs["Roughness"].default_value = 0.6
        nt.links.new(bsdf.outputs["BSDF"], out.inputs["Surface"])
        return mat
    if shading == "shape":
        color = _shape_shaded(nt, color)
    em = nt.nodes.new("ShaderNodeEmission")
    em.name = em.label = "Figure color"
    em.inputs["Strength"].default_value = 1.0
    nt.links.new(color, em.inputs["Color"])
    nt.links.new(em.outputs["Emission"], out.inputs["Surface"])
    return mat


def _shape_shaded(nt, color):
    """color x (ambient + (1 - ambient) max(0, n . l)): one factor for all three channels."""
    geo = nt.nodes.new("ShaderNodeNewGeometry")
    light = nt.nodes.new("ShaderNodeCombineXYZ")
    for axis, v in zip("XYZ", SHAPE_LIGHT):
        light.inputs[axis].default_value = v
    norm = nt.nodes.new("ShaderNodeVectorMath")
    norm.operation = "NORMALIZE"
    nt.links.new(light.outputs[0], norm.inputs[0])
    dot = nt.nodes.new("ShaderNodeVectorMath")
    dot.operation = "DOT_PRODUCT"
    nt.links.new(geo.outputs["Normal"], dot.inputs[0])
    nt.links.new(norm.outputs[0], dot.inputs[1])
    lam = nt.nodes.new("ShaderNodeMath")
    lam.operation, lam.use_clamp = "ABSOLUTE", True          # two-sided: the wall is open at the base
    nt.links.new(dot.outputs["Value"], lam.inputs[0])
    factor = nt.nodes.new("ShaderNodeMath")
    factor.operation = "MULTIPLY_ADD"
    factor.name = factor.label = "Shape light"
    factor.inputs[1].default_value = 1.0 - SHAPE_AMBIENT
    factor.inputs[2].default_value = SHAPE_AMBIENT
    nt.links.new(lam.outputs[0], factor.inputs[0])
    scale = nt.nodes.new("ShaderNodeVectorMath")
    scale.operation = "SCALE"
    nt.links.new(color, scale.inputs[0])
    nt.links.new(factor.outputs[0], scale.inputs["Scale"])
    return scale.outputs[0]
