"""Multidimensional transfer functions rendered by Cycles and EEVEE agree with the NumPy
evaluation of the same tree (emission-only model, orthographic camera)."""
import itertools
import json

import numpy as np
import pytest
from helpers.layout import draw_panel
from helpers.lens_render import measure as measure_lens
from mathutils import Vector

from volumina.core import transfer_tree as tt
from volumina.core import vdb
from volumina.core.derived import FieldOptions
from volumina.core.errors import VoluminaError
from volumina.core.io import write_npz
from volumina.core.transfer import TransferFunction1D, extinction
from volumina.core.vdb import read_grids
from volumina.core.volume import Volume
from volumina.panels.classify_panel import VOLUMINA_PT_classification
from volumina.services import previews, tree_editing
from volumina.services.classification import apply_tree, apply_tree_preclassified, mesh_in_study_space
from volumina.services.render import render_study
from volumina.services.study import Study
from volumina.services.study_object import create_study_object
from volumina.shaders.tree_material import build_tree_material

N = 64          # ramp length (x) and image size
DEPTH = 8       # slab thickness in voxels (mm) along the view

# Measured with bpy 5.2.3 here (2 cores, llvmpipe), mean / max absolute error per channel:
#   component: Cycles (64 samples) 0.018 / 0.127, EEVEE 0.009 / 0.030
#   thresholded tree: Cycles 0.022 / 0.198, EEVEE 0.015 / 0.072
# Cycles is noisy and reads systematically high where the opacity curve falls steeply
# (the ramp's far end); grid placement is not the cause (a linear ramp fits with a shift of
# 0.1 voxel). The bounds below are the measured errors with some room for noise.
TOLERANCE = {"CYCLES": (0.03, 0.25), "BLENDER_EEVEE": (0.02, 0.1)}
ENGINE_NAMES = {"CYCLES": "cycles", "BLENDER_EEVEE": "eevee"}   # scene.render.engine -> Volumina


def ramp_study(bpy):
    x = np.arange(N) / (N - 1)
    data = np.broadcast_to(x, (DEPTH, N, N)).astype(np.float32).copy()   # z, y, x
    vol = Volume(data=data, spacing=(1.0, 1.0, 1.0))
    return create_study_object(bpy.context, vol, "ct-bone"), x


def render_ortho(bpy, obj, engine, path):
    """Render through an orthographic camera looking down -z; every scene setting it
    changes is put back afterwards, so later tests see the scene as it was."""
    sc = bpy.context.scene
    cam = bpy.data.objects.new("Ortho", bpy.data.cameras.new("Ortho"))
    sc.collection.objects.link(cam)
    cam.data.type = "ORTHO"
    cam.data.ortho_scale = N * 0.001
    cam.data.clip_start, cam.data.clip_end = 0.001, 1.0
    cam.location = ((N - 1) / 2 * 0.001, (N - 1) / 2 * 0.001, 0.05)   # looking down -z
    cam.rotation_euler = (0, 0, 0)
    if sc.world is None:
        sc.world = bpy.data.worlds.new("World")
    settings = [(sc, "camera", cam), (sc.render, "engine", engine), (sc.render, "resolution_x", N),
                (sc.render, "resolution_y", N), (sc.render, "resolution_percentage", 100),
                (sc.render, "film_transparent", False), (sc.render.image_settings, "file_format", "OPEN_EXR"),
                (sc.view_settings, "view_transform", "Standard"),
                (sc.world.node_tree.nodes["Background"].inputs["Strength"], "default_value", 0.0),
                (sc.cycles, "samples", 64), (sc.cycles, "use_denoising", False),
                # every Cycles volume setting fixed, so earlier renders cannot change this one
                (sc.cycles, "volume_biased", True), (sc.cycles, "volume_step_rate", 1.0),
                (sc.cycles, "volume_bounces", 0), (sc.cycles, "volume_max_steps", 1024),
                (sc.eevee, "taa_render_samples", 16), (sc.eevee, "use_volume_custom_range", True),
                (sc.eevee, "volumetric_start", 0.04), (sc.eevee, "volumetric_end", 0.06),
                (sc.eevee, "volumetric_tile_size", "1"), (sc.eevee, "volumetric_samples", 64),
                (sc.render, "filepath", str(path))]
    saved = [(owner, attr, getattr(owner, attr)) for owner, attr, _ in settings]
    try:
        for owner, attr, value in settings:
            setattr(owner, attr, value)
        bpy.ops.render.render(write_still=True)
    finally:
        for owner, attr, value in reversed(saved):
            setattr(owner, attr, value)
        bpy.data.objects.remove(cam)
    img = bpy.data.images.load(str(path))
    px = np.array(img.pixels[:], np.float32).reshape(N, N, 4)[::-1]   # row 0 = top = +y
    bpy.data.images.remove(img)
    return px[..., :3]


