"""Component-based multidimensional transfer functions (thesis 3.1.7, Fig. 3.10).

A tree of plain dicts (so it is its own JSON form; nothing is ever ``eval``-ed):

    {"type": "component", "field": F, "tf": <TransferFunction1D dict, in F's units>}
        (a distance component may add "live": {"empty": name, "kind": "point" | "plane" | "box"}:
        in Blender the distance to that Empty is then computed in the shader)
    {"type": "field", "field": F}                      the raw field value as opacity
    {"type": "sum", "inputs": [...], "weights": [...]}                       Eq. 3.10
    {"type": "product", "inputs": [...], "weight": w}              Eq. 3.11 (modulation)
    {"type": "min", "inputs": [...]}   {"type": "max", "inputs": [...]}
    {"type": "threshold", "field": F, "threshold": th, "below": node, "above": node}  Eq. 3.8
        (a threshold on "distance" may be "live" like a component: the lens of Fig. 3.16 is
        a live threshold on the distance to an Empty, see :func:`lens`)
    {"type": "mixture", "inputs": [...], "weights": [...]}    media mixed (channels, Eq. 2.13)
    {"type": "color", "fields": [R, G, B], "range": [lo, hi], "srgb": bool, "opacity": node}
        the voxel's own color (a color image's red, green and blue fields), the opacity of
        its ``opacity`` node

F names a field: "scalar", "gradient_magnitude", "curvature", "distance", "visibility",
"label:<name>", or "channel:<n>" (a multichannel study's channel n, from 1: core/channels.py).
Every node evaluates to (color (..., 3), opacity (...)) on arrays:
- sum: opacity = clamp(sum w_i a_i); color = the opacity-weighted mean of the colors;
- product: opacity = clamp(w prod a_i); color of the first input (the one being modulated),
  so Eq. 3.11 is product(inputs=[sum(Tf_d, Tf_g with w_d, w_g), field(curvature)], weight=w_k);
- min / max: opacity min / max; color of the input that gives it;
- threshold: ``below`` where field < th, else ``above``;
- mixture: the inputs are media in one volume: their extinctions sigma_i = -ln(1 - a_i) per
  mm add (times w_i) and each emits in proportion to its extinction, so the emission-
  absorption integral (Eq. 2.13) of the mixture is that of the summed medium: opacity
  1 - exp(-sum w_i sigma_i), color sum w_i sigma_i c_i / sum w_i sigma_i. Where channels
  overlap neither paints over the other (a sum of opacities saturates instead);
- color: color = the fields mapped from ``range`` to [0, 1] (sRGB-decoded to linear when
  ``srgb``), opacity = its ``opacity`` node's (a ramp on luminance, a background cut...).
"""
from __future__ import annotations

import copy
import json
import math
from dataclasses import dataclass

import numpy as np

from .distance import LIVE_DISTANCES
from .errors import ParameterError
from .labels import LABELS_FIELD
from .transfer import TransferFunction1D, extinction
from .vocabulary import Term, Vocabulary

FIELDS = Vocabulary("field", [
    Term("scalar", "Scalar", "The study's own values"),
    Term("gradient_magnitude", "Gradient magnitude", "How fast the values change: edges (thesis 3.1.3)"),
    Term("curvature", "Curvature", "Curvature of the iso-surfaces, 1/mm (thesis 3.1.4)"),
    Term("distance", "Distance", "Distance in mm to a point, plane, iso-surface or mesh (thesis 3.1.5)"),
    Term("visibility", "Visibility", "How much of each voxel the camera sees (thesis 3.1.6)"),
    Term("color_distance", "Color distance", "Distance in color to the background (color studies: the "
         "embedding medium around a cryosection)"),
])
OPERATORS = Vocabulary("operator", [
    Term("sum", "Sum", "Weighted sum of the opacities (Eq. 3.10)"),
    Term("mixture", "Mixture", "Media mixed: extinctions add, each glows by its own (channels that overlap)"),
    Term("max", "Max", "The more opaque one"),
    Term("min", "Min", "The less opaque one"),
    Term("product", "Product", "Modulation: the first scaled by the others (Eq. 3.11)"),
])
MAX_DEPTH = 32
WEIGHTED = ("sum", "mixture")     # operators with one weight per input


