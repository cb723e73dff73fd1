"""One way to build a node tree (shader materials, node groups, compositor groups): add a
node with its name, properties and inputs in one call, link sockets, and the Math /
Vector Math / Mix nodes the trees are made of as functions returning their output socket.

Inputs are given as ``{input: value}``: a socket is linked, anything else is set as the
input's default value; an input is named by its name, its identifier (Blender's Mix node
has three 'A' inputs, told apart as 'A_Float', 'A_Vector', 'A_Color') or its index.
Nodes are laid out left to right in the order they are added unless a location is given
(the trees are read by Volumina, not arranged by hand; the layout only keeps them legible).
"""
from __future__ import annotations

import bpy

# Vector Math operations whose result is the 'Value' output, not the 'Vector' one.
_SCALAR_VECTOR_OPS = ("DOT_PRODUCT", "LENGTH", "DISTANCE")


def socket(sockets, key):
    """The socket of ``sockets`` named, identified or indexed by ``key``."""
    if isinstance(key, int):
        return sockets[key]
    for s in sockets:
        if s.identifier == key:
            return s
    return sockets[key]


class NodeBuilder:
    """Builds into ``node_tree`` (a material's, a group's or a compositor's)."""

    COLUMN, ROW, PER_ROW = 200, 150, 8     # the automatic layout's grid

    def __init__(self, node_tree, clear: bool = False):
        self.tree = node_tree
        self.nodes, self.links = node_tree.nodes, node_tree.links
        if clear:
            self.nodes.clear()
        self.count = 0

    def node(self, kind: str, name: str | None = None, inputs: dict | None = None, location=None, **props):
        """A new node of ``kind``; ``name`` is its name and label (what code and the panel
        find it by), ``props`` its properties (set before the inputs: a Mix node's data
        type decides which inputs it shows), ``inputs`` what feeds it."""
        n = self.nodes.new(kind)
        self.count += 1
        n.location = location if location is not None else (self.COLUMN * (self.count % self.PER_ROW),
                                                             -self.ROW * (self.count // self.PER_ROW))
        if name:
            n.name = n.label = name
        for key, value in props.items():
            setattr(n, key, value)
        for key, value in (inputs or {}).items():
            self.feed(socket(n.inputs, key), value)
        return n

    def feed(self, target, value) -> None:
        """Link ``value`` into the input ``target`` if it is a socket, else set it."""
        if isinstance(value, bpy.types.NodeSocket):
            self.links.new(value, target)
        elif target.type == "VALUE":
            target.default_value = float(value)      # (NumPy numbers too)
        else:
            target.default_value = value

    def link(self, source, target) -> None:
        self.links.new(source, target)

    def math(self, op: str, a=None, b=None, c=None, name: str | None = None, clamp: bool = False, location=None):
        """A Math node's result; its inputs left as None keep their defaults."""
        inputs = {i: v for i, v in enumerate((a, b, c)) if v is not None}
        return self.node("ShaderNodeMath", name, inputs, location, operation=op, use_clamp=clamp).outputs[0]

    def vector(self, op: str, a=None, b=None, name: str | None = None, scale=None, location=None):
        """A Vector Math node's result ('Value' for dot products, lengths and distances)."""
        inputs = {i: v for i, v in enumerate((a, b)) if v is not None}
        if scale is not None:
            inputs["Scale"] = scale
        n = self.node("ShaderNodeVectorMath", name, inputs, location, operation=op)
        return n.outputs["Value" if op in _SCALAR_VECTOR_OPS else "Vector"]

    def mix_color(self, factor, a, b, name: str | None = None, **props):
        """An RGBA Mix node's result: ``a`` where the factor is 0, ``b`` where it is 1."""
        n = self.node("ShaderNodeMix", name, location=None, data_type="RGBA", **props)
        for key, value in (("Factor_Float", factor), ("A_Color", a), ("B_Color", b)):
            self.feed(socket(n.inputs, key), value)
        return socket(n.outputs, "Result_Color")

    def attribute(self, grid: str, name: str | None = None):
        """The Attribute node reading the grid ``grid`` at the shading point."""
        return self.node("ShaderNodeAttribute", name, attribute_type="GEOMETRY", attribute_name=grid)