def compare(px, expect, engine):
    inner = (slice(4, -4), slice(3, -3))        # away from the slab's blurred edges
    err = np.abs(px[inner] - expect[inner])
    mean_tol, max_tol = TOLERANCE[engine]
    assert err.mean() < mean_tol and err.max() < max_tol, (engine, err.mean(), err.max())


@pytest.mark.parametrize("engine", ["CYCLES", "BLENDER_EEVEE"])
def test_component_render_matches_numpy_lookup(scene, bl, tmp_path, engine):
    obj, x = ramp_study(bl)
    tf = TransferFunction1D([(0, 0.0), (0.5, 0.8), (1, 0.2)], [(0, (1, 0, 0)), (1, (0, 0, 1))])
    tree = tt.component("scalar", tf)
    obj.data.materials[0] = build_tree_material("Ramp", tree, {"scalar": (0.0, 1.0)},
                                                density_per_mm=1.0 / DEPTH, model="emission")
    color, alpha = tt.evaluate(tree, {"scalar": x})
    expect = np.broadcast_to(color * alpha[:, None], (N, N, 3))
    compare(render_ortho(bl, obj, engine, tmp_path / "ramp.exr"), expect, engine)


@pytest.mark.parametrize("engine", ["CYCLES", "BLENDER_EEVEE"])
def test_thresholded_tree_over_two_ramps_matches_numpy(scene, bl, tmp_path, engine):
    """Eq. 3.8 with a scalar ramp along x and a distance ramp along y."""
    obj, x = ramp_study(bl)
    below = TransferFunction1D([(0, 0.1), (N - 1, 0.9)], [(0, (0, 1, 0)), (N - 1, (0, 1, 1))])
    above = TransferFunction1D([(0.5, 0.6), (1, 0.3)], [(0.5, (1, 1, 0)), (1, (1, 0, 0))])
    tree = tt.thresholded("scalar", 0.5, tt.component("distance", below), tt.component("scalar", above))
    opts = FieldOptions(distance_kind="plane", distance_point=(0, 0, 0), distance_normal=(0, 1, 0))
    apply_tree(bl.context, Study(obj), tree, "emission", opts, opacity_scale=1.0 / DEPTH)
    assert "distance" in json.loads(obj["volumina_fields"])
    yy, xx = np.meshgrid(np.arange(N)[::-1], x, indexing="ij")   # image rows: +y at the top
    color, alpha = tt.evaluate(tree, {"scalar": xx, "distance": yy.astype(float)})
    expect = color * alpha[..., None]
    px = render_ortho(bl, obj, engine, tmp_path / "tree.exr")
    near_threshold = np.abs(xx - 0.5) < 2.0 / (N - 1)   # a voxel's interpolation either side
    px[near_threshold], expect = px.copy()[near_threshold], expect.copy()
    expect[near_threshold] = px[near_threshold]
    compare(px, expect, engine)


def _ramp_component(field, points, c0, c1):
    return tt.component(field, TransferFunction1D(points, [(points[0][0], c0), (points[-1][0], c1)]))


RAMP_A = _ramp_component("scalar", [(0, 0.1), (1, 0.9)], (1, 0, 0), (1, 1, 0))
RAMP_B = _ramp_component("distance", [(0, 0.8), (N - 1, 0.1)], (0, 0, 1), (0, 1, 1))
RAMP_C = _ramp_component("scalar", [(0, 0.5), (0.5, 0.1), (1, 0.6)], (0, 1, 0), (0.5, 1, 0.5))
# Measured with bpy 5.2.3 here (mean / max absolute error): EEVEE 0.012-0.017 / 0.06-0.10,
# Cycles (ray marching, 64 samples, no denoising) 0.03 / 0.2 on the threshold tree. Any wrong
# numbering of the weights that changes the image is at least 0.086 off in the mean. (Cycles'
# ray marching renders the emission-only distance ramp alone 0.07-0.09 too bright in blue,
# whatever the tree around it, while null scattering and EEVEE match: an engine matter, not
# the tree's numbering, so Cycles is checked on the tree where that ramp is weighted down.)
NESTED_TOLERANCE = {"CYCLES": (0.065, 0.45), "BLENDER_EEVEE": (0.025, 0.15)}
NESTED_RAMP_TREES = {
    "sum-in-product": {"type": "product", "weight": 3.0, "inputs": [
        {"type": "sum", "weights": [0.2, 1.0], "inputs": [RAMP_A, RAMP_B]}, RAMP_C]},
    "threshold-in-sum": {"type": "sum", "weights": [1.8, 0.3], "inputs": [
        {"type": "threshold", "field": "distance", "threshold": 30.0, "below": RAMP_A, "above": RAMP_C}, RAMP_B]},
    "product-in-sum": {"type": "sum", "weights": [0.7, 1.6], "inputs": [
        RAMP_A, {"type": "product", "weight": 2.5, "inputs": [RAMP_B, RAMP_C]}]},
}