def is_label_field(name: str) -> bool:
    """A segmentation field: one structure ('label:<name>', a 0/1 mask) or the atlas's
    structure indices ('labels', core/labels.py). Renderers read them by nearest voxel."""
    return name == LABELS_FIELD or (name.startswith("label:") and len(name) > 6)


LIVE_FIELD = "distance@"      # + a number: one live Empty's distance, as array renderers read it


def live_field(index: int) -> str:
    """The field name of the ``index``-th live Empty's distance (see :func:`with_live_fields`)."""
    return f"{LIVE_FIELD}{int(index)}"


def is_live_field(name: str) -> bool:
    """Whether ``name`` is a numbered live distance field ('distance@0', ...)."""
    return name.startswith(LIVE_FIELD) and name[len(LIVE_FIELD):].isdigit()


CHANNEL_FIELD = "channel:"     # + the channel's number from 1 (core/channels.py)
MIN_TRANSMISSION = 1e-4        # a mixture's opacities are capped at 1 - this before -ln (finite extinction)


def is_channel_field(name: str) -> bool:
    """A multichannel study's channel ('channel:1', 'channel:2', ...)."""
    return isinstance(name, str) and name.startswith(CHANNEL_FIELD) and name[len(CHANNEL_FIELD):].isdigit() \
        and int(name[len(CHANNEL_FIELD):]) >= 1


def _field_name_ok(name) -> bool:
    return isinstance(name, str) and (name in FIELDS or is_label_field(name) or is_live_field(name)
                                      or is_channel_field(name))


def validate(node, _seen=None, _depth=0) -> None:
    """Raise ParameterError with a path-like message for anything malformed."""
    _seen = set() if _seen is None else _seen
    if _depth > MAX_DEPTH:
        raise ParameterError(f"the transfer-function tree is deeper than {MAX_DEPTH} levels")
    if not isinstance(node, dict):
        raise ParameterError(f"a transfer-function node must be an object, got {type(node).__name__}")
    if id(node) in _seen:
        raise ParameterError("the transfer-function tree is cyclic (a node contains itself)")
    _seen = _seen | {id(node)}
    kind = node.get("type")
    if kind in ("component", "field", "threshold") and not _field_name_ok(node.get("field")):
        raise ParameterError(f"unknown field '{node.get('field')}'; use one of "
                             f"{', '.join(FIELDS)}, 'label:<name>', 'channel:<n>' or '{LABELS_FIELD}'")
    live = node.get("live")
    if live is not None and (kind not in ("component", "threshold") or node.get("field") != "distance"
                             or not isinstance(live, dict) or not live.get("empty")
                             or live.get("kind", "point") not in LIVE_DISTANCES):
        raise ParameterError("'live' is for distance components and thresholds: "
                             f"{{'empty': name, 'kind': {' or '.join(repr(k) for k in LIVE_DISTANCES)}}}")
    if kind == "component":
        if "tf" not in node:
            raise ParameterError("a component needs a 'tf' (1D transfer function)")
        TransferFunction1D.from_dict(node["tf"])
    elif kind in OPERATORS:
        inputs = node.get("inputs")
        if not isinstance(inputs, list) or not inputs:
            raise ParameterError(f"'{kind}' needs a non-empty list of inputs")
        weights = node.get("weights", [1.0] * len(inputs)) if kind in WEIGHTED else [node.get("weight", 1.0)]
        if kind in WEIGHTED and len(weights) != len(inputs):
            raise ParameterError(f"'{kind}' has {len(inputs)} inputs but {len(weights)} weights")
        for w in weights:
            if not isinstance(w, (int, float)) or not math.isfinite(w):
                raise ParameterError(f"weight {w!r} is not a finite number")
        for child in inputs:
            validate(child, _seen, _depth + 1)
    elif kind == "threshold":
        th = node.get("threshold")
        if not isinstance(th, (int, float)) or not math.isfinite(th):
            raise ParameterError(f"threshold {th!r} is not a finite number")
        for side in ("below", "above"):
            if side not in node:
                raise ParameterError(f"'threshold' needs a '{side}' node")
            validate(node[side], _seen, _depth + 1)
    elif kind == "color":
        _validate_color(node)
        validate(node["opacity"], _seen, _depth + 1)
    elif kind != "field":
        raise ParameterError(("a transfer-function node has no 'type'" if kind is None else
                              f"unknown node type '{kind}'") + "; use component, field, "
                             f"{', '.join(OPERATORS)}, threshold or color")


