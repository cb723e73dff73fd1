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
SHAPE_LIGHT = (-0.5, -0.6, 0.6)        # world direction towards the figure's light: upper left, in front
SHAPE_AMBIENT = 0.3                    # the darkest a surface facing away gets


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


def cardiac_material(name, attribute, lo, hi, range_name=colormap.DEFAULT_RANGE, mapping="linear", steps=5,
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
    """color x (ambient + (1 - ambient) (0.6 max(0, n . l) + 0.4 max(0, n . v))), n the normal
    on the side the camera sees (inside the open base too), l the light, v towards the
    figure's camera: one factor for all three channels, so every pixel keeps its color's hue
    and chromaticity."""
    geo = nt.nodes.new("ShaderNodeNewGeometry")
    flip = nt.nodes.new("ShaderNodeMath")             # 1 - 2 backfacing: +1 in front, -1 behind
    flip.operation = "MULTIPLY_ADD"
    flip.inputs[1].default_value, flip.inputs[2].default_value = -2.0, 1.0
    nt.links.new(geo.outputs["Backfacing"], flip.inputs[0])
    seen = nt.nodes.new("ShaderNodeVectorMath")
    seen.operation = "SCALE"
    nt.links.new(geo.outputs["Normal"], seen.inputs[0])
    nt.links.new(flip.outputs[0], seen.inputs["Scale"])
    light = nt.nodes.new("ShaderNodeCombineXYZ")
    for axis, v in zip("XYZ", SHAPE_LIGHT):
        light.inputs[axis].default_value = v
    norm = nt.nodes.new("ShaderNodeVectorMath")
    norm.operation = "NORMALIZE"
    nt.links.new(light.outputs[0], norm.inputs[0])
    dot = nt.nodes.new("ShaderNodeVectorMath")
    dot.operation = "DOT_PRODUCT"
    nt.links.new(seen.outputs[0], dot.inputs[0])
    nt.links.new(norm.outputs[0], dot.inputs[1])
    lam = nt.nodes.new("ShaderNodeMath")
    lam.operation, lam.use_clamp = "MAXIMUM", True           # max(0, n . l)
    lam.inputs[1].default_value = 0.0
    nt.links.new(dot.outputs["Value"], lam.inputs[0])
    # a facing term darkens the silhouette (as Workbench's matcaps do): the outline reads
    # as a rounded surface even where the key light falls evenly
    view = nt.nodes.new("ShaderNodeCombineXYZ")
    view.inputs["Y"].default_value = -1.0                   # towards the figure's camera
    facing = nt.nodes.new("ShaderNodeVectorMath")
    facing.operation = "DOT_PRODUCT"
    nt.links.new(seen.outputs[0], facing.inputs[0])
    nt.links.new(view.outputs[0], facing.inputs[1])
    face = nt.nodes.new("ShaderNodeMath")
    face.operation, face.use_clamp = "MAXIMUM", True
    face.inputs[1].default_value = 0.0
    nt.links.new(facing.outputs["Value"], face.inputs[0])
    mix = nt.nodes.new("ShaderNodeMapRange")               # 0.6 key + 0.4 facing
    mix.inputs["To Min"].default_value, mix.inputs["To Max"].default_value = 0.0, 0.4
    nt.links.new(face.outputs[0], mix.inputs["Value"])
    key = nt.nodes.new("ShaderNodeMath")
    key.operation = "MULTIPLY_ADD"
    key.inputs[1].default_value = 0.6
    nt.links.new(lam.outputs[0], key.inputs[0])
    nt.links.new(mix.outputs["Result"], key.inputs[2])
    factor = nt.nodes.new("ShaderNodeMath")
    factor.operation = "MULTIPLY_ADD"
    factor.name = factor.label = "Shape light"
    factor.inputs[1].default_value = 1.0 - SHAPE_AMBIENT
    factor.inputs[2].default_value = SHAPE_AMBIENT
    nt.links.new(key.outputs[0], factor.inputs[0])
    scale = nt.nodes.new("ShaderNodeVectorMath")
    scale.operation = "SCALE"
    nt.links.new(color, scale.inputs[0])
    nt.links.new(factor.outputs[0], scale.inputs["Scale"])
    return scale.outputs[0]
