"""Assessment inside Blender: the Analyze operator on the GPU, the panel's rescaled slider
driving the real property, the command line, and bad input leaving values unchanged."""
import json

import numpy as np
import pytest
from helpers.cli import run_cli
from helpers.layout import draw_panel

from volumina.core import raycast
from volumina.core import transfer_tree as tt
from volumina.core.assess import sweep
from volumina.core.transfer import TransferFunction1D, preset
from volumina.panels.assess_panel import VOLUMINA_PT_assess
from volumina.services import assessment, previews
from volumina.services.classification import apply_tree
from volumina.services.study import Study
from volumina.services.volumina_engines import caster_setup


def load(bpy):
    assert bpy.ops.volumina.load_sample(sample="phantom", phantom_size=40, preset="ct-bone") == {"FINISHED"}
    return bpy.context.view_layer.objects.active


def test_analyze_then_drag_the_rescaled_slider(scene, bl):
    obj = load(bl)
    settings = bl.context.scene.volumina_render
    before = settings.step_voxels
    assert bl.ops.volumina.analyze_parameter(param="step_size", samples=24, size=32, batch=6) == {"FINISHED"}
    assert settings.step_voxels == before                       # analysing changes nothing
    stored = assessment.slider_result(bl.context.scene)
    res = stored.analysis
    assert stored.param == "step_size" and len(res.values) == 24 and len(res.profile) == 23
    assert np.all(res.profile >= 0) and res.profile.max() > 0
    s = bl.context.scene.volumina_assess
    s.scaling = "AUTOMATIC"
    s.position = 0.25
    assert settings.step_voxels == pytest.approx(float(res.rescaled.value(0.25)))
    s.scaling, s.clamp_low, s.clamp_high = "CLAMPED", 1.0, 2.0
    s.position = 0.0
    assert settings.step_voxels == pytest.approx(1.0)
    s.position = 1.0
    assert settings.step_voxels == pytest.approx(2.0)
    settings.step_voxels = before
    # the opacity scale lives on the study: the slider drives that property
    assert bl.ops.volumina.analyze_parameter(param="opacity_scale", samples=8, size=32, batch=4) == {"FINISHED"}
    s.scaling = "LINEAR"
    s.position = 0.5
    assert obj.volumina.opacity_scale == pytest.approx(0.5 * (0.05 + 4.0))
    obj.volumina.opacity_scale = 1.0
    layout = draw_panel(VOLUMINA_PT_assess, bl.context)
    assert "volumina.analyze_parameter" in [op for op, _ in layout.ops]
    assert "position" in [name for name, _ in layout.props] and "icon" in layout.templates
    # the graph picture went into a preview when the result changed (not while drawing)
    px = previews.pixels(assessment.SLIDER_PREVIEW)
    assert px.shape == (48, 256, 4) and (px[..., 0] > 0.9).sum() > 100     # the band is drawn


def test_bad_input_is_reported_and_nothing_changes(scene, bl):
    obj = load(bl)
    before = json.dumps(obj.volumina.preset)
    with pytest.raises(RuntimeError, match="no control point 9"):
        bl.ops.volumina.analyze_parameter(param="tf_x", point=9, samples=8)
    with pytest.raises(RuntimeError, match="trees"):
        bl.ops.volumina.analyze_parameter(param="threshold", samples=8)
    assert json.dumps(obj.volumina.preset) == before
    bl.data.objects.remove(obj)
    with pytest.raises(RuntimeError, match="no Volumina study"):
        bl.ops.volumina.analyze_parameter(param="step_size", samples=8)


