"""Multidimensional transfer functions (core/transfer_tree.py) as volume node trees, the
same in Cycles and EEVEE.

Each component reads its field's grid with an Attribute node, maps the field's range onto a
1D LUT image (nearest texel, see volume_material.MATERIAL_LUT_SIZE) and yields (color, opacity);
operators become Math / Vector Math / Mix nodes with the semantics of transfer_tree; the
root's opacity becomes extinction -ln(1 - a) per mm. Two optical models:
- 'emission-absorption': Principled Volume density = extinction * scale, color and emission
  as in volume_material;
- 'emission': no absorption; emission = color * opacity * scale (for exact comparisons with
  the NumPy look-up: a slab of thickness L renders color * opacity * scale * L).
"""
from __future__ import annotations

import bpy

from ..core import transfer_tree as tt
from ..core.errors import ParameterError
from ..core.transfer import TransferFunction1D
from ..core.vdb import LABEL_BIT
from ..core.vocabulary import Term, Vocabulary
from .node_builder import NodeBuilder
from .volume_material import MATERIAL_LUT_SIZE, density_scale, extinction, lut_image, volume_shader

MODELS = Vocabulary("optical model", [
    Term("emission-absorption", "Emission-absorption", "Absorbing, glowing, scattering volume (for pictures)"),
    Term("emission", "Emission only", "Glow only, nothing absorbed (for exact comparisons with the NumPy look-up)"),
])
SOCKET_KINDS = ("weight", "threshold")   # tunables held by node sockets (points live in LUTs)