def _validate_color(node) -> None:
    fields = node.get("fields")
    if not isinstance(fields, list) or len(fields) != 3 or not all(_field_name_ok(f) for f in fields):
        raise ParameterError("a 'color' node needs 'fields': the three fields of its red, green and blue")
    lo_hi = node.get("range", [0.0, 1.0])
    if not (isinstance(lo_hi, list) and len(lo_hi) == 2 and all(isinstance(v, (int, float)) and math.isfinite(v)
                                                               for v in lo_hi) and lo_hi[1] > lo_hi[0]):
        raise ParameterError(f"a 'color' node's range {lo_hi!r} is not two increasing numbers (the values of "
                             "black and full color)")
    if "opacity" not in node:
        raise ParameterError("a 'color' node needs an 'opacity' node")


# --- the one canonical walk and numbering ------------------------------------------------
#
# Every consumer of a tree (NumPy evaluation, GLSL generator and packer, the node-tree
# material, the assessment, the panel's sliders) takes node order and tunable numbers from
# here; none walks a tree itself.
#
# Order: pre-order. A node comes before its children; an operator's children are its
# inputs in order, a threshold's are ``below`` then ``above``. A node is named by its path,
# the tuple of child positions from the root (the root is ``()``).
#
# Tunables: the numbers a person (or the assessment) may change without changing the
# tree's shape, numbered in that order, each kind on its own count from 0:
#   "weight"         a sum's weights (one per input, in input order), a product's weight
#   "threshold"      a threshold node's threshold
#   "point_x"        a component's opacity control point positions (point order)
#   "point_opacity"  a component's opacity control point opacities (point order)
# Components are numbered the same way ("component" numbers: the order of their look-up
# tables in the GPU caster). People read numbers from 1 (:attr:`Tunable.label`).

TUNABLE_KINDS = ("weight", "threshold", "point_x", "point_opacity")
TUNABLE_LABELS = {"weight": "Weight", "threshold": "Threshold", "point_x": "Point position",
                  "point_opacity": "Point opacity"}


def children(node: dict) -> list:
    """A node's children in canonical order (inputs; or below, above; or a color's opacity)."""
    if node.get("type") == "threshold":
        return [node["below"], node["above"]]
    if node.get("type") == "color":
        return [node["opacity"]]
    return list(node.get("inputs", []))


def walk(tree: dict):
    """(path, node) for every node of a (valid) tree, in the canonical pre-order."""
    stack = [((), tree)]
    while stack:
        path, node = stack.pop()
        yield path, node
        kids = children(node)
        stack.extend(((*path, i), kids[i]) for i in reversed(range(len(kids))))


def node_at(tree: dict, path: tuple) -> dict:
    """The node at ``path`` (see :func:`walk`)."""
    node = tree
    for i in path:
        node = children(node)[i]
    return node


@dataclass(frozen=True)
class Tunable:
    """One number of a tree: ``kind`` (TUNABLE_KINDS), ``number`` among that kind, the
    node's ``path``, ``slot`` within the node (a sum's input, a control point), the current
    ``value`` and the ``field`` the node reads (thresholds, components) or None."""
    kind: str
    number: int
    path: tuple
    slot: int
    value: float
    field: str | None = None

    @property
    def label(self) -> str:
        """What a person reads: 'Weight 1', 'Threshold 2' (numbered from 1)."""
        return f"{TUNABLE_LABELS[self.kind]} {self.number + 1}"