def test_cli_assess_and_stability(tmp_path):
    ok = run_cli("assess", "--sample", "phantom", "--phantom-size", "32", "--param", "opacity_scale",
                 "--samples", "12", "--size", "32", "--batch", "4", "--out", str(tmp_path / "g.png"),
                 "--json", str(tmp_path / "g.json"))
    assert ok.returncode == 0, ok.stderr[-2000:]
    doc = json.loads((tmp_path / "g.json").read_text())
    assert len(doc["values"]) == 12 and len(doc["change"]) == 11 and doc["rescaled_positions"][-1] == 1.0
    lo, hi = doc["values"][0], doc["values"][-1]
    c0, c1 = lo + 0.25 * (hi - lo), lo + 0.5 * (hi - lo)
    ok = run_cli("assess", "--sample", "phantom", "--phantom-size", "32", "--param", "opacity_scale",
                 "--samples", "6", "--size", "24", "--batch", "6", "--clamp", c0, c1, "--clamp-share", "0.5",
                 "--out", str(tmp_path / "c.png"), "--json", str(tmp_path / "c.json"))
    assert ok.returncode == 0, ok.stderr[-2000:]
    clamped = json.loads((tmp_path / "c.json").read_text())
    # half the slider for [c0, c1]; the quarter of the range below and the half above share the rest
    np.testing.assert_allclose(clamped["clamped_positions"], [0.0, 1 / 6, 2 / 3, 1.0], atol=1e-9)
    np.testing.assert_allclose(clamped["clamped_values"], [lo, c0, c1, hi], rtol=1e-9)
    ok = run_cli("stability", "--sample", "phantom", "--phantom-size", "32", "--point", "2", "--grid", "3", "3",
                 "--arrows", "4", "--size", "24", "--batch", "4", "--out", str(tmp_path / "s.png"),
                 "--json", str(tmp_path / "s.json"))
    assert ok.returncode == 0, ok.stderr[-2000:]
    doc = json.loads((tmp_path / "s.json").read_text())
    assert np.asarray(doc["change"]).shape == (3, 3) and len(doc["arrow_tips"]) == 4
    for args, msg in ((("--samples", "0"), "out of range (2 to 4096)"), (("--sub", "5", "9"), "outside the domain"),
                      (("--param", "preset"), "invalid choice")):
        bad = run_cli("assess", "--sample", "phantom", "--phantom-size", "24", *args, "--out", str(tmp_path / "x.png"))
        assert bad.returncode == 2 and msg in bad.stderr, bad.stderr[-500:]
    bad = run_cli("stability", "--sample", "phantom", "--phantom-size", "24", "--point", "12", "--out",
                  str(tmp_path / "y.png"))
    assert bad.returncode == 2 and "no control point 12" in bad.stderr
    assert not (tmp_path / "x.png").exists() and not (tmp_path / "y.png").exists()


def test_stability_in_the_panel_and_results_go_stale(scene, bl):
    obj = load(bl)
    assert bl.ops.volumina.analyze_stability(point=2, grid=3, arrows=4, size=24, batch=4) == {"FINISHED"}
    stab = assessment.stability_result(bl.context.scene)
    assert stab is not None and stab.change.shape == (3, 3) and stab.tips.shape == (4, 2)
    assert bl.ops.volumina.analyze_parameter(param="step_size", samples=6, size=24, batch=3) == {"FINISHED"}
    assert assessment.slider_result(bl.context.scene) is not None
    layout = draw_panel(VOLUMINA_PT_assess, bl.context)
    assert layout.templates.count("icon") == 2
    assert previews.pixels(assessment.STABILITY_PREVIEW).shape == (160, 256, 4)
    obj.volumina.preset = "ct-aaa"                     # another transfer function: both are stale
    bl.context.view_layer.update()                     # (what Blender does before it redraws)
    assert assessment.slider_result(bl.context.scene) is None
    assert assessment.stability_result(bl.context.scene) is None
    assert draw_panel(VOLUMINA_PT_assess, bl.context).templates == []


def test_threshold_analysis_drives_the_material_slider(scene, bl):
    obj = load(bl)
    tree = tt.thresholded("scalar", 250.0, tt.component("scalar", preset("ct-skin-bone")),
                          tt.component("scalar", preset("ct-bone")))
    apply_tree(bl.context, Study(obj), tree)
    assert bl.ops.volumina.analyze_parameter(param="threshold", point=0, samples=8, size=24, batch=4) == {"FINISHED"}
    res = assessment.slider_result(bl.context.scene).analysis
    s = bl.context.scene.volumina_assess
    s.scaling = "LINEAR"
    s.position = 0.25
    mat = obj.data.materials[0]
    name = [n for n in mat["volumina_tunables"] if n.startswith("Threshold")][0]
    lo, hi = float(res.values[0]), float(res.values[-1])
    assert mat.node_tree.nodes[name].inputs[1].default_value == pytest.approx(lo + 0.25 * (hi - lo), rel=1e-5)