@pytest.mark.parametrize("engine, name", [("BLENDER_EEVEE", n) for n in NESTED_RAMP_TREES]
                         + [("CYCLES", "threshold-in-sum")])
def test_nested_weighted_trees_in_the_material_match_numpy(scene, bl, tmp_path, engine, name):
    """Weights and thresholds of nested operators reach the node tree in core's numbering:
    a scalar ramp along x and a distance ramp along y, the emission model, against
    transfer_tree.evaluate of the same tree."""
    obj, x = ramp_study(bl)
    tree = NESTED_RAMP_TREES[name]
    opts = FieldOptions(distance_kind="plane", distance_point=(0, 0, 0), distance_normal=(0, 1, 0))
    apply_tree(bl.context, Study(obj), tree, "emission", opts, opacity_scale=1.0 / DEPTH)
    labels = [t.label for t in tt.tunables(tree) if t.kind in ("weight", "threshold")]
    assert list(obj.data.materials[0]["volumina_tunables"]) == labels
    yy, xx = np.meshgrid(np.arange(N)[::-1], x, indexing="ij")   # image rows: +y at the top
    color, alpha = tt.evaluate(tree, {"scalar": xx, "distance": yy.astype(float)})
    expect = color * alpha[..., None]
    px = render_ortho(bl, obj, engine, tmp_path / f"{name}.exr")
    edge = np.abs(yy - 30.0) < 2.0 if "threshold" in name else np.zeros_like(yy, bool)
    px[edge] = expect[edge]                               # a voxel's interpolation either side of the cut
    inner = (slice(4, -4), slice(3, -3))
    err = np.abs(px[inner] - expect[inner])
    mean_tol, max_tol = NESTED_TOLERANCE[engine]
    assert err.mean() < mean_tol and err.max() < max_tol, (engine, err.mean(), err.max())
    # and no other numbering of the weights fits: each permutation that changes the image
    # is further from the render than the tree's own (a slot mix-up is what this guards)
    w = [t.value for t in tt.tunables(tree, "weight")]
    for perm in itertools.permutations(range(len(w))):
        c2, a2 = tt.evaluate(tt.with_tunables(tree, "weight", [w[i] for i in perm]),
                             {"scalar": xx, "distance": yy.astype(float)})
        other = (c2 * a2[..., None])[inner]
        if np.abs(other - expect[inner]).mean() > 0.02:
            assert np.abs(px[inner] - other).mean() > 1.5 * err.mean(), perm



SKIN, BONE = (1.0, 0.55, 0.4), (0.95, 0.93, 0.85)


def one_d(points, color):
    return {"opacity_points": points, "color_stops": [[-3000, list(color)], [4000, list(color)]]}


