"""Cutters: Empties that cut the study live, in every engine, with no field baked. Each is a
factor of a product at the root of the study's transfer-function tree (Eq. 3.11: the color
stays the study's, the opacity is multiplied), on the distance to its Empty measured in the
shader (core/transfer_tree.py's live distance components):

- a plane cutter keeps what lies on its Empty's +Z side (the Empty's XY plane is the cut);
- a sphere cutter removes what lies within its radius of the Empty (the radius is the
  component's control point, editable and animatable like any other);
- a box cutter removes what lies inside its cube (half its side is that control point); scale
  the Empty along its axes to make it a box of any proportions, rotate it to tilt it.

Several cutters multiply; moving, rotating or keyframing an Empty moves its cut. Removing
the cutters gives back the study's classification as it was (the 1D preset or the tree).
"""
from __future__ import annotations

import bpy

from ..core import transfer_tree as tt
from ..core.errors import VoluminaError
from ..core.transfer import TransferFunction1D
from . import classification
from .framing import world_bounds
from .study import Study

CUTTER_KINDS = ("plane", "sphere", "box")
CUTTER_KEY = "volumina_cutter"      # on a cutter's Empty: its kind
EDGE_MM = 1.0                        # the cut's soft edge, each side (anti-aliased, not a step)


def _cut_component(kind: str, empty: str, radius_mm: float, reach_mm: float) -> dict:
    """``reach_mm``: the farthest distance that matters (the function is sampled into a
    table over its points' range, so that range stays near the study's size)."""
    if kind == "plane":        # signed distance to the plane: keep the +Z side
        points = [(-reach_mm, 0.0), (-EDGE_MM, 0.0), (EDGE_MM, 1.0), (reach_mm, 1.0)]
        live_kind = "plane"
    else:                      # distance to the point, or the box's: clear within the radius
        points = [(0.0, 0.0), (radius_mm - EDGE_MM, 0.0), (radius_mm + EDGE_MM, 1.0), (reach_mm, 1.0)]
        live_kind = "point" if kind == "sphere" else "box"
    tf = TransferFunction1D(points, [(points[0][0], (1.0, 1.0, 1.0)), (points[-1][0], (1.0, 1.0, 1.0))])
    node = tt.component("distance", tf)
    node["live"] = {"empty": empty, "kind": live_kind}
    return node


def _is_cut(node: dict) -> bool:
    empty = bpy.data.objects.get(node.get("live", {}).get("empty", "")) if node.get("type") == "component" else None
    return empty is not None and CUTTER_KEY in empty


def cutters(study: Study) -> list:
    """The study's cutter Empties, in the order they were added."""
    tree = study.tree
    if not tree or tree.get("type") != "product":
        return []
    return [bpy.data.objects[n["live"]["empty"]] for n in tree["inputs"] if _is_cut(n)]


def add_cutter(context, study: Study, kind: str = "plane", radius_mm: float | None = None):
    """An Empty at the study's centre that cuts it (``kind``: plane, sphere or box; a
    sphere's radius or half a box's side, ``radius_mm``, defaults to a quarter of the
    study's extent). Returns the Empty."""
    if kind not in CUTTER_KINDS:
        raise VoluminaError(f"'{kind}' is not a cutter; choose {' or '.join(CUTTER_KINDS)}")
    context.view_layer.update()
    lo, hi = world_bounds(study.obj)
    units_per_mm = study.settings.mm_to_units or 0.001
    extent_mm = max(hi - lo) / units_per_mm
    radius = float(radius_mm if radius_mm is not None else extent_mm / 4)
    reach = 4 * extent_mm + 2 * radius
    if not radius > 2 * EDGE_MM:
        raise VoluminaError(f"a {kind} cutter's size must exceed {2 * EDGE_MM:g} mm, not {radius:g}")
    empty = bpy.data.objects.new(f"Volumina {kind} cutter", None)
    empty[CUTTER_KEY] = kind
    empty.empty_display_type = {"plane": "SINGLE_ARROW", "sphere": "SPHERE", "box": "CUBE"}[kind]
    empty.empty_display_size = (extent_mm / 3 if kind == "plane" else radius) * units_per_mm
    empty.location = (lo + hi) / 2
    context.scene.collection.objects.link(empty)
    try:
        tree = classification.current_tree(study)
        if tree is None:
            tree = tt.component("scalar", study.preset_tf())
        if tree.get("type") == "product" and any(_is_cut(n) for n in tree["inputs"]):
            tree["inputs"].append(_cut_component(kind, empty.name, radius, reach))
        else:
            tree = {"type": "product", "inputs": [tree, _cut_component(kind, empty.name, radius, reach)],
                    "weight": 1.0}
        classification.apply_tree(context, study, tree)
    except BaseException:
        bpy.data.objects.remove(empty)
        raise
    return empty


def remove_cutters(context, study: Study) -> int:
    """Remove the study's cutters (their Empties too) and give back its classification as
    it was before the first; returns how many went."""
    tree = classification.current_tree(study)
    gone = cutters(study)
    if not gone:
        return 0
    kept = [n for n in tree["inputs"] if not _is_cut(n)]
    base = kept[0] if len(kept) == 1 else {**tree, "inputs": kept}
    if base.get("type") == "component" and base.get("field") == "scalar" and \
            TransferFunction1D.from_dict(base["tf"]).to_dict() == study.preset_tf().to_dict():
        classification.apply_preset(study)          # it was the 1D preset (the tree goes)
    else:
        classification.apply_tree(context, study, base)
    for empty in gone:
        bpy.data.objects.remove(empty)
    return len(gone)
