"""The material of a structure's surface: a lit Principled BSDF in the structure's color
(linear RGB), slightly rough, the same in Cycles and EEVEE; its base color is the node
'Base color' a user may edit."""
from __future__ import annotations

import bpy

from .node_builder import NodeBuilder


def surface_material(name: str, color, roughness: float = 0.55) -> bpy.types.Material:
    """A new material of ``color`` (linear RGB) for a structure's surface."""
    mat = bpy.data.materials.new(name)
    b = NodeBuilder(mat.node_tree, clear=True)
    bsdf = b.node("ShaderNodeBsdfPrincipled", "Base color", {"Base Color": (*[float(c) for c in color], 1.0),
                                                            "Roughness": float(roughness)})
    b.link(bsdf.outputs[0], b.node("ShaderNodeOutputMaterial").inputs["Surface"])
    mat.diffuse_color = (*[float(c) for c in color], 1.0)         # (the solid view shows it too)
    return mat