def _node_tunables(node: dict):
    """(kind, slot, value, field) of one node, in canonical order."""
    kind = node["type"]
    if kind in WEIGHTED:
        for i, w in enumerate(node.get("weights", [1.0] * len(node["inputs"]))):
            yield "weight", i, float(w), None
    elif kind == "product":
        yield "weight", 0, float(node.get("weight", 1.0)), None
    elif kind == "threshold":
        yield "threshold", 0, float(node["threshold"]), node["field"]
    elif kind == "component":
        points = node["tf"]["opacity_points"]
        for i, (x, _) in enumerate(points):
            yield "point_x", i, float(x), node["field"]
        for i, (_, a) in enumerate(points):
            yield "point_opacity", i, float(a), node["field"]


def tunables(tree: dict, kind: str | None = None) -> list[Tunable]:
    """The tree's tunables in canonical order, all kinds or one ``kind``."""
    if kind is not None and kind not in TUNABLE_KINDS:
        raise ParameterError(f"unknown tunable kind '{kind}'; choose {', '.join(TUNABLE_KINDS)}")
    count = dict.fromkeys(TUNABLE_KINDS, 0)
    out = []
    for path, node in walk(tree):
        for k, slot, value, fld in _node_tunables(node):
            out.append(Tunable(k, count[k], path, slot, value, fld))
            count[k] += 1
    return [t for t in out if kind is None or t.kind == kind]


def components(tree: dict) -> list[dict]:
    """The tree's component nodes in canonical order (their "component" numbers)."""
    return [node for _, node in walk(tree) if node["type"] == "component"]


def numbers(tree: dict) -> dict:
    """{path: {kind: [numbers]}} for every node: the numbers of its tunables by kind, and
    "component" (a one-item list) for components. Builders that recurse over a tree look
    their node's numbers up here instead of counting."""
    out = {path: {} for path, _ in walk(tree)}
    for t in tunables(tree):
        out[t.path].setdefault(t.kind, []).append(t.number)
    count = 0
    for path, node in walk(tree):
        if node["type"] == "component":
            out[path]["component"] = [count]
            count += 1
    return out


def with_tunables(tree: dict, kind: str, values) -> dict:
    """A copy of ``tree`` whose tunables of ``kind`` take ``values`` (one per tunable, in
    canonical order; None keeps a value). Control points go through
    :meth:`TransferFunction1D.with_point` one after the other (kept in order, opacities
    clamped to [0, 1]), so a point moved past its neighbour takes its place."""
    found = tunables(tree, kind)
    values = list(values)
    if len(values) != len(found):
        raise ParameterError(f"the tree has {len(found)} {TUNABLE_LABELS[kind].lower()}(s), "
                             f"{len(values)} values were given")
    out = copy.deepcopy(tree)
    for t, v in zip(found, values):
        if v is None:
            continue
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ParameterError(f"{t.label} must be a finite number, got {v!r}")
        node = node_at(out, t.path)
        if kind == "weight" and node["type"] in WEIGHTED:
            node["weights"] = list(node.get("weights", [1.0] * len(node["inputs"])))
            node["weights"][t.slot] = float(v)
        elif kind == "weight":
            node["weight"] = float(v)
        elif kind == "threshold":
            node["threshold"] = float(v)
        else:
            tf = TransferFunction1D.from_dict(node["tf"])
            moved = tf.with_point(t.slot, x=v) if kind == "point_x" else tf.with_point(t.slot, opacity=v)
            node["tf"] = moved.to_dict()
    validate(out)
    return out


def set_tunable(tree: dict, kind: str, number: int, value: float) -> dict:
    """A copy of ``tree`` whose tunable ``number`` of ``kind`` is ``value``."""
    found = tunables(tree, kind)
    if isinstance(number, bool) or not isinstance(number, int) or not 0 <= number < len(found):
        shown = number + 1 if isinstance(number, int) else number
        raise ParameterError(f"there is no {TUNABLE_LABELS[kind].lower()} {shown}; the tree has {len(found)}")
    values = [None] * len(found)
    values[number] = value
    return with_tunables(tree, kind, values)


def shape(tree: dict):
    """The tree's structure without its numbers: trees of one shape share a GLSL shader
    and a node layout."""
    kind = tree["type"]
    if kind in ("component", "field"):
        return (kind, tree["field"], "live" in tree)
    if kind == "threshold":
        return (kind, tree["field"], "live" in tree, shape(tree["below"]), shape(tree["above"]))
    if kind == "color":
        return (kind, tuple(tree["fields"]), bool(tree.get("srgb")), shape(tree["opacity"]))
    return (kind, tuple(shape(c) for c in tree["inputs"]))


