"""Multidimensional transfer functions (thesis 3.1.7) evaluated in NumPy."""
import json

import numpy as np
import pytest

from volumina.core import transfer_tree as tt
from volumina.core.errors import ParameterError
from volumina.core.transfer import TransferFunction1D


def ramp_tf(color, a_lo=0.0, a_hi=1.0, lo=0.0, hi=1.0):
    return TransferFunction1D([(lo, a_lo), (hi, a_hi)], [(lo, color), (hi, color)])


@pytest.fixture
def fields():
    x = np.linspace(0, 1, 11, dtype=np.float32)
    return {"scalar": x, "gradient_magnitude": 1 - x, "curvature": np.full_like(x, 0.5)}


def test_component_equals_its_1d_function(fields):
    tf = ramp_tf((1, 0, 0))
    color, alpha = tt.evaluate(tt.component("scalar", tf), fields)
    assert np.allclose(alpha, tf.opacity(fields["scalar"])) and np.allclose(color, [1, 0, 0])


def test_weighted_sum_eq_3_10(fields):
    d, g = ramp_tf((1, 0, 0)), ramp_tf((0, 0, 1))
    tree = {"type": "sum", "weights": [0.5, 0.25],
            "inputs": [tt.component("scalar", d), tt.component("gradient_magnitude", g)]}
    color, alpha = tt.evaluate(tree, fields)
    ad, ag = d.opacity(fields["scalar"]), g.opacity(fields["gradient_magnitude"])
    assert np.allclose(alpha, np.clip(0.5 * ad + 0.25 * ag, 0, 1))
    red = 0.5 * ad / np.maximum(0.5 * ad + 0.25 * ag, 1e-12)
    assert np.allclose(color[:, 0], red, atol=1e-6)


def test_modulation_eq_3_11(fields):
    d, g = ramp_tf((1, 0, 0)), ramp_tf((0, 1, 0))
    inner = {"type": "sum", "weights": [1.0, 1.0],
             "inputs": [tt.component("scalar", d), tt.component("gradient_magnitude", g)]}
    tree = {"type": "product", "weight": 1.5, "inputs": [inner, {"type": "field", "field": "curvature"}]}
    _, alpha = tt.evaluate(tree, fields)
    expect = 1.5 * 0.5 * np.clip(d.opacity(fields["scalar"]) + g.opacity(fields["gradient_magnitude"]), 0, 1)
    assert np.allclose(alpha, np.clip(expect, 0, 1))


def test_thresholded_eq_3_8_and_min_max(fields):
    below, above = ramp_tf((0, 1, 0), 0.2, 0.2), ramp_tf((1, 1, 1), 0.9, 0.9)
    tree = tt.thresholded("scalar", 0.45, tt.component("gradient_magnitude", below),
                          tt.component("scalar", above))
    color, alpha = tt.evaluate(tree, fields)
    low = fields["scalar"] < 0.45
    assert np.allclose(alpha[low], 0.2) and np.allclose(alpha[~low], 0.9)
    assert np.allclose(color[low], [0, 1, 0]) and np.allclose(color[~low], [1, 1, 1])
    tf = ramp_tf((1, 0, 0))
    a, b = tt.component("scalar", tf), tt.component("gradient_magnitude", ramp_tf((0, 0, 1)))
    cmin, amin = tt.evaluate({"type": "min", "inputs": [a, b]}, fields)
    _, amax = tt.evaluate({"type": "max", "inputs": [a, b]}, fields)
    sa, sb = tf.opacity(fields["scalar"]), tf.opacity(fields["gradient_magnitude"])
    assert np.allclose(amin, np.minimum(sa, sb)) and np.allclose(amax, np.maximum(sa, sb))
    assert np.allclose(cmin[0], [1, 0, 0]) and np.allclose(cmin[-1], [0, 0, 1])


def test_json_round_trip_and_preclassification(fields):
    tree = tt.thresholded("scalar", 0.5, tt.component("gradient_magnitude", ramp_tf((0, 1, 0))),
                          tt.component("scalar", ramp_tf((1, 0, 0))))
    back = tt.from_json(tt.to_json(tree))
    assert back == json.loads(json.dumps(tree))
    color, sigma = tt.preclassify(back, fields)
    _, alpha = tt.evaluate(tree, fields)
    assert color.shape == (3, 11) and np.allclose(1 - np.exp(-sigma), alpha, atol=1e-4)


@pytest.mark.parametrize("tree, message", [
    ({"type": "component", "field": "scalar",
      "tf": {"opacity_points": [[0, 1.5]], "color_stops": [[0, [0, 0, 0]]]}}, r"\[0, 1\]"),
    ({"type": "component", "field": "scalar",
      "tf": {"opacity_points": [[0, 0.1], [0, 0.2]], "color_stops": [[0, [0, 0, 0]]]}}, "share a value"),
    ({"type": "sum", "inputs": [{"type": "field", "field": "scalar"}], "weights": [float("nan")]}, "finite"),
    ({"type": "field", "field": "temperature"}, "unknown field"),
    ({"type": "sum", "inputs": []}, "non-empty"),
    ({"type": "blend"}, "unknown node type"),
])
def test_bad_trees_are_refused(tree, message, fields):
    with pytest.raises(ParameterError, match=message):
        tt.evaluate(tree, fields)


def test_cycles_and_missing_fields_are_refused(fields):
    node = {"type": "sum", "inputs": []}
    node["inputs"].append(node)
    with pytest.raises(ParameterError, match="cyclic"):
        tt.validate(node)
    with pytest.raises(ParameterError, match="not computed"):
        tt.evaluate({"type": "field", "field": "visibility"}, fields)