class _Builder(NodeBuilder):
    """Builds a tree's nodes into ``mat``: each tree node becomes (color, opacity) sockets."""

    def __init__(self, mat, tree=None, ranges=None, grid_names=None, study=None, units_per_mm=0.001,
                 offsets=None, label_fields=None):
        super().__init__(mat.node_tree)
        self.study, self.units_per_mm = study, units_per_mm
        self.label_fields = label_fields or {}
        self.offsets = offsets or {}
        self.tree = tree
        self.numbers = tt.numbers(tree) if tree else {}
        self.labels = {(t.kind, t.number): t.label for t in tt.tunables(tree)} if tree else {}
        self.ranges, self.grid_names = ranges or {}, grid_names or {}
        self.mat_name = mat.name

    def tunable(self, socket, kind, number):
        """Name the node holding weight or threshold ``number`` (core/transfer_tree.py's
        numbering) by its label ('Weight 1', 'Threshold 2') so the panel can show (and the
        user animate) its input, and the tree be read back with its value."""
        node = socket.node
        node.name = node.label = self.labels[(kind, number)]
        return socket

    def field_value(self, field):
        """The field's value at the shading point (its grid, plus the grid's offset: the
        study's values are stored relative to their minimum)."""
        if field in self.label_fields:
            return self.atlas_mask(field, *self.label_fields[field])
        grid = self.grid_names.get(field, field)
        n = self.node("ShaderNodeAttribute", attribute_type="GEOMETRY", attribute_name=grid, label=f"Field {field}")
        offset = self.offsets.get(field, 0.0)
        return self.math("ADD", n.outputs["Fac"], offset) if offset else n.outputs["Fac"]

    def atlas_mask(self, field, index, bits):
        """From the atlas's bit planes, each thresholded at 0.5 (exact wherever at most two
        structures meet, core/labels.py): for a structure's ``index``, 1 where every bit
        matches the index's and 0 elsewhere; for the 'labels' field (``index`` None) the
        structure index itself (the bits weighted by their powers of two)."""
        out = None
        for k in range(bits):
            plane = self.node("ShaderNodeAttribute", attribute_type="GEOMETRY", attribute_name=f"{LABEL_BIT}{k}",
                              label=f"Field {field} bit {k}")
            if index is None:
                bit = self.math("MULTIPLY", self.math("GREATER_THAN", plane.outputs["Fac"], 0.5), float(1 << k))
                out = bit if out is None else self.math("ADD", out, bit)
            else:
                bit = self.math("GREATER_THAN" if (index >> k) & 1 else "LESS_THAN", plane.outputs["Fac"], 0.5)
                out = bit if out is None else self.math("MULTIPLY", out, bit)
        return out

    def build(self, path=()):
        node = tt.node_at(self.tree, path)
        num = self.numbers[path]
        kind = node["type"]
        parts = [self.build((*path, i)) for i in range(len(tt.children(node)))]
        if kind == "component":
            return self.component(node)
        if kind == "field":
            white = self.node("ShaderNodeRGB")
            white.outputs[0].default_value = (1, 1, 1, 1)
            clamped = self.math("MINIMUM", self.math("MAXIMUM", self.field_value(node["field"]), 0.0), 1.0)
            return white.outputs[0], clamped
        if kind == "threshold":
            (bc, ba), (ac, aa) = parts
            source = self.live_distance(node["live"]) if "live" in node else self.field_value(node["field"])
            low = self.tunable(self.math("LESS_THAN", source, node["threshold"]), "threshold", num["threshold"][0])
            alpha = self.math("ADD", aa, self.math("MULTIPLY", low, self.math("SUBTRACT", ba, aa)))
            return self.mix_color(low, ac, bc, clamp_factor=True), alpha
        if kind == "sum":
            weights = node.get("weights", [1.0] * len(parts))
            total, color = None, None
            for (c, a), w, number in zip(parts, weights, num["weight"]):
                wa = self.tunable(self.math("MULTIPLY", a, w), "weight", number)
                total = wa if total is None else self.math("ADD", total, wa)
                wc = self.vector("SCALE", c, scale=wa)
                color = wc if color is None else self.vector("ADD", color, wc)
            inv = self.math("DIVIDE", 1.0, self.math("MAXIMUM", total, 1e-12))
            return self.vector("SCALE", color, scale=inv), self.math("MINIMUM", total, 1.0)
        if kind == "mixture":
            return self.mixture(node, parts, num["weight"])
        if kind == "color":
            return self.voxel_color(node), parts[0][1]
        if kind == "product":
            alpha = parts[0][1]
            for _, a in parts[1:]:
                alpha = self.math("MULTIPLY", alpha, a)
            weighted = self.tunable(self.math("MULTIPLY", alpha, node.get("weight", 1.0)), "weight", num["weight"][0])
            return parts[0][0], self.math("MINIMUM", weighted, 1.0)
        color, alpha = parts[0]
        for c, a in parts[1:]:   # min / max fold: keep the running pick unless the next wins
            op = "LESS_THAN" if kind == "min" else "GREATER_THAN"
            wins = self.math(op, a, alpha)
            color = self.mix_color(wins, color, c, clamp_factor=True)
            alpha = self.math("MINIMUM" if kind == "min" else "MAXIMUM", alpha, a)
        return color, alpha

    def mixture(self, node, parts, numbers):
        """Media mixed (transfer_tree 'mixture'): extinctions w_i sigma_i add, each glows by
        its own; opacity 1 - exp(-sum), color the extinction-weighted mean."""
        weights = node.get("weights", [1.0] * len(parts))
        total, color = None, None
        for (c, a), w, number in zip(parts, weights, numbers):
            floor = self.math("MAXIMUM", self.math("SUBTRACT", 1.0, a), tt.MIN_TRANSMISSION)
            sigma = self.math("MULTIPLY", self.math("LOGARITHM", floor, 2.718281828459045), -1.0)
            ws = self.tunable(self.math("MULTIPLY", sigma, w), "weight", number)
            total = ws if total is None else self.math("ADD", total, ws)
            wc = self.vector("SCALE", c, scale=ws)
            color = wc if color is None else self.vector("ADD", color, wc)
        inv = self.math("DIVIDE", 1.0, self.math("MAXIMUM", total, 1e-12))
        alpha = self.math("SUBTRACT", 1.0, self.math("EXPONENT", self.math("MULTIPLY", total, -1.0)))
        return self.vector("SCALE", color, scale=inv), alpha

    def voxel_color(self, node):
        """A color node's color: its three fields mapped from its range to [0, 1], sRGB-
        decoded to linear when it says so (as transfer_tree.srgb_decode)."""
        lo, hi = (float(v) for v in node.get("range", [0.0, 1.0]))
        parts = []
        for f in node["fields"]:
            x = self.math("MULTIPLY_ADD", self.field_value(f), 1.0 / (hi - lo), -lo / (hi - lo), clamp=True)
            if node.get("srgb"):
                curve = self.math("POWER", self.math("MULTIPLY_ADD", x, 1.0 / 1.055, 0.055 / 1.055), 2.4)
                low = self.math("LESS_THAN", x, 0.04045)
                x = self.math("ADD", curve, self.math("MULTIPLY", low,
                                                      self.math("SUBTRACT", self.math("DIVIDE", x, 12.92), curve)))
            parts.append(x)
        return self.node("ShaderNodeCombineXYZ", inputs={"X": parts[0], "Y": parts[1], "Z": parts[2]}).outputs[0]

    def study_units_per_mm(self):
        """The study object's current world scale (Blender units per mm), live: a driver
        on its world-space X scale (the study is scaled uniformly), so scaling the study
        keeps live distances in mm. Without a study object, the fixed ``units_per_mm``."""
        value = self.node("ShaderNodeValue", label="Study units per mm")
        value.outputs[0].default_value = self.units_per_mm
        if self.study is not None:
            fc = value.outputs[0].driver_add("default_value")
            fc.driver.type = "AVERAGE"
            var = fc.driver.variables.new()
            var.type = "TRANSFORMS"
            target = var.targets[0]
            target.id = self.study
            target.transform_type = "SCALE_X"
            target.transform_space = "WORLD_SPACE"
        return value.outputs[0]

    def live_distance(self, live):
        """Distance in mm from the shading point to an Empty, computed in the shader: to its
        origin ('point'), signed to its local XY plane ('plane') or the largest of its local
        coordinates' magnitudes ('box': cubes around it), in the Empty's own space
        (its whole transform, scale included) divided by the study's world units per mm, as
        core.distance.distance_in_frame computes it for Volumina's engines. Moving the Empty
        moves the cut with no recompute (the interactive clipping of Fig. 3.8)."""
        empty = bpy.data.objects.get(live.get("empty", ""))
        if empty is None:
            raise ParameterError(f"the Empty '{live.get('empty')}' driving the distance does not exist")
        here = self.node("ShaderNodeTexCoord", object=empty, label=f"Empty {empty.name}").outputs["Object"]
        kind = live.get("kind", "point")
        if kind == "plane":
            local = self.node("ShaderNodeSeparateXYZ", inputs={0: here}).outputs["Z"]
        elif kind == "box":
            sep = self.node("ShaderNodeSeparateXYZ", inputs={0: self.vector("ABSOLUTE", here)})
            local = self.math("MAXIMUM", self.math("MAXIMUM", sep.outputs["X"], sep.outputs["Y"]), sep.outputs["Z"])
        else:
            local = self.vector("LENGTH", here)
        return self.math("DIVIDE", local, self.study_units_per_mm())

    def component(self, node):
        field = node["field"]
        tf = TransferFunction1D.from_dict(node["tf"])
        if "live" in node:
            source = self.live_distance(node["live"])
        elif field in self.ranges:
            source = self.field_value(field)
        else:
            raise ParameterError(f"field '{field}' is not attached to this volume; compute it first")
        # The LUT spans the function's own control points; beyond them it is constant,
        # exactly like TransferFunction1D itself.
        xs = [x for x, _ in tf.opacity_points] + [x for x, _ in tf.color_stops]
        lo, hi = min(xs), max(xs)
        hi = hi if hi > lo else lo + 1.0
        lut = tf.lut(MATERIAL_LUT_SIZE, (lo, hi))
        t = self.math("MULTIPLY_ADD", source, 1.0 / (hi - lo), -lo / (hi - lo))
        t = self.math("MINIMUM", self.math("MAXIMUM", t, 0.0), 1.0)
        t = self.math("MULTIPLY_ADD", t, (MATERIAL_LUT_SIZE - 1) / MATERIAL_LUT_SIZE, 0.5 / MATERIAL_LUT_SIZE)
        uv = self.node("ShaderNodeCombineXYZ", inputs={"X": t, "Y": 0.5})
        img = lut_image(f"{self.mat_name} LUT {self.count}", lut)
        tex = self.node("ShaderNodeTexImage", inputs={"Vector": uv.outputs[0]}, image=img, interpolation="Closest",
                        extension="EXTEND", label=f"TF {field}")
        return tex.outputs["Color"], tex.outputs["Alpha"]