def test_thresholded_function_shows_skin_and_skull_where_scalar_cannot(scene, bl, tmp_path):
    """Fig. 3.11 on the sample CT head (the phantom when it is not installed)."""
    bpy = bl
    assert bpy.ops.volumina.load_sample(sample="ct-head", phantom_size=96, max_voxels=96 ** 3) == {"FINISHED"}
    obj = bpy.context.view_layer.objects.active
    bone = tt.component("scalar", TransferFunction1D.from_dict(one_d(
        [[-3000, 0], [250, 0], [600, 0.8], [4000, 0.8]], BONE)))
    scalar_skin = {"type": "max", "inputs": [bone, tt.component("scalar", TransferFunction1D.from_dict(
        one_d([[-3000, 0], [-400, 0], [-200, 0.06], [150, 0.06], [250, 0], [4000, 0]], SKIN)))]}
    skin_surface = tt.component("gradient_magnitude", TransferFunction1D.from_dict(
        one_d([[0, 0], [150, 0], [400, 0.06], [5000, 0.06]], SKIN)))
    thresholded = tt.thresholded("scalar", 250, skin_surface, bone)
    bpy.context.scene.volumina_render.transparent = True

    def render(tree, name):
        apply_tree(bpy.context, Study(obj), tree, opacity_scale=1.0)
        path = tmp_path / f"{name}.png"
        render_study(bpy.context, str(path), "cycles", 64, 16, "preview")
        img = bpy.data.images.load(str(path))
        px = np.array(img.pixels[:], np.float32).reshape(64, 64, 4)
        bpy.data.images.remove(img)
        return px

    only_bone, scalar, thresh = render(bone, "bone"), render(scalar_skin, "scalar"), render(thresholded, "th")
    skull = only_bone[..., 3] > 0.9
    assert skull.sum() > 100
    bone_rgb = only_bone[skull][:, :3].mean(axis=0)
    # Skull region: the scalar function's skin hides the bone color; the thresholded one does not.
    scalar_dev = np.abs(scalar[skull][:, :3] - bone_rgb).mean()
    thresh_dev = np.abs(thresh[skull][:, :3] - bone_rgb).mean()
    # measured (Cycles ray marching, 16 samples): 0.49 of the scalar function's deviation when
    # run alone, 0.53 after other renders in the same session (an unexplained session
    # dependence of Cycles in the bpy module)
    assert thresh_dev < 0.6 * scalar_dev, (thresh_dev, scalar_dev)
    # Both show skin around the skull: alpha outside the bone silhouette but inside the head.
    ring = (scalar[..., 3] > 0.3) & (only_bone[..., 3] < 0.05)
    assert ring.sum() > 20 and thresh[ring][:, 3].mean() > 0.1


def test_empty_drives_a_live_cut_and_its_deletion_is_reported(scene, bl, tmp_path):
    """Fig. 3.8: moving an Empty moves the cut with no recompute; deleting it is an error."""
    bpy = bl
    assert bpy.ops.volumina.load_sample(sample="phantom", phantom_size=40) == {"FINISHED"}
    obj = bpy.context.view_layer.objects.active
    empty = bpy.data.objects.new("Cut", None)
    bpy.context.scene.collection.objects.link(empty)
    # the Empty's local XY plane is the cut; its +Z side (world up) is kept
    bone = tt.component("scalar", TransferFunction1D.from_dict(
        one_d([[-3000, 0], [200, 0], [600, 1], [4000, 1]], BONE)))
    keep = {"type": "component", "field": "distance", "live": {"empty": "Cut", "kind": "plane"},
            "tf": one_d([[-1, 0], [1, 1]], (1, 1, 1))}        # keep what lies on the +Z side
    apply_tree(bpy.context, Study(obj), {"type": "product", "inputs": [bone, keep]}, opacity_scale=1.0)
    assert "distance" not in json.loads(obj.get("volumina_fields", "{}"))   # nothing baked
    bpy.context.scene.volumina_render.transparent = True
    solids = []
    for z in (-0.2, 0.0, 0.2):                            # metres: below, at, above the head
        empty.location = (0.0, 0.0, z)
        path = tmp_path / f"cut{z}.png"
        render_study(bpy.context, str(path), "cycles", 48, 4, "preview")
        img = bpy.data.images.load(str(path))
        solids.append(np.array(img.pixels[:]).reshape(48, 48, 4)[..., 3] > 0.5)   # rows: bottom up
        bpy.data.images.remove(img)
    rows = np.nonzero(solids[0].any(axis=1))[0]           # the whole head's rows
    third = (rows.max() - rows.min() + 1) // 3
    low, high = slice(rows.min(), rows.min() + third), slice(rows.max() + 1 - third, rows.max() + 1)
    (full, full_low, full_high), (_, cut_low, cut_high), (gone, _, _) = [
        (s.mean(), s[low].mean(), s[high].mean()) for s in solids]
    assert full > 0.15 and gone < 0.01
    # Cut at z = 0: the lower part of the image empties, the upper part stays.
    assert full_low > 0.05 and cut_low < 0.2 * full_low and cut_high > 0.8 * full_high
    bpy.data.objects.remove(empty)
    with pytest.raises(VoluminaError, match="'Cut' that drives a distance cut or lens no longer exists"):
        render_study(bpy.context, str(tmp_path / "gone.png"), "cycles", 48, 4, "preview")


