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
    nodes, links = ng.nodes, ng.links
    gin, gout = nodes.new("NodeGroupInput"), nodes.new("NodeGroupOutput")

    def math(op, a, b=None, clamp=False):
        n = nodes.new("ShaderNodeMath")
        n.operation, n.use_clamp = op, clamp
        for sock, v in ((n.inputs[0], a), (n.inputs[1], b)):
            if v is None:
                continue
            if isinstance(v, (int, float)):
                sock.default_value = float(v)
            else:
                links.new(v, sock)
        return n.outputs[0]

    def vec(op, a, b=None):
        n = nodes.new("ShaderNodeVectorMath")
        n.operation = op
        links.new(a, n.inputs[0])
        if b is not None:
            links.new(b, n.inputs[1])
        return n.outputs["Value"] if op in ("DOT_PRODUCT", "LENGTH") else n.outputs["Vector"]

    vn = math("ABSOLUTE", vec("DOT_PRODUCT", vec("NORMALIZE", gin.outputs["Normal"]),
                              vec("NORMALIZE", gin.outputs["View"])))
    # a normal of zero length (flat field) has no outline: |v . n| = 0 must not count
    has_normal = math("GREATER_THAN", vec("LENGTH", gin.outputs["Normal"]), 1e-12)
    tk = math("MULTIPLY", gin.outputs["Thickness"], math("MAXIMUM", gin.outputs["Curvature"], 0.0), clamp=True)
    mdot = math("SQRT", math("MULTIPLY", tk, math("SUBTRACT", 2.0, tk)))
    smooth = math("DIVIDE", vn, math("MAXIMUM", mdot, 1e-12), clamp=True)
    sharp = math("GREATER_THAN", math("ADD", math("SUBTRACT", vn, mdot), 1e-12), 0.0)  # vn >= mdot
    t = nodes.new("ShaderNodeMix")
    t.data_type = "FLOAT"
    links.new(gin.outputs["Sharp"], t.inputs["Factor"])
    links.new(smooth, t.inputs["A"])
    links.new(sharp, t.inputs["B"])
    keep = math("MAXIMUM", t.outputs["Result"], math("SUBTRACT", 1.0, has_normal))
    mix = nodes.new("ShaderNodeMix")
    mix.data_type = "RGBA"
    links.new(keep, mix.inputs["Factor"])
    links.new(gin.outputs["Outline Color"], [s for s in mix.inputs if s.identifier == "A_Color"][0])
    links.new(gin.outputs["Color"], [s for s in mix.inputs if s.identifier == "B_Color"][0])
    links.new([s for s in mix.outputs if s.identifier == "Result_Color"][0], gout.inputs["Color"])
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
        node = nt.nodes.new("ShaderNodeGroup")
        node.name = node.label = NODE
        node.node_tree = outline_group()
        nt.links.new(src, node.inputs["Color"])
        normal = nt.nodes.new("ShaderNodeAttribute")
        normal.name, normal.attribute_type, normal.attribute_name = NODE + " normal", "GEOMETRY", "normal"
        to_cam = nt.nodes.new("ShaderNodeVectorTransform")
        to_cam.name, to_cam.vector_type = NODE + " to camera", "VECTOR"
        to_cam.convert_from, to_cam.convert_to = "OBJECT", "CAMERA"
        nt.links.new(normal.outputs["Vector"], to_cam.inputs["Vector"])
        nt.links.new(to_cam.outputs["Vector"], node.inputs["Normal"])
        curv = nt.nodes.new("ShaderNodeAttribute")
        curv.name, curv.attribute_type, curv.attribute_name = NODE + " curvature", "GEOMETRY", "curvature"
        nt.links.new(curv.outputs["Fac"], node.inputs["Curvature"])
        view = nt.nodes.new("ShaderNodeTexCoord")
        view.name = NODE + " view"
        ortho = nt.nodes.new("ShaderNodeCombineXYZ")
        ortho.name = NODE + " ortho"
        ortho.inputs["Z"].default_value = -1.0
        for sock in targets:
            nt.links.new(node.outputs["Color"], sock)
    view, ortho = nt.nodes[NODE + " view"], nt.nodes[NODE + " ortho"]
    view.object = camera_obj
    if camera_obj is not None and camera_obj.data.type == "ORTHO":
        nt.links.new(ortho.outputs["Vector"], node.inputs["View"])
    else:
        nt.links.new(view.outputs["Object"], node.inputs["View"])
    node.inputs["Thickness"].default_value = float(thickness_mm)
    node.inputs["Sharp"].default_value = 1.0 if sharp else 0.0
    node.inputs["Outline Color"].default_value = (*color[:3], 1.0)
