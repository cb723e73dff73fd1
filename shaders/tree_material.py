"""Multidimensional transfer functions (core/transfer_tree.py) as volume node trees, the
same in Cycles and EEVEE.

Each component reads its field's grid with an Attribute node, maps the field's range onto a
1D LUT image (nearest texel, see volume_material.LUT_SIZE) and yields (color, opacity);
operators become Math / Vector Math / Mix nodes with the semantics of transfer_tree; the
root's opacity becomes extinction -ln(1 - a) per mm. Two optical models:
- 'emission-absorption': Principled Volume density = extinction * scale, color and emission
  as in volume_material;
- 'emission': no absorption; emission = color * opacity * scale (for exact comparisons with
  the NumPy look-up: a slab of thickness L renders color * opacity * scale * L).
"""
from __future__ import annotations

import bpy
import numpy as np

from ..core import transfer_tree as tt
from ..core.errors import ParameterError
from ..core.transfer import TransferFunction1D
from .volume_material import LUT_SIZE, MIN_TRANSMISSION, lut_image

MODELS = ("emission-absorption", "emission")


class _Builder:
    def __init__(self, mat, ranges, grid_names, units_per_mm=0.001):
        self.units_per_mm = units_per_mm
        self.tree = mat.node_tree
        self.nodes, self.links = self.tree.nodes, self.tree.links
        self.ranges, self.grid_names = ranges, grid_names
        self.mat_name = mat.name
        self.count = 0
        self.tunables = []   # (node name, label): weights and thresholds, in tree order

    def node(self, kind, **props):
        n = self.nodes.new(kind)
        self.count += 1
        n.location = (-200 * (self.count % 8), -150 * (self.count // 8))
        for k, v in props.items():
            setattr(n, k, v)
        return n

    def math(self, op, a, b=None, c=None):
        n = self.node("ShaderNodeMath", operation=op)
        for i, v in enumerate((a, b, c)):
            if v is None:
                continue
            if isinstance(v, bpy.types.NodeSocket):
                self.links.new(v, n.inputs[i])
            else:
                n.inputs[i].default_value = float(v)
        return n.outputs[0]

    def tunable(self, socket, label):
        """Name the node that holds a weight or threshold so the panel can show (and the
        user animate) its input, and so the tree can be saved back with its value."""
        node = socket.node
        node.name = node.label = f"{label} {len(self.tunables)}"
        self.tunables.append(node.name)
        return socket

    def attribute(self, field):
        grid = self.grid_names.get(field, field)
        n = self.node("ShaderNodeAttribute", attribute_type="GEOMETRY", attribute_name=grid,
                      label=f"Field {field}")
        return n.outputs["Fac"]

    def mix_color(self, fac, a, b):
        """a where fac = 0, b where fac = 1."""
        n = self.node("ShaderNodeMix", data_type="RGBA", clamp_factor=True)
        self.links.new(fac, n.inputs["Factor"])
        self.links.new(a, n.inputs[6])
        self.links.new(b, n.inputs[7])
        return n.outputs[2]

    def scale_color(self, color, s):
        n = self.node("ShaderNodeVectorMath", operation="SCALE")
        self.links.new(color, n.inputs[0])
        self.links.new(s, n.inputs["Scale"])
        return n.outputs[0]

    def add_color(self, a, b):
        n = self.node("ShaderNodeVectorMath", operation="ADD")
        self.links.new(a, n.inputs[0])
        self.links.new(b, n.inputs[1])
        return n.outputs[0]

    def build(self, node):
        kind = node["type"]
        if kind == "component":
            return self.component(node)
        if kind == "field":
            white = self.node("ShaderNodeRGB")
            white.outputs[0].default_value = (1, 1, 1, 1)
            return white.outputs[0], self.math("MINIMUM", self.math("MAXIMUM", self.attribute(node["field"]), 0.0), 1.0)
        if kind == "threshold":
            bc, ba = self.build(node["below"])
            ac, aa = self.build(node["above"])
            source = self.live_distance(node["live"]) if "live" in node else self.attribute(node["field"])
            low = self.tunable(self.math("LESS_THAN", source, node["threshold"]), "Threshold")
            alpha = self.math("ADD", aa, self.math("MULTIPLY", low, self.math("SUBTRACT", ba, aa)))
            return self.mix_color(low, ac, bc), alpha
        parts = [self.build(child) for child in node["inputs"]]
        if kind == "sum":
            weights = node.get("weights", [1.0] * len(parts))
            total, color = None, None
            for (c, a), w in zip(parts, weights):
                wa = self.tunable(self.math("MULTIPLY", a, w), "Weight")
                total = wa if total is None else self.math("ADD", total, wa)
                wc = self.scale_color(c, wa)
                color = wc if color is None else self.add_color(color, wc)
            inv = self.math("DIVIDE", 1.0, self.math("MAXIMUM", total, 1e-12))
            return self.scale_color(color, inv), self.math("MINIMUM", total, 1.0)
        if kind == "product":
            alpha = parts[0][1]
            for _, a in parts[1:]:
                alpha = self.math("MULTIPLY", alpha, a)
            alpha = self.math("MINIMUM", self.tunable(self.math("MULTIPLY", alpha, node.get("weight", 1.0)),
                                                      "Weight"), 1.0)
            return parts[0][0], alpha
        color, alpha = parts[0]
        for c, a in parts[1:]:   # min / max fold: keep the running pick unless the next wins
            op = "LESS_THAN" if kind == "min" else "GREATER_THAN"
            wins = self.math(op, a, alpha)
            color = self.mix_color(wins, color, c)
            alpha = self.math("MINIMUM" if kind == "min" else "MAXIMUM", alpha, a)
        return color, alpha

    def live_distance(self, live):
        """Distance in mm from the shading point to an Empty, computed in the shader: to its
        origin ('point') or signed to its local XY plane ('plane'). Moving the Empty moves
        the cut with no recompute (the interactive clipping of Fig. 3.8)."""
        empty = bpy.data.objects.get(live.get("empty", ""))
        if empty is None:
            raise ParameterError(f"the Empty '{live.get('empty')}' driving the distance does not exist")
        tc = self.node("ShaderNodeTexCoord", object=empty, label=f"Empty {empty.name}")
        if live.get("kind", "point") == "plane":
            sep = self.node("ShaderNodeSeparateXYZ")
            self.links.new(tc.outputs["Object"], sep.inputs[0])
            local = sep.outputs["Z"]
        else:
            length = self.node("ShaderNodeVectorMath", operation="LENGTH")
            self.links.new(tc.outputs["Object"], length.inputs[0])
            local = length.outputs["Value"]
        return self.math("MULTIPLY", local, 1.0 / self.units_per_mm)

    def component(self, node):
        field = node["field"]
        tf = TransferFunction1D.from_dict(node["tf"])
        if "live" in node:
            source = self.live_distance(node["live"])
        elif field in self.ranges:
            source = self.attribute(field)
        else:
            raise ParameterError(f"field '{field}' is not attached to this volume; compute it first")
        # The LUT spans the function's own control points; beyond them it is constant,
        # exactly like TransferFunction1D itself.
        xs = [x for x, _ in tf.opacity_points] + [x for x, _ in tf.color_stops]
        lo, hi = min(xs), max(xs)
        hi = hi if hi > lo else lo + 1.0
        lut = tf.lut(LUT_SIZE, (lo, hi))
        t = self.math("MULTIPLY_ADD", source, 1.0 / (hi - lo), -lo / (hi - lo))
        t = self.math("MINIMUM", self.math("MAXIMUM", t, 0.0), 1.0)
        t = self.math("MULTIPLY_ADD", t, (LUT_SIZE - 1) / LUT_SIZE, 0.5 / LUT_SIZE)
        uv = self.node("ShaderNodeCombineXYZ")
        uv.inputs["Y"].default_value = 0.5
        self.links.new(t, uv.inputs["X"])
        img = lut_image(f"{self.mat_name} LUT {self.count}", lut)
        tex = self.node("ShaderNodeTexImage", image=img, interpolation="Closest", extension="EXTEND",
                        label=f"TF {field}")
        self.links.new(uv.outputs[0], tex.inputs["Vector"])
        return tex.outputs["Color"], tex.outputs["Alpha"]


def build_tree_material(name: str, tree: dict, ranges: dict, density_per_mm: float = 1.0,
                        model: str = "emission-absorption", ambient: float = 0.25,
                        grid_names: dict | None = None, units_per_mm: float = 0.001) -> bpy.types.Material:
    """Material ``name`` evaluating ``tree``; ``ranges`` lists the fields attached as grids
    (their (min, max)), ``grid_names`` maps field names to grid names ('scalar' reads
    'value'); ``units_per_mm`` converts live Empty distances. The tree is validated first;
    a failure leaves no material behind (an existing one is left as it was)."""
    tt.validate(tree)
    if model not in MODELS:
        raise ParameterError(f"unknown optical model '{model}'; choose {' or '.join(MODELS)}")
    names = {"scalar": "value", **(grid_names or {})}
    existed = name in bpy.data.materials
    mat = bpy.data.materials.get(name) or bpy.data.materials.new(name)
    old_images = [n.image for n in mat.node_tree.nodes if n.bl_idname == "ShaderNodeTexImage" and n.image]
    mat.node_tree.nodes.clear()
    b = _Builder(mat, ranges, names, units_per_mm)
    try:
        color, alpha = b.build(tree)
    except BaseException:
        if not existed:
            bpy.data.materials.remove(mat)
        raise
    for img in old_images:
        if img.users == 0:
            bpy.data.images.remove(img)
    mat["volumina_tunables"] = b.tunables
    mat["volumina_model"] = model
    vol = b.node("ShaderNodeVolumePrincipled")
    vol.inputs["Density Attribute"].default_value = ""
    out = b.node("ShaderNodeOutputMaterial")
    out.location = (400, 0)
    vol.location = (200, 0)
    b.links.new(vol.outputs[0], out.inputs["Volume"])
    b.links.new(color, vol.inputs["Emission Color"])
    if model == "emission":
        vol.inputs["Density"].default_value = 0.0
        b.links.new(b.math("MULTIPLY", alpha, density_per_mm), vol.inputs["Emission Strength"])
    else:
        floor = b.math("MAXIMUM", b.math("SUBTRACT", 1.0, alpha), MIN_TRANSMISSION)
        sigma = b.math("MULTIPLY", b.math("LOGARITHM", floor, float(np.e)), -float(density_per_mm))
        b.links.new(sigma, vol.inputs["Density"])
        b.links.new(color, vol.inputs["Color"])
        b.links.new(b.math("MULTIPLY", sigma, ambient), vol.inputs["Emission Strength"])
    return mat


def tree_with_current_values(mat, tree: dict) -> dict:
    """``tree`` with the weights and thresholds currently set on the material's nodes (the
    panel edits and animates those sockets directly)."""
    import copy
    out = copy.deepcopy(tree)
    names = list(mat.get("volumina_tunables", []))
    nodes = mat.node_tree.nodes
    values = iter(nodes[n].inputs[1].default_value for n in names if n in nodes)

    def walk(node):
        kind = node["type"]
        if kind == "threshold":
            walk(node["below"])
            walk(node["above"])
            node["threshold"] = float(next(values, node["threshold"]))
        elif kind == "sum":
            for child in node["inputs"]:
                walk(child)
            node["weights"] = [float(next(values, w)) for w in node.get("weights", [1.0] * len(node["inputs"]))]
        elif kind in ("product", "min", "max"):
            for child in node["inputs"]:
                walk(child)
            if kind == "product":
                node["weight"] = float(next(values, node.get("weight", 1.0)))
    walk(out)
    return out


def build_preclassified_material(name: str, density_per_mm: float = 1.0,
                                 ambient: float = 0.25) -> bpy.types.Material:
    """Pre-classification (3.1.1): color and extinction were baked into the grids
    'pre_color' (vector) and 'pre_sigma' (per mm); the shader only reads them."""
    mat = bpy.data.materials.get(name) or bpy.data.materials.new(name)
    mat.node_tree.nodes.clear()
    b = _Builder(mat, {}, {})
    color = b.node("ShaderNodeAttribute", attribute_type="GEOMETRY", attribute_name="pre_color",
                   label="Pre-classified color").outputs["Color"]
    sigma = b.math("MULTIPLY", b.attribute("pre_sigma"), density_per_mm)
    vol = b.node("ShaderNodeVolumePrincipled")
    vol.inputs["Density Attribute"].default_value = ""
    out = b.node("ShaderNodeOutputMaterial")
    b.links.new(vol.outputs[0], out.inputs["Volume"])
    b.links.new(sigma, vol.inputs["Density"])
    b.links.new(color, vol.inputs["Color"])
    b.links.new(color, vol.inputs["Emission Color"])
    b.links.new(b.math("MULTIPLY", sigma, ambient), vol.inputs["Emission Strength"])
    return mat
