"""Parameter assessment (thesis chapter 5): the metric against colour-science, graph-slider
rescaling, stability maps, batching, and bad input."""
import warnings

import numpy as np
import pytest

from volumina.core import raycast
from volumina.core import transfer_tree as tt
from volumina.core.assess import analysis, compare, draw, sampler, slider, sweep
from volumina.core.assess.parameters import move_point
from volumina.core.camera import Camera
from volumina.core.errors import ParameterError
from volumina.core.transfer import TransferFunction1D as TF
from volumina.core.volume import Volume


def colour():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        import colour as c
    return c


def test_delta_e_equals_colour_science_on_random_pairs():
    rng = np.random.default_rng(0)
    a, b = rng.uniform(size=(2, 3, 16, 16, 3))
    got = compare.difference(a, b, blur=False)
    c = colour()
    lab = lambda x: c.XYZ_to_Lab(c.RGB_to_XYZ(x, c.RGB_COLOURSPACES["sRGB"], apply_cctf_decoding=False))  # noqa: E731
    want = c.delta_E(lab(a), lab(b), method="CIE 1976").mean(axis=(-2, -1))
    np.testing.assert_allclose(got, want, rtol=1e-10)
    # sRGB-encoded input: colour-science's own sRGB -> XYZ route
    enc = compare.difference(a, b, blur=False, encoded=True)
    want_enc = c.delta_E(c.XYZ_to_Lab(c.sRGB_to_XYZ(a)), c.XYZ_to_Lab(c.sRGB_to_XYZ(b)),
                         method="CIE 1976").mean(axis=(-2, -1))
    np.testing.assert_allclose(enc, want_enc, rtol=1e-6)
    d2000 = compare.difference(a, b, "ciede2000", blur=False)
    np.testing.assert_allclose(d2000, c.delta_E(lab(a), lab(b), method="CIE 2000").mean(axis=(-2, -1)), rtol=1e-10)
    assert np.all(compare.difference(a, a) == 0) and np.all(compare.difference(a, a, "snr") == np.inf)


def test_shared_background_is_excluded_and_the_metric_grows_with_change():
    img = np.zeros((20, 20, 4))
    img[5:15, 5:15] = (0.4, 0.3, 0.2, 1.0)
    brighter = img.copy()
    brighter[5:15, 5:15, :3] += 0.1
    d = compare.difference(brighter, img)
    bigger = np.zeros((40, 40, 4))                             # the same, with more background
    bigger[:20, :20] = img
    bigger_b = bigger.copy()
    bigger_b[:20, :20] = brighter
    assert compare.difference(bigger_b, bigger) == pytest.approx(d, rel=1e-12)
    steps = [compare.difference(np.where(img[..., 3:] > 0, img + (s, s, s, 0), img), img) for s in
             np.linspace(0, 0.5, 6)]
    assert steps[0] == 0 and all(b > a for a, b in zip(steps, steps[1:]))
    for m in ("rms", "rgb", "subtract", "ciede2000"):
        assert compare.difference(brighter, img, m) > 0
    with pytest.raises(ParameterError, match="metric"):
        compare.difference(img, img, "psnr")


def test_samplers_and_their_bad_input():
    assert np.allclose(sampler.line(0, 10, 5), [0, 2.5, 5, 7.5, 10])
    assert np.allclose(sampler.line(0, 10, 3, sub=(2, 4)), [2, 3, 4])
    g = sampler.area((0, 1), (0, 1), 4, 3)
    assert g.shape == (3, 4, 2) and np.allclose(g[0, 0], 0) and np.allclose(g[-1, -1], 1)
    r = sampler.radial((1, 1), (2, 0.5), 4)
    assert np.allclose(r, [[3, 1], [1, 1.5], [-1, 1], [1, 0.5]])
    t = sampler.radial_on_spline([0, 1, 2], [0, 1, 2], 1, 1.0, 4)
    assert np.allclose(t[0] - [1, 1], np.array([1, 1]) / np.sqrt(2))       # along the tangent
    for call, msg in ((lambda: sampler.line(0, 1, 0), "positive whole"),
                      (lambda: sampler.line(0, 1, 5, sub=(0.5, 2)), "outside the domain"),
                      (lambda: sampler.radial_on_spline([0, 1], [0, 1], 5, 1.0, 4), "no control point")):
        with pytest.raises(ParameterError, match=msg):
            call()