def test_a_nested_weight_changes_the_image_as_the_reference_renders_it(scene, bl):
    """Eq. 3.11's shape: a weight of the sum inside the product, assessed through the GPU
    caster, against the same sweep rendered by the NumPy reference."""
    obj = load(bl)
    bone = tt.component("scalar", TransferFunction1D([(-1000, 0), (200, 0), (700, 0.6), (1300, 0.6)],
                                                     [(-1000, (0.95, 0.9, 0.8)), (1300, (1, 1, 1))]))
    soft = tt.component("scalar", TransferFunction1D([(-1000, 0), (-200, 0), (50, 0.08), (1300, 0.08)],
                                                     [(-1000, (0.9, 0.45, 0.35)), (1300, (0.9, 0.45, 0.35))]))
    tree = {"type": "product", "weight": 3.0, "inputs": [
        {"type": "sum", "weights": [0.2, 1.0], "inputs": [bone, soft]}, soft]}
    study = Study(obj)
    apply_tree(bl.context, study, tree)
    settings = bl.context.scene.volumina_render
    settings.look = "unshaded"
    try:
        job = assessment.SliderJob(bl.context, study, "weight", point=1, samples=6, batch=3, size=32)
        assert job.target.current() == pytest.approx(0.2)       # weight 2: the sum's first
        gpu = job.run()
        setup = caster_setup(bl.context.scene, study)

        def reference(values):
            return np.stack([raycast.render(setup.volume, setup.camera, 32, 32,
                                            tree=tt.set_tunable(tree, "weight", 1, v),
                                      model=setup.model, step_voxels=setup.step_voxels,
                                      opacity_scale=setup.opacity_scale, background=setup.background).image
                             for v in values])
        ref = sweep.profile(reference, list(gpu.values), 3)
    finally:
        settings.look = "standard"
    assert ref.max() > 0.5                                       # the weight matters
    np.testing.assert_allclose(gpu.profile, ref, rtol=0.05, atol=0.02)


def test_a_board_panel_with_axes_has_its_ticks_where_its_values_are(scene, bl, tmp_path):
    """The stability map's board for print: tick marks under the panel at the columns of
    their values (the editor maps values linearly onto its width) and beside it at their
    opacities, and the color scale under it from the map's least-change to its most-change
    color."""
    from helpers.images import blender_pixels

    from volumina.core.assess import draw
    from volumina.services.figure_board import PanelAxes, render_board
    w, h, lo, hi = 400, 200, -1000.0, 3000.0
    panel = np.ones((h, w, 4))                      # a white panel: only the board's marks are dark
    path = render_board([(panel, "title", "value", "opacity",
                          PanelAxes((lo, hi), (0.0, 1.0), scale=(draw.stability_colors, "low", "high")))],
                        str(tmp_path / "board.png"))
    rgb = blender_pixels(bl, path)[..., :3]
    img = rgb.mean(axis=2)
    rows, cols = img.shape
    assert cols == w + 2 * 90                       # one board pixel per panel pixel, 90 px margins
    left, bottom = (cols - w) // 2, rows // 2 + h // 2                   # the panel is centred
    under = img[bottom + 1:bottom + 4]              # the tick marks' rows, just under the panel
    for t in (0.0, 1000.0, 2000.0):
        c = left + round((t - lo) / (hi - lo) * w)
        assert under[:, c - 1:c + 2].min() < 200, t                 # a mark at its value (a 1 px line)
        assert under[:, c + 20:c + 30].min() > 230, t               # paper beside it
    beside = img[:, left - 4:left - 1]              # the y ticks' columns, left of the panel
    for y in (0.0, 0.4, 1.0):
        r = bottom - round(y * h)
        assert beside[max(r - 1, 0):r + 2].min() < 200, y
    low = rgb[bottom + 30:, left:left + w]          # under the x label: the color scale
    colored = np.abs(low[..., 0] - low[..., 2]) > 60
    strip = np.nonzero(colored.any(axis=1))[0]
    assert len(strip) >= 4                          # a strip of color, several rows high
    row = low[strip[len(strip) // 2]][colored[strip[len(strip) // 2]]]
    assert row[0, 2] > row[0, 0] + 60 and row[-1, 0] > row[-1, 2] + 60     # blue (least) to red (most)
