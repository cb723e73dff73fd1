"""The flat materials of figures (bull's-eye boards, study figures, legends): colors and
pictures shown exactly as given, unlit, whatever the lights and the engine."""
from __future__ import annotations

import bpy

from .node_builder import NodeBuilder


def unlit_material(name: str, color) -> bpy.types.Material:
    """A new material emitting ``color`` (linear RGB) at strength 1."""
    mat = bpy.data.materials.new(name)
    b = NodeBuilder(mat.node_tree, clear=True)
    em = b.node("ShaderNodeEmission", inputs={"Color": (*color, 1.0)})
    b.link(em.outputs[0], b.node("ShaderNodeOutputMaterial").inputs["Surface"])
    return mat


def picture_material(name: str, image: bpy.types.Image) -> bpy.types.Material:
    """A new material showing ``image`` on its UVs as it is: nearest texel, emitted, over
    what lies behind by its straight alpha (blended in EEVEE)."""
    mat = bpy.data.materials.new(name)
    b = NodeBuilder(mat.node_tree, clear=True)
    tex = b.node("ShaderNodeTexImage", image=image, interpolation="Closest")
    shown = b.node("ShaderNodeEmission", inputs={"Color": tex.outputs["Color"]})
    clear = b.node("ShaderNodeBsdfTransparent")
    over = b.node("ShaderNodeMixShader", inputs={"Fac": tex.outputs["Alpha"], 1: clear.outputs[0],
                                                 2: shown.outputs[0]})
    b.link(over.outputs[0], b.node("ShaderNodeOutputMaterial").inputs["Surface"])
    mat.surface_render_method = "BLENDED"
    return mat