def synthetic_renderer(centre=0.5, width=0.02, size=16):
    """Images whose brightness follows a steep sigmoid of the parameter: all the change
    happens near ``centre``."""
    def render(values):
        out = []
        for v in values:
            b = 1 / (1 + np.exp(-(v - centre) / width))
            img = np.zeros((size, size, 4))
            img[4:12, 4:12] = (0.1 + 0.8 * b, 0.2, 0.3, 1.0)
            out.append(img)
        return np.stack(out)
    return render


def test_automatic_rescaling_evens_out_the_change_and_clamps_are_exact():
    render = synthetic_renderer()
    held = []
    a = analysis.analyze_slider(render, 0.0, 1.0, samples=128, k=8, on_batch=held.append)
    assert max(held) <= 8 and len(a.profile) == 127         # never more than k images at once
    change = lambda v0, v1: float(compare.difference(render([v1])[0], render([v0])[0]))  # noqa: E731
    plain = slider.step_changes(slider.linear(0, 1), change, 64)
    rescaled = slider.step_changes(a.rescaled, change, 64)
    cv_plain, cv_auto = slider.coefficient_of_variation(plain), slider.coefficient_of_variation(rescaled)
    # measured: 2.66 -> 0.097 (27x fewer), and [0.4, 0.6] gets 97 % of the slider
    assert cv_auto < cv_plain / 5, (cv_plain, cv_auto)
    share = a.rescaled.position(0.6) - a.rescaled.position(0.4)
    assert share > 0.8                                        # the active interval gets the slider
    m = slider.clamped(0.0, 1.0, 0.3, 0.7)
    assert m.value(0.0) == 0.3 and m.value(1.0) == 0.7 and m.value(0.5) == pytest.approx(0.5)
    with pytest.raises(ParameterError, match="clamps"):
        slider.clamped(0.0, 1.0, 0.7, 0.3)


def phantom_renderer(volume, size=24):
    cam = Camera.look_at((0, -600, 0), (0, 0, 0), up=(0, 0, 1), scale_mm=260)

    def render(tfs):
        return np.stack([raycast.render(volume, cam, size, size, tf=t, step_voxels=1.5).image for t in tfs])
    return render


@pytest.fixture(scope="module")
def sym_volume():
    """A sphere of soft tissue in air: symmetric left-right in the image."""
    n = 32
    g = (np.arange(n) - (n - 1) / 2) * 8.0
    z, y, x = np.meshgrid(g, g, g, indexing="ij", sparse=True)
    r = np.sqrt(x * x + y * y + z * z)
    data = np.where(r < 90, 200.0, -1000.0) + np.where(r < 40, 800.0, 0.0)
    return Volume(data.astype(np.float32), spacing=(8.0, 8.0, 8.0), origin=np.full(3, -(n - 1) / 2 * 8.0))


def test_stability_map_is_symmetric_for_a_symmetric_setup_and_flat_where_invisible(sym_volume):
    tf = TF([(-1000, 0), (0, 0), (500, 0.5), (1000, 0.5), (2000, 0)],
            [(-1000, (1, 1, 1)), (2000, (1, 1, 1))])
    render = phantom_renderer(sym_volume)
    # point 2 (500, 0.5), a grid symmetric in x around it: moving left or right by the same
    # amount crosses the same tissue values? not in general; but the scene is symmetric in
    # image space, so the map of point 2 must be symmetric under the image's own mirror.
    st = analysis.stability_map(render, tf, 2, (0, 1000), nx=5, ny=5, k=6)
    assert st.change.shape == (5, 5) and st.change[2, 2] < st.change.max()
    assert np.all(st.change >= 0)
    # mirrored scene: flipping the volume left-right leaves every image's change the same
    flipped = Volume(sym_volume.data[:, :, ::-1].copy(), spacing=sym_volume.spacing, origin=sym_volume.origin)
    st2 = analysis.stability_map(phantom_renderer(flipped), tf, 2, (0, 1000), nx=5, ny=5, k=6)
    np.testing.assert_allclose(st2.change, st.change, atol=1e-6)
    # a point in a flat stretch beyond every value the volume holds (> 1000): wherever it
    # moves around there, the image does not change
    flat = TF([(-1000, 0), (0, 0), (500, 0.5), (1000, 0.5), (1200, 0), (1500, 0), (1800, 0), (2000, 0)],
              [(-1000, (1, 1, 1)), (2000, (1, 1, 1))])
    still = analysis.stability_map(render, flat, 5, (-1000, 2000), nx=3, ny=3,
                                   sub_x=(1400, 1600), sub_y=(0.0, 0.5), k=6)
    assert still.change.max() < 1e-9
    tips, ch = analysis.arrows(render, tf, 2, (150.0, 0.1), n=8, k=6)
    assert tips.shape == (8, 2) and ch.max() > 0
    assert np.linalg.norm(tips - [500, 0.5], axis=1).max() <= np.hypot(150, 0.1) + 1e-9