def build_tree_material(name: str, tree: dict, ranges: dict, density_per_mm: float = 1.0,
                        model: str = "emission-absorption", ambient: float = 0.25,
                        grid_names: dict | None = None, study=None,
                        units_per_mm: float = 0.001, offsets: dict | None = None,
                        label_fields: dict | None = None) -> bpy.types.Material:
    """Material ``name`` evaluating ``tree``; ``ranges`` lists the fields attached as grids
    (their (min, max)), ``grid_names`` maps field names to grid names ('scalar' reads
    'value'), ``offsets`` what to add to a grid's values ('scalar': the study's minimum, see
    core/vdb.py), ``label_fields`` the atlas structures ({field: (number, bit planes)}: read
    from the atlas's bit-plane grids, core/labels.py); live Empty distances are measured in
    mm of the ``study`` object's current scale (``units_per_mm`` when no study is given).
    The opacity scale is the socket of the node 'Density scale'
    (:func:`volume_material.set_density_scale`), so changing it
    rebuilds nothing. The tree is validated first; a failure leaves no material behind
    (an existing one is left as it was)."""
    tt.validate(tree)
    MODELS[model]      # an unknown model lists the choices
    names = {"scalar": "value", **(grid_names or {})}
    for live in tt.live_nodes(tree):
        if bpy.data.objects.get(live["empty"]) is None:
            raise ParameterError(f"the Empty '{live['empty']}' driving the distance does not exist")
    for field in tt.grid_fields(tree):
        if field not in ranges and not tt.is_label_field(field):
            raise ParameterError(f"field '{field}' is not attached to this volume; compute it first")
    existed = name in bpy.data.materials
    mat = bpy.data.materials.get(name) or bpy.data.materials.new(name)
    old_images = [n.image for n in mat.node_tree.nodes if n.bl_idname == "ShaderNodeTexImage" and n.image]
    mat.node_tree.nodes.clear()
    b = _Builder(mat, tree, ranges, names, study, units_per_mm, offsets, label_fields)
    try:
        color, alpha = b.build()
    except BaseException:
        if not existed:
            bpy.data.materials.remove(mat)
        raise
    for img in old_images:
        if img.users == 0:
            bpy.data.images.remove(img)
    mat["volumina_tunables"] = [t.label for t in tt.tunables(tree) if t.kind in SOCKET_KINDS]
    mat["volumina_model"] = model
    if model == "emission":
        volume_shader(b, color, None, ambient, emission=density_scale(b, alpha, density_per_mm))
    else:
        volume_shader(b, color, extinction(b, alpha, density_per_mm), ambient)
    return mat


def tree_with_current_values(mat, tree: dict) -> dict:
    """``tree`` with the weights and thresholds currently set on the material's nodes (the
    panel edits and animates those sockets directly)."""
    nodes = mat.node_tree.nodes
    for kind in SOCKET_KINDS:
        found = tt.tunables(tree, kind)
        values = [float(nodes[t.label].inputs[1].default_value) if t.label in nodes else None for t in found]
        tree = tt.with_tunables(tree, kind, values)
    return tree


def build_preclassified_material(name: str, density_per_mm: float = 1.0,
                                 ambient: float = 0.25) -> bpy.types.Material:
    """Pre-classification (3.1.1): color and extinction were baked into the grids
    'pre_color' (vector) and 'pre_sigma' (per mm); the shader only reads them."""
    mat = bpy.data.materials.get(name) or bpy.data.materials.new(name)
    b = NodeBuilder(mat.node_tree, clear=True)
    color = b.attribute("pre_color", "Pre-classified color").outputs["Color"]
    sigma = density_scale(b, b.attribute("pre_sigma", "Field pre_sigma").outputs["Fac"], density_per_mm)
    volume_shader(b, color, sigma, ambient)
    return mat