def _node_fields(node) -> list:
    """The fields one node reads itself (a color node reads three)."""
    if node.get("type") == "color":
        return list(node["fields"])
    return [node["field"]] if "field" in node else []


def fields_used(node) -> set[str]:
    """The field names a (valid) tree reads."""
    return {f for _, n in walk(node) for f in _node_fields(n)}


def fields_in_order(node) -> list[str]:
    """The field names a tree reads, each once, in the canonical walk's order."""
    return list(dict.fromkeys(f for _, n in walk(node) for f in _node_fields(n)))


def grid_fields(node) -> set[str]:
    """The fields a tree reads from grids (live Empty distances are computed in shaders)."""
    return {f for _, n in walk(node) if "live" not in n for f in _node_fields(n)}


def with_live_fields(tree: dict) -> tuple[dict, list[dict]]:
    """For renderers handed arrays (core.raycast, the GPU caster): a copy of ``tree`` whose
    live distance nodes read one field per Empty and kind ('distance@0', 'distance@1', ...)
    instead of following the Empty, and those specifications ({'empty', 'kind'}) in field
    order. Several cutters and a lens can then each have their own distance."""
    out = copy.deepcopy(tree)
    specs: list[dict] = []
    for _, node in walk(out):
        if "live" in node:
            spec = {"empty": node["live"]["empty"], "kind": node["live"].get("kind", "point")}
            if spec not in specs:
                specs.append(spec)
            node["field"] = live_field(specs.index(spec))
            del node["live"]
    return out, specs


def live_nodes(node) -> list[dict]:
    """The 'live' specifications ({'empty', 'kind'}) of a tree's live distance nodes."""
    return [n["live"] for _, n in walk(node) if "live" in n]


def live_empties(node) -> set[str]:
    """Names of the Empties a tree's live distance components follow."""
    return {d["empty"] for d in live_nodes(node)}


def evaluate(tree: dict, fields: dict) -> tuple[np.ndarray, np.ndarray]:
    """Classify: (color (..., 3) float32, opacity (...) float32) for the field arrays in
    ``fields`` ({name: array}, all the same shape)."""
    validate(tree)
    missing = fields_used(tree) - set(fields)
    if missing:
        raise ParameterError(f"the transfer function needs field(s) {', '.join(sorted(missing))}, "
                             f"which are not computed (have: {', '.join(sorted(fields)) or 'none'})")
    shapes = {np.shape(fields[f]) for f in fields_used(tree)}
    if len(shapes) > 1:
        raise ParameterError(f"fields differ in shape: {sorted(shapes)}")
    return _eval(tree, fields)


def _eval(node, fields):
    kind = node["type"]
    if kind == "component":
        tf = TransferFunction1D.from_dict(node["tf"])
        x = np.asarray(fields[node["field"]], dtype=np.float32)
        return tf.color(x).astype(np.float32), tf.opacity(x).astype(np.float32)
    if kind == "field":
        x = np.asarray(fields[node["field"]], dtype=np.float32)
        return np.ones((*x.shape, 3), np.float32), np.clip(x, 0.0, 1.0)
    if kind == "threshold":
        below_c, below_a = _eval(node["below"], fields)
        above_c, above_a = _eval(node["above"], fields)
        low = np.asarray(fields[node["field"]]) < node["threshold"]
        return np.where(low[..., None], below_c, above_c), np.where(low, below_a, above_a)
    if kind == "color":
        return _eval_color(node, fields), _eval(node["opacity"], fields)[1]
    parts = [_eval(child, fields) for child in node["inputs"]]
    colors = np.stack([c for c, _ in parts])
    alphas = np.stack([a for _, a in parts])
    if kind == "mixture":
        w = np.asarray(node.get("weights", [1.0] * len(parts)), np.float32).reshape(-1, *[1] * alphas[0].ndim)
        sigma = w * -np.log(np.maximum(1.0 - alphas, np.float32(MIN_TRANSMISSION)))
        total = sigma.sum(axis=0)
        color = (sigma[..., None] * colors).sum(axis=0) / np.maximum(total, 1e-12)[..., None]
        return color.astype(np.float32), (1.0 - np.exp(-total)).astype(np.float32)
    if kind == "sum":
        w = np.asarray(node.get("weights", [1.0] * len(parts)), np.float32).reshape(-1, *[1] * alphas[0].ndim)
        wa = w * alphas
        total = wa.sum(axis=0)
        color = (wa[..., None] * colors).sum(axis=0) / np.maximum(total, 1e-12)[..., None]
        return color.astype(np.float32), np.clip(total, 0.0, 1.0)
    if kind == "product":
        return colors[0], np.clip(float(node.get("weight", 1.0)) * alphas.prod(axis=0), 0.0, 1.0)
    pick = alphas.argmin(axis=0) if kind == "min" else alphas.argmax(axis=0)
    color = np.take_along_axis(colors, pick[None, ..., None].repeat(3, axis=-1), axis=0)[0]
    return color, np.take_along_axis(alphas, pick[None], axis=0)[0]


