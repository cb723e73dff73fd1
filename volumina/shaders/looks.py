"""Looks: how a study is lit and shaded for a picture, in Cycles and EEVEE alike.

- 'standard': the transfer function's colors with its ambient glow (the Slicer presets'
  ambient term) and one key light; Standard view transform. For quantitative figures.
- 'cinematic': the tissue scatters light (the transfer function's color as albedo, some
  forward anisotropy), no ambient glow, a key / fill / rim light rig, AgX with a contrast
  look, one more volume bounce in Cycles. For presentation.
- 'surface': an iso-surface of the study's value grid at a threshold (geometry nodes: Get
  Named Grid 'value' -> Grid to Mesh -> smoothed positions -> a glossy Principled BSDF in
  the transfer function's color at the threshold), live in the scene and fast in EEVEE; the
  volume itself is not rendered.
- 'unshaded': emission-absorption only (ambient 1, no scattering), so Cycles and EEVEE
  integrate what Volumina's ray casters do; lights do not matter.

The numbers live here; services/looks.py applies them to a scene.
"""
from __future__ import annotations

from dataclasses import dataclass

import bpy
import numpy as np

from ..core.vocabulary import Term, Vocabulary
from .node_builder import NodeBuilder


@dataclass(frozen=True)
class LookSettings:
    """One look's numbers: the material's ambient (None: the preset's own), albedo and
    anisotropy, the view transform and its look, and the lights (name, energy, direction
    towards the light in the camera's frame: x right, y up, z towards the viewer)."""
    ambient: float | None
    albedo: float
    anisotropy: float
    view_transform: str
    view_look: str
    lights: tuple
    volume_bounces: int


LOOKS = Vocabulary("look", [
    Term("standard", "Standard", "Transfer-function colors with a soft glow and one key light",
         value=LookSettings(None, 1.0, 0.0, "Standard", "None",
                            (("Volumina Key Light", 4.0, (-0.4, 0.55, 0.75)),), 0)),
    Term("cinematic", "Cinematic", "Light scattered by the tissue, a key/fill/rim rig, AgX contrast",
         value=LookSettings(0.0, 1.0, 0.35, "AgX", "AgX - Medium High Contrast",
                            (("Volumina Key Light", 5.0, (-0.55, 0.6, 0.6)),
                             ("Volumina Fill Light", 1.5, (0.8, 0.15, 0.55)),
                             ("Volumina Rim Light", 3.5, (0.25, 0.65, -0.7))), 2)),
    Term("surface", "Surface", "A glossy iso-surface at a threshold (hard tissue), fast in EEVEE",
         value=LookSettings(None, 1.0, 0.0, "AgX", "AgX - Medium High Contrast",
                            (("Volumina Key Light", 4.0, (-0.55, 0.6, 0.6)),
                             ("Volumina Fill Light", 1.2, (0.8, 0.15, 0.55)),
                             ("Volumina Rim Light", 3.0, (0.25, 0.65, -0.7))), 0)),
    Term("unshaded", "Unshaded", "Emission-absorption only: no lights, no scattering (the reference integral)",
         value=LookSettings(1.0, 0.0, 0.0, "Standard", "None", (), 0)),
])
# every light a look places (a look's change removes the others): from the looks themselves
LIGHT_NAMES = tuple(dict.fromkeys(light[0] for term in LOOKS.values() for light in term.value.lights))
SURFACE_GROUP = "Volumina iso-surface"


def surface_node_group(threshold_in_grid: float, color, smoothing: int = 2) -> bpy.types.NodeTree:
    """Geometry nodes: the input volume's 'value' grid meshed at ``threshold_in_grid`` (the
    grid's own units: value minus the study's offset), positions smoothed ``smoothing``
    times, a glossy material in ``color``. One group per call (its numbers are its own)."""
    ng = bpy.data.node_groups.new(SURFACE_GROUP, "GeometryNodeTree")
    ng.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    ng.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    b = NodeBuilder(ng)
    gin, gout = b.node("NodeGroupInput"), b.node("NodeGroupOutput")
    grid = b.node("GeometryNodeGetNamedGrid", inputs={"Volume": gin.outputs["Geometry"], "Name": "value"},
                  data_type="FLOAT")
    mesh = b.node("GeometryNodeGridToMesh", "Threshold", {"Grid": grid.outputs["Grid"],
                                                          "Threshold": float(threshold_in_grid)})
    position = b.node("GeometryNodeInputPosition")
    blur = b.node("GeometryNodeBlurAttribute", inputs={"Value": position.outputs["Position"],
                                                       "Iterations": int(smoothing)}, data_type="FLOAT_VECTOR")
    moved = b.node("GeometryNodeSetPosition", inputs={"Geometry": mesh.outputs["Mesh"],
                                                      "Position": blur.outputs["Value"]})
    smooth = b.node("GeometryNodeSetShadeSmooth", inputs={"Geometry": moved.outputs["Geometry"]})
    dressed = b.node("GeometryNodeSetMaterial", inputs={"Geometry": smooth.outputs["Geometry"],
                                                        "Material": surface_material(color)})
    b.link(dressed.outputs["Geometry"], gout.inputs["Geometry"])
    return ng


def surface_material(color) -> bpy.types.Material:
    """A glossy tissue surface in ``color`` (linear RGB)."""
    mat = bpy.data.materials.new("Volumina surface")
    b = NodeBuilder(mat.node_tree, clear=True)
    bsdf = b.node("ShaderNodeBsdfPrincipled", inputs={"Base Color": (*np.clip(color, 0, 1), 1.0), "Roughness": 0.35,
                                                      "Specular IOR Level": 0.6, "Coat Weight": 0.15})
    b.link(bsdf.outputs["BSDF"], b.node("ShaderNodeOutputMaterial").inputs["Surface"])
    return mat
