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

from .node_builder import NodeBuilder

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
    b = NodeBuilder(mat.node_tree, clear=True)
    n = lut.shape[0]
    value = b.attribute("value", "Value grid").outputs["Fac"]
    texel = b.math("MULTIPLY_ADD", value, (n - 1) / n / float(value_span), 0.5 / n, name="Texel centres", clamp=True)
    uv = b.node("ShaderNodeCombineXYZ", inputs={"X": texel, "Y": 0.5})
    tex = b.node("ShaderNodeTexImage", "Transfer function", {"Vector": uv.outputs[0]},
                 image=lut_image(f"{name} LUT", lut), interpolation="Closest", extension="EXTEND")
    sigma = extinction(b, tex.outputs["Alpha"], density_per_mm)
    volume_shader(b, tex.outputs["Color"], sigma, ambient)
    return mat


def extinction(b: NodeBuilder, alpha, density_per_mm: float):
    """sigma = -ln(1 - alpha) per mm (transmission floored at MIN_TRANSMISSION) times the
    opacity scale, the scale in the node named DENSITY_SCALE (:func:`set_density_scale`)."""
    floor = b.math("MAXIMUM", b.math("SUBTRACT", 1.0, alpha), MIN_TRANSMISSION)
    return density_scale(b, b.math("MULTIPLY", b.math("LOGARITHM", floor, float(np.e)), -1.0), density_per_mm)


def density_scale(b: NodeBuilder, socket, density_per_mm: float):
    """``socket`` times the opacity scale, in the node the scale slider edits."""
    return b.math("MULTIPLY", socket, float(density_per_mm), name=DENSITY_SCALE)


def volume_shader(b: NodeBuilder, color, sigma, ambient: float, emission=None):
    """The end of every Volumina volume material: the Principled Volume ('Volume') with
    the look nodes, 'Albedo' (scattering color = albedo x ``color``) and 'Ambient'
    (emission strength = ambient x ``sigma``), wired to the material output. Without
    ``sigma`` (the emission-only model) nothing absorbs and ``emission`` is the strength."""
    vol = b.node("ShaderNodeVolumePrincipled", VOLUME, {"Density Attribute": ""})
    b.link(b.vector("SCALE", color, name=ALBEDO, scale=1.0), vol.inputs["Color"])
    b.link(color, vol.inputs["Emission Color"])
    glow = b.math("MULTIPLY", sigma if sigma is not None else 0.0, ambient, name=AMBIENT)
    if sigma is not None:
        b.link(sigma, vol.inputs["Density"])
        b.link(glow, vol.inputs["Emission Strength"])
    else:
        vol.inputs["Density"].default_value = 0.0
        b.link(emission, vol.inputs["Emission Strength"])
    out = b.node("ShaderNodeOutputMaterial")
    b.link(vol.outputs[0], out.inputs["Volume"])
    return vol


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