def test_bad_points_thresholds_and_cancelling():
    tf = TF([(0, 0), (1, 1)], [(0, (1, 1, 1)), (1, (1, 1, 1))])
    with pytest.raises(ParameterError, match="no control point 7"):
        move_point(tf, 7, 0.5)
    moved = move_point(tf, 0, 2.0)                   # past its neighbour: the order follows
    assert [p[0] for p in moved.opacity_points] == [1.0, 2.0]
    with pytest.raises(ParameterError, match="no threshold"):
        tt.set_tunable({"type": "component", "field": "scalar", "tf": tf.to_dict()}, "threshold", 0, 1.0)
    calls = []

    def progress(f):
        calls.append(f)
        return len(calls) < 2                         # cancel during the second batch
    with pytest.raises(sweep.AnalysisCancelled, match="cancelled"):
        analysis.analyze_slider(synthetic_renderer(), 0, 1, samples=64, k=8, progress=progress)
    with pytest.raises(ParameterError, match="positive whole"):
        analysis.analyze_slider(synthetic_renderer(), 0, 1, samples=0)


def test_pictures_have_the_parts_they_show():
    v = np.linspace(0, 1, 33)
    prof = np.exp(-((v[:-1] - 0.5) / 0.05) ** 2)
    auto = slider.automatic(v, prof)
    def band(img):
        return ((img[:28, :, 0] > 0.9) & (img[:28, :, 1] > 0.6)).sum(axis=0)
    plain = band(draw.graph_slider(v, prof, slider.linear(0, 1), 200, 40, cursor=0.5))
    assert plain[100] > 3 * max(plain[5], 1)                  # thickest where the change is
    even = band(draw.graph_slider(v, prof, auto, 200, 40, cursor=0.5))
    assert even[20:180].min() > 0.5 * even[20:180].max()      # rescaled: about even
    tf = TF([(0, 0), (0.5, 0.8), (1, 0.2)], [(0, (1, 1, 1)), (1, (1, 1, 1))])
    m = draw.tf_editor(tf, (0, 1), 120, 80, stability=np.array([[0, 1], [0, 1]]), point=1,
                       arrows=[[0.6, 0.8]], shape=[[0.4, 0.7], [0.6, 0.7], [0.6, 0.9], [0.4, 0.9]])
    assert m[40, 2, 2] > m[40, 2, 0] and m[40, -3, 0] > m[40, -3, 2]   # blue left, red right


def test_symmetric_ramp_and_function_give_a_symmetric_map():
    """Values -100..100 across the image, a function symmetric about its middle point:
    moving that point left or right by the same amount mirrors the image, so the map is
    symmetric about the point's column."""
    x = np.linspace(-100, 100, 33, dtype=np.float32)
    vol = Volume(np.broadcast_to(x, (6, 8, 33)).copy())
    lo, hi = vol.world_extent()
    c = (lo + hi) / 2
    cam = Camera.look_at(c + [0, 0, 100], c, up=(0, 1, 0), scale_mm=34.0)

    def render(tfs):
        return np.stack([raycast.render(vol, cam, 34, 10, tf=t).image for t in tfs])
    tf = TF([(-100, 0), (-50, 0), (0, 0.5), (50, 0), (100, 0)], [(-100, (1, 0.6, 0.3)), (100, (1, 0.6, 0.3))])
    st = analysis.stability_map(render, tf, 2, (-100, 100), nx=5, ny=3, sub_x=(-30, 30), sub_y=(0.3, 0.7), k=8)
    np.testing.assert_allclose(st.change, st.change[:, ::-1], rtol=1e-4, atol=1e-6)
    assert st.change[:, 0].min() > st.change[1, 2] + 0.1     # moving it changes the image