def srgb_decode(x):
    """sRGB-encoded values in [0, 1] -> linear (IEC 61966-2-1), as the shaders compute it."""
    x = np.clip(np.asarray(x, np.float32), 0.0, 1.0)
    return np.where(x <= 0.04045, x / 12.92, ((x + 0.055) / 1.055) ** 2.4).astype(np.float32)


def _eval_color(node, fields) -> np.ndarray:
    lo, hi = (float(v) for v in node.get("range", [0.0, 1.0]))
    rgb = np.stack([(np.asarray(fields[f], np.float32) - lo) / np.float32(hi - lo) for f in node["fields"]], -1)
    rgb = np.clip(rgb, 0.0, 1.0)
    return srgb_decode(rgb) if node.get("srgb") else rgb.astype(np.float32)


def to_json(tree: dict) -> str:
    """The (validated) tree as indented JSON text."""
    validate(tree)
    return json.dumps(tree, indent=1)


def from_json(text: str) -> dict:
    """A tree from JSON text, validated; bad JSON is a ParameterError."""
    try:
        tree = json.loads(text)
    except json.JSONDecodeError as err:
        raise ParameterError(f"transfer-function JSON is invalid: {err}") from err
    except RecursionError as err:
        raise ParameterError(f"transfer-function JSON is nested too deeply (a tree has at most {MAX_DEPTH} "
                             "levels)") from err
    validate(tree)
    return tree


def component(field: str, tf: TransferFunction1D) -> dict:
    """A component node: the 1D function ``tf`` on field ``field``."""
    return {"type": "component", "field": field, "tf": tf.to_dict()}


def ramp_component(field: str, lo: float, hi: float, opacity: float, color) -> dict:
    """A component whose opacity rises linearly from 0 at ``lo`` to ``opacity`` at ``hi``
    in one color: a starting point a person then tunes."""
    if not hi > lo:
        hi = lo + 1.0
    return component(field, TransferFunction1D([(lo, 0.0), (hi, float(opacity))],
                                               [(lo, tuple(color)), (hi, tuple(color))]))


def thresholded(field: str, threshold: float, below: dict, above: dict) -> dict:
    """Eq. 3.8: ``below`` where ``field`` < threshold, ``above`` elsewhere."""
    return {"type": "threshold", "field": field, "threshold": float(threshold),
            "below": below, "above": above}


