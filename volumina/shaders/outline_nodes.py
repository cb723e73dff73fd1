"""Outlines (thesis 3.2.1, Eq. 3.12) as shader nodes in the Cycles and EEVEE volume
materials: where |v . n| < mDot = sqrt(T k (2 - T k)), k the curvature clamped to 1/T, the
sample's color becomes the outline color (sharp) or blends towards it as |v . n| -> 0
(smooth), as in core/raycast.py.

The view vector. Cycles gives it per sample in a volume shader (Geometry > Incoming), EEVEE
does not: measured with bpy 5.2.3, EEVEE's Incoming (and Camera Data > View Vector) in a
volume shader is one constant direction over the whole image (about 7 degrees off the
camera axis for a camera looking straight down), so outlines built on it would be wrong
in EEVEE. What both engines evaluate per sample is the shading point in the camera's own
space (Texture Coordinate > Object with the camera as object): its direction is the view
ray, exact for perspective cameras. For orthographic cameras the view vector is the camera
axis (0, 0, -1) in that space. The normal (the study's 'normal' vector grid, object
space) is moved into camera space with a Vector Transform node, so the dot product is
taken in one frame in both engines. The material follows the scene camera it was built
for: :func:`apply_outline` is called again before each render.
"""
from __future__ import annotations

import bpy

from .node_builder import NodeBuilder, socket

GROUP = "Volumina Outline"
NODE = "Volumina outline"


def outline_group() -> bpy.types.NodeTree:
    """Color, Normal, View, Curvature, Thickness, Sharp, Outline Color -> Color."""
    ng = bpy.data.node_groups.get(GROUP)
    if ng is not None:
        return ng
    ng = bpy.data.node_groups.new(GROUP, "ShaderNodeTree")
    iface = ng.interface
    for name, kind in (("Color", "NodeSocketColor"), ("Normal", "NodeSocketVector"),
                       ("View", "NodeSocketVector"), ("Curvature", "NodeSocketFloat"),
                       ("Thickness", "NodeSocketFloat"), ("Sharp", "NodeSocketFloat"),
                       ("Outline Color", "NodeSocketColor")):
        iface.new_socket(name, in_out="INPUT", socket_type=kind)
    iface.new_socket("Color", in_out="OUTPUT", socket_type="NodeSocketColor")
    b = NodeBuilder(ng)
    gin, gout = b.node("NodeGroupInput"), b.node("NodeGroupOutput")
    vn = b.math("ABSOLUTE", b.vector("DOT_PRODUCT", b.vector("NORMALIZE", gin.outputs["Normal"]),
                                     b.vector("NORMALIZE", gin.outputs["View"])))
    # a normal of zero length (flat field) has no outline: |v . n| = 0 must not count
    has_normal = b.math("GREATER_THAN", b.vector("LENGTH", gin.outputs["Normal"]), 1e-12)
    tk = b.math("MULTIPLY", gin.outputs["Thickness"], b.math("MAXIMUM", gin.outputs["Curvature"], 0.0), clamp=True)
    mdot = b.math("SQRT", b.math("MULTIPLY", tk, b.math("SUBTRACT", 2.0, tk)))
    smooth = b.math("DIVIDE", vn, b.math("MAXIMUM", mdot, 1e-12), clamp=True)
    sharp = b.math("GREATER_THAN", b.math("ADD", b.math("SUBTRACT", vn, mdot), 1e-12), 0.0)  # vn >= mdot
    pick = b.node("ShaderNodeMix", data_type="FLOAT",
                  inputs={"Factor_Float": gin.outputs["Sharp"], "A_Float": smooth, "B_Float": sharp})
    keep = b.math("MAXIMUM", socket(pick.outputs, "Result_Float"), b.math("SUBTRACT", 1.0, has_normal))
    b.link(b.mix_color(keep, gin.outputs["Outline Color"], gin.outputs["Color"]), gout.inputs["Color"])
    return ng


def _principled(mat):
    for n in mat.node_tree.nodes:
        if n.bl_idname == "ShaderNodeVolumePrincipled":
            return n
    raise ValueError(f"material '{mat.name}' has no Principled Volume node")


def remove_outline(mat) -> None:
    """Undo :func:`apply_outline`: the color goes straight to the volume shader again."""
    nt = mat.node_tree
    node = nt.nodes.get(NODE)
    if node is None:
        return
    src = node.inputs["Color"].links[0].from_socket if node.inputs["Color"].is_linked else None
    for link in [link for link in nt.links if link.from_node == node]:
        if src is not None:
            nt.links.new(src, link.to_socket)
    for name in (NODE, NODE + " normal", NODE + " to camera", NODE + " view", NODE + " curvature",
                 NODE + " ortho"):
        n = nt.nodes.get(name)
        if n is not None:
            nt.nodes.remove(n)


def apply_outline(mat, camera_obj, thickness_mm: float, sharp: bool, color=(0.0, 0.0, 0.0)) -> None:
    """Insert (or update) the outline between the material's color and its volume shader.
    The study must carry the 'normal' and 'curvature' grids."""
    nt = mat.node_tree
    vol = _principled(mat)
    node = nt.nodes.get(NODE)
    if node is None:
        src_sock = vol.inputs["Emission Color"] if vol.inputs["Emission Color"].is_linked else vol.inputs["Color"]
        if not src_sock.is_linked:
            raise ValueError(f"material '{mat.name}' has no color input to outline")
        src = src_sock.links[0].from_socket
        targets = [link.to_socket for link in nt.links if link.from_socket == src]   # emission, albedo
        b = NodeBuilder(nt)
        normal = b.attribute("normal", NODE + " normal").outputs["Vector"]
        to_cam = b.node("ShaderNodeVectorTransform", NODE + " to camera", {"Vector": normal},
                        vector_type="VECTOR", convert_from="OBJECT", convert_to="CAMERA")
        curvature = b.attribute("curvature", NODE + " curvature").outputs["Fac"]
        node = b.node("ShaderNodeGroup", NODE, {"Color": src, "Normal": to_cam.outputs["Vector"],
                                                "Curvature": curvature}, node_tree=outline_group())
        b.node("ShaderNodeTexCoord", NODE + " view")
        b.node("ShaderNodeCombineXYZ", NODE + " ortho", {"Z": -1.0})
        for sock in targets:
            b.link(node.outputs["Color"], sock)
    view, ortho = nt.nodes[NODE + " view"], nt.nodes[NODE + " ortho"]
    view.object = camera_obj
    if camera_obj is not None and camera_obj.data.type == "ORTHO":
        nt.links.new(ortho.outputs["Vector"], node.inputs["View"])
    else:
        nt.links.new(view.outputs["Object"], node.inputs["View"])
    node.inputs["Thickness"].default_value = float(thickness_mm)
    node.inputs["Sharp"].default_value = 1.0 if sharp else 0.0
    node.inputs["Outline Color"].default_value = (*color[:3], 1.0)