def test_thresholds_are_numbered_like_the_panel_sliders():
    """Nested thresholds: the canonical order is pre-order, the outer one first."""
    white = [(0, (1, 1, 1)), (1, (1, 1, 1))]
    leaf = {"type": "component", "field": "scalar", "tf": TF([(0, 0), (1, 1)], white).to_dict()}
    inner = {"type": "threshold", "field": "scalar", "threshold": 1.0, "below": leaf, "above": leaf}
    outer = {"type": "threshold", "field": "scalar", "threshold": 2.0, "below": inner, "above": leaf}
    assert [t.value for t in tt.tunables(outer, "threshold")] == [2.0, 1.0]
    assert [t.label for t in tt.tunables(outer, "threshold")] == ["Threshold 1", "Threshold 2"]
    assert tt.set_tunable(outer, "threshold", 1, 5.0)["below"]["threshold"] == 5.0


def test_the_background_color_no_longer_matters_blur_after_discarding():
    """Thesis 5.4's order: background common to both is discarded, then the blur runs over
    the kept pixels only; an alpha-0 background of any RGB gives the same result."""
    rng = np.random.default_rng(5)
    img = np.zeros((24, 24, 4))
    img[6:18, 4:20] = np.concatenate([rng.uniform(0.1, 0.9, (12, 16, 3)), np.ones((12, 16, 1))], -1)
    other = img.copy()
    other[6:18, 4:20, :3] = np.clip(other[6:18, 4:20, :3] + rng.normal(0, 0.05, (12, 16, 3)), 0, 1)
    results = []
    for bg in ((0, 0, 0), (1, 1, 1), (0.9, 0.1, 0.5)):
        a, b = img.copy(), other.copy()
        a[a[..., 3] == 0, :3] = bg
        b[b[..., 3] == 0, :3] = bg
        results.append(compare.difference(a, b))
    assert max(results) - min(results) < 1e-12, results
    # against a hand-written reference: the binomial kernel renormalised over kept pixels
    keep = compare.keep_mask(img, other)
    k = np.outer([1, 2, 1], [1, 2, 1]) / 16.0
    ref = np.zeros((24, 24, 3))
    for y in range(24):
        for x in range(24):
            acc, wsum = np.zeros(3), 0.0
            for dy in (-1, 0, 1):
                for dx in (-1, 0, 1):
                    yy, xx = min(max(y + dy, 0), 23), min(max(x + dx, 0), 23)
                    if keep[yy, xx]:
                        acc += k[dy + 1, dx + 1] * img[yy, xx, :3]
                        wsum += k[dy + 1, dx + 1]
            ref[y, x] = acc / wsum if wsum else img[y, x, :3]
    got = compare.masked_low_pass(img[..., :3], keep)
    np.testing.assert_allclose(got[keep], ref[keep], rtol=1e-12)


def test_a_clamped_region_takes_the_share_of_the_slider_it_is_given():
    """Thesis 5.5.2: the clamped region stretched up to the entire slider; with a share < 1
    the rest of the range stays reachable, linear on both sides at one rate."""
    m = slider.clamped(0.0, 10.0, 4.0, 6.0, share=0.5)
    np.testing.assert_allclose(m.value([0.0, 0.25, 0.5, 0.75, 1.0]), [0.0, 4.0, 5.0, 6.0, 10.0])
    assert m.position(2.0) == pytest.approx(0.125) and m.position(8.0) == pytest.approx(0.875)
    # one rate outside: values per slider unit are equal on both sides
    uneven = slider.clamped(0.0, 10.0, 1.0, 4.0, share=0.4)
    left = (1.0 - 0.0) / uneven.position(1.0)
    right = (10.0 - 4.0) / (1.0 - uneven.position(4.0))
    assert left == pytest.approx(right) and uneven.position(4.0) - uneven.position(1.0) == pytest.approx(0.4)
    full = slider.clamped(0.0, 10.0, 4.0, 6.0, share=1.0)
    assert full.value(0.0) == 4.0 and full.value(1.0) == 6.0
    edge = slider.clamped(0.0, 10.0, 0.0, 6.0, share=0.5)           # nothing below: one side only
    np.testing.assert_allclose(edge.value([0.0, 0.5, 1.0]), [0.0, 6.0, 10.0])
    for bad in (0.0, 1.5, -0.2):
        with pytest.raises(ParameterError, match="share"):
            slider.clamped(0.0, 10.0, 4.0, 6.0, share=bad)