def test_thresholds_and_weights_are_live_animatable_and_saved(scene, bl, tmp_path):
    bpy = bl
    assert bpy.ops.volumina.load_sample(sample="phantom", phantom_size=24) == {"FINISHED"}
    obj = bpy.context.view_layer.objects.active
    soft = tt.component("scalar", TransferFunction1D.from_dict(one_d([[-3000, 0], [0, 0.1], [4000, 0.1]], SKIN)))
    bone = tt.component("scalar", TransferFunction1D.from_dict(one_d([[-3000, 0], [600, 1], [4000, 1]], BONE)))
    tree = {"type": "sum", "weights": [0.5, 1.0], "inputs": [tt.thresholded("scalar", 250, soft, bone), soft]}
    apply_tree(bpy.context, Study(obj), tree)
    mat = obj.data.materials[0]
    names = list(mat["volumina_tunables"])
    assert names == ["Weight 1", "Weight 2", "Threshold 1"]      # core's canonical order
    threshold = mat.node_tree.nodes["Threshold 1"].inputs[1]
    assert threshold.default_value == 250
    assert threshold.keyframe_insert("default_value", frame=1)       # animatable
    threshold.default_value = 400.0
    mat.node_tree.nodes["Weight 1"].inputs[1].default_value = 0.25
    out = tmp_path / "tf.json"
    assert bpy.ops.volumina.save_transfer_tree(filepath=str(out)) == {"FINISHED"}
    saved = json.loads(out.read_text())
    assert saved["inputs"][0]["threshold"] == 400.0 and saved["weights"] == [0.25, 1.0]
    assert bpy.ops.volumina.load_transfer_tree(filepath=str(out)) == {"FINISHED"}
    assert obj.data.materials[0].node_tree.nodes["Threshold 1"].inputs[1].default_value == 400.0


def test_bad_transfer_function_file_leaves_the_material(scene, bl, tmp_path):
    bpy = bl
    assert bpy.ops.volumina.load_sample(sample="phantom", phantom_size=24) == {"FINISHED"}
    obj = bpy.context.view_layer.objects.active
    before = obj.data.materials[0].name
    n_materials = len(bpy.data.materials)
    bad = tmp_path / "bad.json"
    for text, message in [("{", "invalid"), ('{"type": "field", "field": "temperature"}', "unknown field"),
                          ('{"type": "sum", "inputs": []}', "non-empty")]:
        bad.write_text(text)
        with pytest.raises(RuntimeError, match=message):
            bpy.ops.volumina.load_transfer_tree(filepath=str(bad))
        assert obj.data.materials[0].name == before and len(bpy.data.materials) == n_materials


def test_preclassification_bakes_color_and_extinction_grids(scene, bl, tmp_path):
    bpy = bl
    assert bpy.ops.volumina.load_sample(sample="phantom", phantom_size=32) == {"FINISHED"}
    obj = bpy.context.view_layer.objects.active
    bone_tf = TransferFunction1D.from_dict(one_d([[-3000, 0], [250, 0], [600, 0.8], [4000, 0.8]], BONE))
    tree = tt.thresholded("scalar", 250, tt.component("gradient_magnitude", TransferFunction1D.from_dict(
        one_d([[0, 0], [20, 0], [60, 0.3], [5000, 0.3]], SKIN))), tt.component("scalar", bone_tf))
    volume = Study(obj).volume()
    apply_tree_preclassified(bpy.context, Study(obj), tree)
    grids = vdb.read_grids(bpy.path.abspath(obj.data.filepath))["grids"]
    assert {"pre_color", "pre_sigma"} <= set(grids) and grids["pre_color"]["array"].shape[0] == 3
    # a bone voxel: color and extinction are the bone component's
    z, y, x = np.argwhere(volume.data > 1000)[0]
    z0, y0, x0 = grids["pre_sigma"]["origin_index"]
    sigma = grids["pre_sigma"]["array"][z - z0, y - y0, x - x0]
    assert sigma == pytest.approx(float(extinction(bone_tf.opacity(float(volume.data[z, y, x])))), rel=1e-4)
    bpy.context.scene.volumina_render.transparent = True
    alphas = []
    for name in ("pre", "post"):
        if name == "post":
            apply_tree(bpy.context, Study(obj), tree)
        path = tmp_path / f"{name}.png"
        render_study(bpy.context, str(path), "cycles", 48, 4, "preview")
        img = bpy.data.images.load(str(path))
        alphas.append(np.array(img.pixels[:]).reshape(48, 48, 4)[..., 3])
        bpy.data.images.remove(img)
    assert alphas[0].mean() > 0.1
    assert abs(alphas[0].mean() - alphas[1].mean()) < 0.2 * alphas[1].mean()