def lens(context: dict, focus: dict, radius_mm: float, context_scale: float = 0.1,
         empty: str | None = None) -> dict:
    """The segmentation lens of Fig. 3.16: outside a sphere of ``radius_mm`` (around the
    Empty ``empty``, live in the shader, or around the point the 'distance' field measures
    to) the ``context`` function renders as it is, e.g. an opaque iso-surface; inside, its
    opacity is scaled by ``context_scale`` and the ``focus`` function (e.g. a max over one
    component per segmentation label) shows through, the two joined as a sum (Eq. 3.10).
    The radius is the threshold, so the panel edits (and animates) it like any other."""
    if not math.isfinite(radius_mm) or radius_mm <= 0:
        raise ParameterError(f"the lens radius must be a positive number of mm, got {radius_mm}")
    if not math.isfinite(context_scale) or not 0 <= context_scale <= 1:
        raise ParameterError(f"the lens's context scale must lie in [0, 1], got {context_scale}")
    node = thresholded("distance", radius_mm,
                       {"type": "sum", "weights": [float(context_scale), 1.0], "inputs": [context, focus]},
                       context)
    if empty:
        node["live"] = {"empty": empty, "kind": "point"}
    validate(node)
    return node


def preclassify(tree: dict, fields: dict, unit_distance_mm: float = 1.0):
    """Pre-classification (3.1.1): bake the tree at the data's resolution into a color
    vector field (3, z, y, x) and an extinction field (z, y, x) per mm, ready for the
    'color' and 'density' grids."""
    color, alpha = evaluate(tree, fields)
    return (np.ascontiguousarray(np.moveaxis(color, -1, 0), dtype=np.float32),
            extinction(alpha, unit_distance_mm))


# Editing at the root, as the panel's component list does: the root is an operator whose
# inputs are the list; a lone component becomes the first input of a new root.
def root_inputs(tree: dict) -> list:
    """The list the panel shows: the root operator's inputs, or the tree itself."""
    return list(tree["inputs"]) if tree.get("type") in OPERATORS else [tree]


def add_input(tree: dict | None, node: dict, op: str = "sum", weight: float = 1.0) -> dict:
    """A new tree with ``node`` appended to the root's inputs (joined with ``op`` when the
    root is not already that operator). ``weight`` is the new input's sum weight."""
    if op not in OPERATORS:
        raise ParameterError(f"unknown operator '{op}'; choose {', '.join(OPERATORS)}")
    validate(node)
    if tree is None:
        return node
    tree = json.loads(json.dumps(tree))
    if tree.get("type") != op:
        tree = {"type": op, "inputs": [tree], **({"weights": [1.0]} if op in WEIGHTED else {})}
    tree["inputs"].append(node)
    if op in WEIGHTED:
        tree["weights"] = [*tree.get("weights", [1.0] * (len(tree["inputs"]) - 1)), float(weight)]
    validate(tree)
    return tree


def remove_input(tree: dict, index: int) -> dict:
    """A new tree without the root's input ``index``; one input left replaces the root."""
    items = root_inputs(tree)
    if len(items) < 2:
        raise ParameterError("the transfer function has a single component; it cannot be removed "
                             "(choose a 1D preset instead)")
    if not 0 <= index < len(items):
        raise ParameterError(f"there is no component {index} (the function has {len(items)})")
    tree = json.loads(json.dumps(tree))
    del tree["inputs"][index]
    if "weights" in tree:
        del tree["weights"][index]
    if len(tree["inputs"]) == 1:
        return tree["inputs"][0]
    return tree


def move_input(tree: dict, index: int, offset: int) -> dict:
    """A new tree with the root's input ``index`` moved by ``offset`` places (clamped);
    its weight moves with it."""
    items = root_inputs(tree)
    if not 0 <= index < len(items):
        raise ParameterError(f"there is no component {index} (the function has {len(items)})")
    target = min(max(index + offset, 0), len(items) - 1)
    if target == index or len(items) < 2:
        return tree
    tree = json.loads(json.dumps(tree))
    for key in ("inputs", "weights"):
        if key in tree:
            tree[key].insert(target, tree[key].pop(index))
    return tree


def describe(node: dict) -> str:
    """One line for a node, as the panel lists it."""
    kind = node["type"]
    if kind == "component":
        live = f" (live: {node['live']['empty']})" if "live" in node else ""
        return f"{node['field'].replace('_', ' ')}{live}"
    if kind == "field":
        return f"{node['field'].replace('_', ' ')} as opacity"
    if kind == "threshold":
        return f"threshold on {node['field'].replace('_', ' ')} at {node['threshold']:.4g}"
    if kind == "color":
        return "the voxels' own color"
    return f"{kind} of {len(node['inputs'])}"
