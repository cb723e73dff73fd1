"""Component-based multidimensional transfer functions (thesis 3.1.7, Fig. 3.10).

A tree of plain dicts (so it is its own JSON form; nothing is ever ``eval``-ed):

    {"type": "component", "field": F, "tf": <TransferFunction1D dict, in F's units>}
        (a distance component may add "live": {"empty": name, "kind": "point" | "plane"}:
        in Blender the distance to that Empty is then computed in the shader)
    {"type": "field", "field": F}                      the raw field value as opacity
    {"type": "sum", "inputs": [...], "weights": [...]}                       Eq. 3.10
    {"type": "product", "inputs": [...], "weight": w}              Eq. 3.11 (modulation)
    {"type": "min", "inputs": [...]}   {"type": "max", "inputs": [...]}
    {"type": "threshold", "field": F, "threshold": th, "below": node, "above": node}  Eq. 3.8
        (a threshold on "distance" may be "live" like a component: the lens of Fig. 3.16 is
        a live threshold on the distance to an Empty, see :func:`lens`)

F names a field: "scalar", "gradient_magnitude", "curvature", "distance", "visibility", or
"label:<name>". Every node evaluates to (color (..., 3), opacity (...)) on arrays:
- sum: opacity = clamp(sum w_i a_i); color = the opacity-weighted mean of the colors;
- product: opacity = clamp(w prod a_i); color of the first input (the one being modulated),
  so Eq. 3.11 is product(inputs=[sum(Tf_d, Tf_g with w_d, w_g), field(curvature)], weight=w_k);
- min / max: opacity min / max; color of the input that gives it;
- threshold: ``below`` where field < th, else ``above``.
"""
from __future__ import annotations

import json
import math

import numpy as np

from .errors import ParameterError
from .transfer import TransferFunction1D

FIELDS = ("scalar", "gradient_magnitude", "curvature", "distance", "visibility")
OPERATORS = ("sum", "product", "min", "max")
MAX_DEPTH = 32


def _field_name_ok(name) -> bool:
    return isinstance(name, str) and (name in FIELDS or (name.startswith("label:") and len(name) > 6))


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
                             f"{', '.join(FIELDS)} or 'label:<name>'")
    live = node.get("live")
    if live is not None and (kind not in ("component", "threshold") or node.get("field") != "distance"
                             or not isinstance(live, dict) or not live.get("empty")
                             or live.get("kind", "point") not in ("point", "plane")):
        raise ParameterError("'live' is for distance components and thresholds: "
                             "{'empty': name, 'kind': 'point' or 'plane'}")
    if kind == "component":
        if "tf" not in node:
            raise ParameterError("a component needs a 'tf' (1D transfer function)")
        TransferFunction1D.from_dict(node["tf"])
    elif kind in OPERATORS:
        inputs = node.get("inputs")
        if not isinstance(inputs, list) or not inputs:
            raise ParameterError(f"'{kind}' needs a non-empty list of inputs")
        weights = node.get("weights", [1.0] * len(inputs)) if kind == "sum" else [node.get("weight", 1.0)]
        if kind == "sum" and len(weights) != len(inputs):
            raise ParameterError(f"'sum' has {len(inputs)} inputs but {len(weights)} weights")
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
    elif kind != "field":
        raise ParameterError(f"unknown node type '{kind}'; use component, field, "
                             f"{', '.join(OPERATORS)} or threshold")


def _nodes(node):
    """Every node of a (valid) tree, depth first."""
    yield node
    for child in [*node.get("inputs", []), *[node[s] for s in ("below", "above") if s in node]]:
        yield from _nodes(child)


def fields_used(node) -> set[str]:
    """The field names a (valid) tree reads."""
    return {n["field"] for n in _nodes(node) if "field" in n}


def grid_fields(node) -> set[str]:
    """The fields a tree reads from grids (live Empty distances are computed in shaders)."""
    return {n["field"] for n in _nodes(node) if "field" in n and "live" not in n}


def live_empties(node) -> set[str]:
    """Names of the Empties a tree's live distance components follow."""
    return {n["live"]["empty"] for n in _nodes(node) if "live" in n}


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
    parts = [_eval(child, fields) for child in node["inputs"]]
    colors = np.stack([c for c, _ in parts])
    alphas = np.stack([a for _, a in parts])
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


def to_json(tree: dict) -> str:
    validate(tree)
    return json.dumps(tree, indent=1)


def from_json(text: str) -> dict:
    try:
        tree = json.loads(text)
    except json.JSONDecodeError as err:
        raise ParameterError(f"transfer-function JSON is invalid: {err}") from err
    validate(tree)
    return tree


def component(field: str, tf: TransferFunction1D) -> dict:
    return {"type": "component", "field": field, "tf": tf.to_dict()}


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
    from .transfer import extinction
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
        tree = {"type": op, "inputs": [tree], **({"weights": [1.0]} if op == "sum" else {})}
    tree["inputs"].append(node)
    if op == "sum":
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
    return f"{kind} of {len(node['inputs'])}"