def test_panel_controls_switch_between_tree_and_preset(scene, bl):
    bpy = bl
    assert bpy.ops.volumina.load_sample(sample="phantom", phantom_size=24) == {"FINISHED"}
    obj = bpy.context.view_layer.objects.active
    bone = tt.component("scalar", TransferFunction1D.from_dict(one_d([[-3000, 0], [600, 1], [4000, 1]], BONE)))
    apply_tree(bpy.context, Study(obj), tt.thresholded("scalar", 300, bone, bone))
    mat = obj.data.materials[0]
    mat.node_tree.nodes["Threshold 1"].inputs[1].default_value = 123.0
    n_nodes = len(mat.node_tree.nodes)
    obj.volumina.opacity_scale = 0.5            # one socket: nothing is rebuilt
    assert obj.data.materials[0] == mat and len(mat.node_tree.nodes) == n_nodes
    assert mat.node_tree.nodes["Density scale"].inputs[1].default_value == 0.5
    assert mat.node_tree.nodes["Threshold 1"].inputs[1].default_value == 123.0
    obj.volumina.preset = "ct-skin-bone"        # back to a 1D preset
    mat = obj.data.materials[0]
    assert "Transfer function" in mat.node_tree.nodes and "volumina_tree" not in obj


@pytest.mark.parametrize("engine", ["CYCLES", "BLENDER_EEVEE"])
def test_segmentation_labels_get_their_own_transfer_function(scene, bl, tmp_path, engine):
    """3.1.8: a label volume is a grid; a component on it classifies just that structure.
    (Cycles needs ray marching for this, see shaders/render_presets.py: with its default
    null scattering it showed 0.1 % of the pixels against EEVEE's 9 %.)"""
    bpy = bl
    data = (100.0 + np.random.default_rng(3).random((32, 32, 32))).astype(np.float32)
    label = np.zeros(data.shape, np.uint8)
    label[8:24, 8:24, 4:14] = 1                     # a block on the -x side
    path = tmp_path / "seg.npz"
    write_npz(Volume(data=data, spacing=(4.0, 4.0, 4.0), labels={"tumour": label}), str(path))
    assert bpy.ops.volumina.import_volume(filepath=str(path)) == {"FINISHED"}
    obj = bpy.context.view_layer.objects.active
    grids = read_grids(bpy.path.abspath(obj.data.filepath))
    assert "label_1" in grids["grids"] and grids["metadata"]["volumina_label_1"] == "tumour"
    lg = grids["grids"]["label_1"]
    assert lg["origin_index"] == (8, 8, 4) and lg["array"].shape == (16, 16, 10) and lg["array"].min() == 1
    red = [(0, (1, 0, 0)), (1, (1, 0, 0))]
    tree = tt.component("label:tumour", TransferFunction1D([(0, 0), (0.5, 0), (1, 1)], red))
    apply_tree(bpy.context, Study(obj), tree)
    bpy.context.scene.volumina_render.transparent = True
    out = tmp_path / "seg.png"
    render_study(bpy.context, str(out), ENGINE_NAMES[engine], 48, 4, "preview")
    img = bpy.data.images.load(str(out))
    px = np.array(img.pixels[:]).reshape(48, 48, 4)
    bpy.data.images.remove(img)
    solid = px[..., 3] > 0.5
    assert 0.02 < solid.mean() < 0.5                       # only the labelled block shows
    assert px[solid][:, 0].mean() > 2 * px[solid][:, 1:3].mean()   # in the label's red
    with pytest.raises(VoluminaError, match="no label:liver .*its labels: tumour"):
        apply_tree(bpy.context, Study(obj), tt.component("label:liver", TransferFunction1D([(0, 0)], [(0, (1, 1, 1))])))


@pytest.mark.parametrize("engine, scale", [("cycles", 0.001), ("eevee", 0.001), ("volumina-gpu", 0.001),
                                           ("cycles", 0.01), ("volumina-gpu", 0.01), ("volumina-ref", 0.01)])
def test_lens_driven_by_an_empty_reveals_the_inside(scene, bl, tmp_path, engine, scale):
    """Fig. 3.16 (tests/helpers/lens_render.py: what is rendered and measured), in every
    engine, with the study object at its import scale and scaled x10: the lens's radius
    stays in the study's millimetres everywhere (the Empty's transform and the study's
    current transform are what count)."""
    check_lens(measure_lens(bl, engine, str(tmp_path), study_scale=scale))


def check_lens(m):
    assert m["alpha_out"] > 0.5 and m["red_out"] < 0.05             # the white shell hides the core
    assert m["red_in"] > 0.15 and m["red_in"] > m["red_out"] + 0.15  # through the lens: red core
    assert m["deleted_error"] and "'Lens' that drives a distance cut or lens" in m["deleted_error"]
    assert m["baked"] is False                                      # the lens is live: nothing baked