def test_lens_scales_the_context_inside_and_reveals_the_focus():
    """Fig. 3.16 on a line of voxels: distance 0..10 mm from the lens centre, context an
    opaque white surface everywhere, focus a red label in the middle."""
    dist = np.linspace(0.0, 10.0, 21, dtype=np.float32)
    label = ((dist > 2) & (dist < 8)).astype(np.float32)
    fields = {"distance": dist, "label:tumour": label, "scalar": np.ones_like(dist)}
    context = tt.component("scalar", ramp_tf((1, 1, 1), 0.9, 0.9))
    focus = tt.component("label:tumour", ramp_tf((1, 0, 0)))
    tree = tt.lens(context, focus, radius_mm=5.0, context_scale=0.1)
    color, alpha = tt.evaluate(tree, fields)
    inside, outside = dist < 5.0, dist >= 5.0
    assert np.allclose(alpha[outside], 0.9)                                 # context as it is
    assert np.allclose(alpha[inside], np.clip(0.09 + label[inside], 0, 1))  # scaled + focus
    tumour_in = inside & (label > 0)
    assert np.all(color[tumour_in, 0] > 0.9) and np.all(color[tumour_in, 1] < 0.1)  # red shows
    assert np.allclose(color[outside], 1.0)                                 # hidden outside
    live = tt.lens(context, focus, 5.0, empty="Lens")
    assert live["live"] == {"empty": "Lens", "kind": "point"} and tt.live_empties(live) == {"Lens"}
    assert "distance" not in tt.grid_fields(live)
    assert tt.from_json(tt.to_json(live)) == live
    for bad in ({"radius_mm": -1.0}, {"radius_mm": float("nan")}, {"radius_mm": 1.0, "context_scale": 2.0}):
        with pytest.raises(ParameterError, match="lens"):
            tt.lens(context, focus, **bad)
    with pytest.raises(ParameterError, match="'live' is for distance"):
        tt.validate({**tt.thresholded("scalar", 1.0, context, context), "live": {"empty": "Lens"}})


def test_root_list_editing_add_remove_move(fields):
    a = tt.component("scalar", ramp_tf((1, 0, 0)))
    b = tt.component("gradient_magnitude", ramp_tf((0, 1, 0)))
    c = tt.component("curvature", ramp_tf((0, 0, 1)))
    tree = tt.add_input(tt.add_input(a, b, "sum", 0.5), c, "sum", 0.25)
    assert tt.root_inputs(tree) == [a, b, c] and tree["weights"] == [1.0, 0.5, 0.25]
    moved = tt.move_input(tree, 2, -1)
    assert tt.root_inputs(moved) == [a, c, b] and moved["weights"] == [1.0, 0.25, 0.5]
    # the evaluation does not depend on the order of a sum
    assert np.allclose(tt.evaluate(moved, fields)[1], tt.evaluate(tree, fields)[1])
    assert tt.move_input(tree, 0, -5) == tree
    fewer = tt.remove_input(tree, 1)
    assert tt.root_inputs(fewer) == [a, c] and fewer["weights"] == [1.0, 0.25]
    assert tt.remove_input(fewer, 0) == c                       # one left: it becomes the root
    with pytest.raises(ParameterError, match="single component"):
        tt.remove_input(c, 0)
    with pytest.raises(ParameterError, match="no component 7"):
        tt.remove_input(tree, 7)
    maxed = tt.add_input(tree, a, "max")                        # a different operator wraps
    assert maxed["type"] == "max" and maxed["inputs"][0] == tree
    assert tt.describe(tree) == "sum of 3" and tt.describe(b) == "gradient magnitude"
    assert tree["weights"] == [1.0, 0.5, 0.25] and tt.root_inputs(tree) == [a, b, c]   # never edited in place


def test_each_live_empty_gets_its_own_distance_field_for_array_renderers():
    """with_live_fields: two cutters and a lens on one Empty as a point and as a plane give
    three numbered fields, the tree otherwise unchanged, evaluated like the live tree with
    those arrays standing for the Empties' distances."""
    ramp = {"opacity_points": [[-1, 0], [1, 1]], "color_stops": [[-1, [1, 1, 1]], [1, [1, 1, 1]]]}
    cut = lambda empty, kind: {"type": "component", "field": "distance", "tf": ramp,  # noqa: E731
                               "live": {"empty": empty, "kind": kind}}
    base = {"type": "component", "field": "scalar", "tf": ramp}
    tree = {"type": "product", "inputs": [base, cut("A", "plane"), cut("B", "point"), cut("A", "point"),
                                          cut("A", "plane")]}
    tt.validate(tree)
    out, specs = tt.with_live_fields(tree)
    tt.validate(out)
    assert specs == [{"empty": "A", "kind": "plane"}, {"empty": "B", "kind": "point"}, {"empty": "A", "kind": "point"}]
    assert [n["field"] for n in out["inputs"]] == ["scalar", "distance@0", "distance@1", "distance@2", "distance@0"]
    assert "live" not in json.dumps(out) and "live" in json.dumps(tree)          # the tree itself is untouched
    rng = np.random.default_rng(3)
    fields = {"scalar": rng.uniform(-1, 1, 50), **{f"distance@{i}": rng.uniform(-1, 1, 50) for i in range(3)}}
    _, alpha = tt.evaluate(out, fields)
    a = TransferFunction1D.from_dict(ramp).opacity
    expect = a(fields["scalar"]) * a(fields["distance@0"]) ** 2 * a(fields["distance@1"]) * a(fields["distance@2"])
    assert np.allclose(alpha, expect, atol=1e-6)
