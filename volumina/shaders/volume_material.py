"""Post-classified volume material for Cycles and EEVEE.

Node chain (identical in both engines):
    Attribute 'value' (the study's values minus its minimum, core/vdb.py; 0 outside the
    active voxels is the minimum, e.g. air) -> scaled into [0, 1] over the value range and
    mapped to texel centres in one node -> 1D LUT image (RGB = color, A = opacity per mm),
    nearest texel (see MATERIAL_LUT_SIZE)
      -> extinction sigma = -ln(1 - A) per mm, times ``density_per_mm`` (the user's opacity
         scale; the volume datablock uses object-space density, and object units are the
         grid's millimetres, so no scene-scale factor enters)
      -> Principled Volume: Density = sigma, Color = LUT color (scattering albedo),
         Emission = ambient * sigma * color (so an opaque region glows at ``ambient`` * color
         even in shadow, like the ambient term of the Slicer presets).
The Principled Volume's own "Density Attribute" is cleared so it does not multiply the
density a second time.

Every Volumina volume material (1D, tree, pre-classified) names three nodes the looks
(shaders/looks.py) set: 'Ambient' (the emission term: emission strength = ambient x sigma),
'Albedo' (the scattering color = albedo x the transfer function's color) and 'Volume' (the
Principled Volume: its anisotropy). Unshaded is ambient 1, albedo 0: emission-absorption
exactly as Volumina's ray casters integrate it.
"""
from __future__ import annotations

import bpy
import numpy as np

# The LUT is sampled with 'Closest' interpolation: EEVEE filters a linearly interpolated
# image in a volume shader with screen-space derivatives (mip levels), and where the data
# value jumps between neighbouring froxels that shows as stripes and blur (seen with bpy
# 5.2.3 on Mesa llvmpipe). 1024 entries keep the steps below 4 HU over a CT's range.
MATERIAL_LUT_SIZE = 1024
DENSITY_SCALE = "Density scale"   # the Math node whose second input is the opacity scale
AMBIENT, ALBEDO, VOLUME = "Ambient", "Albedo", "Volume"   # the nodes a look sets
MIN_TRANSMISSION = 1e-4  # caps sigma at -ln(1e-4) ~ 9.2 per mm: opaque, never infinite


def lut_image(name: str, lut: np.ndarray) -> bpy.types.Image:
    """A packed float RGBA image of one row holding ``lut`` (n, 4)."""
    n = lut.shape[0]
    img = bpy.data.images.get(name)
    if img is None or tuple(img.size) != (n, 1):
        if img is not None:
            bpy.data.images.remove(img)
        img = bpy.data.images.new(name, width=n, height=1, alpha=True, float_buffer=True)
    img.colorspace_settings.name = "Non-Color"
    img.alpha_mode = "CHANNEL_PACKED"  # alpha is data (opacity), not coverage
    img.pixels.foreach_set(np.ascontiguousarray(lut, dtype=np.float32).ravel())
    img.pack()
    return img


def build_volume_material(name: str, lut: np.ndarray, density_per_mm: float,
                          ambient: float = 0.25, value_span: float = 1.0) -> bpy.types.Material:
    """Create (or rebuild) material ``name`` reading grid 'value' (relative to the study's
    minimum, spanning ``value_span`` units) through ``lut``."""
    if not value_span > 0:
        value_span = 1.0
    mat = bpy.data.materials.get(name) or bpy.data.materials.new(name)
    tree = mat.node_tree
    tree.nodes.clear()
    nodes, links = tree.nodes, tree.links

    def node(kind, x, y, label=None, **props):
        n = nodes.new(kind)
        n.location = (x, y)
        if label:
            n.label = label
            n.name = label
        for k, v in props.items():
            setattr(n, k, v)
        return n

    def math(op, x, y, a=None, b=None, label=None):
        n = node("ShaderNodeMath", x, y, label=label, operation=op)
        if a is not None:
            n.inputs[0].default_value = a
        if b is not None:
            n.inputs[1].default_value = b
        return n

    attr = node("ShaderNodeAttribute", -1200, 0, label="Value grid",
                attribute_type="GEOMETRY", attribute_name="value")
    n = lut.shape[0]
    texel = math("MULTIPLY_ADD", -1000, 0, label="Texel centres")
    texel.use_clamp = True
    texel.inputs[1].default_value = (n - 1) / n / float(value_span)
    texel.inputs[2].default_value = 0.5 / n
    links.new(attr.outputs["Fac"], texel.inputs[0])
    uv = node("ShaderNodeCombineXYZ", -800, 0)
    uv.inputs["Y"].default_value = 0.5
    links.new(texel.outputs[0], uv.inputs["X"])
    tex = node("ShaderNodeTexImage", -600, 0, label="Transfer function",
               image=lut_image(f"{name} LUT", lut), interpolation="Closest", extension="EXTEND")
    links.new(uv.outputs[0], tex.inputs["Vector"])
    one_minus = math("SUBTRACT", -300, -200, a=1.0)
    links.new(tex.outputs["Alpha"], one_minus.inputs[1])
    floor = math("MAXIMUM", -150, -200, b=MIN_TRANSMISSION)
    links.new(one_minus.outputs[0], floor.inputs[0])
    log = math("LOGARITHM", 0, -200, b=float(np.e))
    links.new(floor.outputs[0], log.inputs[0])
    neg = math("MULTIPLY", 75, -200, b=-1.0)
    links.new(log.outputs[0], neg.inputs[0])
    sigma = math("MULTIPLY", 150, -200, b=float(density_per_mm), label=DENSITY_SCALE)
    links.new(neg.outputs[0], sigma.inputs[0])
    glow = math("MULTIPLY", 300, -350, b=float(ambient), label=AMBIENT)
    links.new(sigma.outputs[0], glow.inputs[0])
    vol = node("ShaderNodeVolumePrincipled", 500, 0, label=VOLUME)
    vol.inputs["Density Attribute"].default_value = ""
    albedo = node("ShaderNodeVectorMath", 300, 150, label=ALBEDO, operation="SCALE")
    albedo.inputs["Scale"].default_value = 1.0
    links.new(tex.outputs["Color"], albedo.inputs[0])
    links.new(albedo.outputs[0], vol.inputs["Color"])
    links.new(sigma.outputs[0], vol.inputs["Density"])
    links.new(tex.outputs["Color"], vol.inputs["Emission Color"])
    links.new(glow.outputs[0], vol.inputs["Emission Strength"])
    out = node("ShaderNodeOutputMaterial", 800, 0)
    links.new(vol.outputs[0], out.inputs["Volume"])
    return mat


def set_material_look(mat: bpy.types.Material, ambient: float, albedo: float, anisotropy: float) -> None:
    """A look's numbers on any Volumina volume material (see the module docstring)."""
    nodes = mat.node_tree.nodes
    nodes[AMBIENT].inputs[1].default_value = float(ambient)
    nodes[ALBEDO].inputs["Scale"].default_value = float(albedo)
    nodes[VOLUME].inputs["Anisotropy"].default_value = float(anisotropy)


def set_density_scale(mat: bpy.types.Material, density_per_mm: float) -> None:
    """The opacity scale of any Volumina volume material (1D, tree or pre-classified):
    one socket, so dragging it rebuilds nothing."""
    mat.node_tree.nodes[DENSITY_SCALE].inputs[1].default_value = float(density_per_mm)


def set_lut(mat: bpy.types.Material, lut: np.ndarray) -> None:
    tex = mat.node_tree.nodes["Transfer function"]
    tex.image = lut_image(tex.image.name, lut)