def test_distance_to_a_mesh_object_in_the_scene(scene, bl):
    """The compute-fields operator measures to a mesh object as placed in the scene (its
    modifiers and transform applied), in the study's millimetres."""
    bpy = bl
    obj = create_study_object(bpy.context, Volume(data=np.zeros((40, 40, 40), np.float32) + 1.0,
                                                  spacing=(1.0, 1.0, 1.0)), "ct-bone")
    bpy.context.view_layer.update()
    bpy.ops.mesh.primitive_ico_sphere_add(subdivisions=3, radius=0.5)
    ball = bpy.context.active_object
    ball.scale = (0.02, 0.02, 0.02)                                 # radius 10 mm
    ball.location = obj.matrix_world @ Vector((20.0, 21.0, 19.0))
    bpy.context.view_layer.update()
    verts, faces = mesh_in_study_space(bpy.context, Study(obj), ball)
    centre = verts.mean(axis=0)
    assert np.allclose(centre, (20.0, 21.0, 19.0), atol=1e-3)
    assert np.linalg.norm(verts - centre, axis=1).max() == pytest.approx(10.0, rel=1e-4)
    bpy.context.view_layer.objects.active = obj
    assert bpy.ops.volumina.compute_fields(fields={"distance"}, distance_kind="mesh",
                                           mesh_object=ball.name) == {"FINISHED"}
    lo, hi = json.loads(obj["volumina_fields"])["distance"]
    assert lo == pytest.approx(-10.0, abs=0.3)                      # the centre, 10 mm inside
    corners = np.array([(a, b, c) for a in (0, 39) for b in (0, 39) for c in (0, 39)], float)
    corner = np.linalg.norm(corners - [20.0, 21.0, 19.0], axis=1).max() - 10.0   # farthest voxel
    assert hi == pytest.approx(corner, abs=0.3)
    with pytest.raises(RuntimeError, match="needs a mesh object"):
        bpy.ops.volumina.compute_fields(fields={"distance"}, distance_kind="mesh", mesh_object="nothing")


def test_normal_vectors_attach_as_a_vector_grid(scene, bl):
    bpy = bl
    assert bpy.ops.volumina.load_sample(sample="phantom", phantom_size=24) == {"FINISHED"}
    obj = bpy.context.view_layer.objects.active
    assert bpy.ops.volumina.compute_fields(fields={"normal", "gradient_magnitude"}) == {"FINISHED"}
    grids = read_grids(bpy.path.abspath(obj.data.filepath))["grids"]
    n = grids["normal"]["array"]
    assert n.shape[0] == 3
    length = np.linalg.norm(n, axis=0)
    assert np.allclose(length[length > 0], 1.0, atol=1e-5) and (length > 0).mean() > 0.5
    assert {g.name for g in obj.data.grids} >= {"normal", "gradient_magnitude", "value"}


def test_panel_component_list_adds_reorders_and_removes(scene, bl):
    """The panel's list edits the root of the tree; fields are computed when a component
    needs one; weights set on the sockets survive the edits; bad edits change nothing."""
    bpy = bl
    assert bpy.ops.volumina.load_sample(sample="phantom", phantom_size=24) == {"FINISHED"}
    obj = bpy.context.view_layer.objects.active
    assert "volumina_tree" not in obj
    assert bpy.ops.volumina.add_component(field="gradient_magnitude", join="sum", weight=0.5) == {"FINISHED"}
    tree = json.loads(obj["volumina_tree"])
    assert [n["field"] for n in tt.root_inputs(tree)] == ["scalar", "gradient_magnitude"]
    assert tree["weights"] == [1.0, 0.5] and "gradient_magnitude" in json.loads(obj["volumina_fields"])
    obj.data.materials[0].node_tree.nodes["Weight 2"].inputs[1].default_value = 0.75   # the panel's slider
    assert bpy.ops.volumina.add_component(field="scalar", join="sum", use_preset=False, opacity=0.3) == {"FINISHED"}
    tree = json.loads(obj["volumina_tree"])
    assert tree["weights"] == [1.0, 0.75, 1.0]
    assert bpy.ops.volumina.move_component(index=2, offset=-2) == {"FINISHED"}
    tree = json.loads(obj["volumina_tree"])
    assert [n["field"] for n in tt.root_inputs(tree)] == ["scalar", "scalar", "gradient_magnitude"]
    assert tree["weights"] == [1.0, 1.0, 0.75]
    assert bpy.ops.volumina.remove_component(index=2) == {"FINISHED"}
    assert len(tt.root_inputs(json.loads(obj["volumina_tree"]))) == 2
    before = obj["volumina_tree"]
    with pytest.raises(RuntimeError, match="no component 5"):
        bpy.ops.volumina.remove_component(index=5)
    assert obj["volumina_tree"] == before
    # the panel lists both components, each with its up / down / remove buttons
    layout = draw_panel(VOLUMINA_PT_classification, bpy.context)
    assert "1. scalar" in layout.labels and "2. scalar" in layout.labels
    removes = [props for op, props in layout.ops if op == "volumina.remove_component"]
    assert [p.index for p in removes] == [0, 1]


def test_component_editor_edits_points_and_colors_over_a_histogram(scene, bl):
    """Edit a component with native widgets: its points as a list, its colors as a Color
    Ramp, over the histogram of its field; Apply writes them into the tree."""
    bpy = bl
    assert bpy.ops.volumina.load_sample(sample="phantom", phantom_size=24) == {"FINISHED"}
    obj = bpy.context.view_layer.objects.active
    assert bpy.ops.volumina.add_component(field="gradient_magnitude", join="sum", weight=0.5) == {"FINISHED"}
    assert bpy.ops.volumina.edit_component(index=1) == {"FINISHED"}
    e = bpy.context.scene.volumina_component_edit
    tree = json.loads(obj["volumina_tree"])
    tf = tree["inputs"][1]["tf"]
    assert [(p.value, p.opacity) for p in e.points] == [tuple(p) for p in tf["opacity_points"]]
    e.points[1].opacity = 0.25
    assert bpy.ops.volumina.component_point(action="ADD") == {"FINISHED"}
    ramp = tree_editing.ramp_node().color_ramp
    ramp.elements[0].color = (0.0, 1.0, 0.0, 1.0)
    assert bpy.ops.volumina.apply_component() == {"FINISHED"}
    new_tf = json.loads(obj["volumina_tree"])["inputs"][1]["tf"]
    pts = new_tf["opacity_points"]
    assert len(pts) == 3 and pts[2][1] == pytest.approx(0.25)          # the edited opacity
    assert pts[1][0] == pytest.approx(0.5 * (pts[0][0] + pts[2][0]))   # the added point: halfway
    assert new_tf["color_stops"][0][1] == pytest.approx([0.0, 1.0, 0.0])
    assert json.loads(obj["volumina_tree"])["weights"] == [1.0, 0.5]      # the weights stay
    # the panel draws the editor with the histogram of the component's field
    layout = draw_panel(VOLUMINA_PT_classification, bpy.context)
    assert {"icon", "ramp", "list"} <= set(layout.templates)
    hist = previews.pixels(tree_editing.HISTOGRAM_PREVIEW)
    assert hist.shape == (48, 256, 4)
    assert (hist[..., 2] > 0.7).sum() > 200                    # bars were drawn
    # a broken edit (two points at one value) is refused and the tree stays
    before = obj["volumina_tree"]
    e.points[0].value = e.points[1].value
    with pytest.raises(RuntimeError, match="share a value"):
        bpy.ops.volumina.apply_component()
    assert obj["volumina_tree"] == before


def test_the_panel_bakes_the_loaded_tree(scene, bl, tmp_path):
    """The Classification panel's Bake (and Load's Pre-classify) give the grids the command
    line's --pre-classify gives; with no tree loaded, Bake says what to do."""
    bpy = bl
    assert bpy.ops.volumina.load_sample(sample="phantom", phantom_size=32) == {"FINISHED"}
    obj = bpy.context.view_layer.objects.active
    with pytest.raises(RuntimeError, match="no transfer function tree"):
        bpy.ops.volumina.preclassify()
    tree = tt.component("scalar", TransferFunction1D.from_dict(one_d([[-3000, 0], [250, 0], [600, 0.8],
                                                                       [4000, 0.8]], BONE)))
    path = tmp_path / "bone.json"
    path.write_text(json.dumps(tree))
    assert bpy.ops.volumina.load_transfer_tree(filepath=str(path)) == {"FINISHED"}
    assert bpy.ops.volumina.preclassify() == {"FINISHED"}
    grids = vdb.read_grids(bpy.path.abspath(obj.data.filepath))["grids"]
    assert {"pre_color", "pre_sigma"} <= set(grids)
    assert bpy.ops.volumina.load_transfer_tree(filepath=str(path), pre_classify=True) == {"FINISHED"}
    layout = draw_panel(VOLUMINA_PT_classification, bpy.context)
    assert "volumina.preclassify" in [op for op, _ in layout.ops]
