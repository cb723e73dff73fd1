"""1D transfer function: Catmull-Rom opacity (Eq. 3.2), linear colors, LUT, JSON."""
import numpy as np
import pytest

from volumina.core.errors import ParameterError
from volumina.core.transfer import TransferFunction1D, catmull_rom, extinction, preset


def hermite_catmull_rom(p0, p1, p2, p3, t):
    """Independent form: cubic Hermite with tangents (p2 - p0)/2 and (p3 - p1)/2."""
    m1, m2 = (p2 - p0) / 2, (p3 - p1) / 2
    h00, h10 = 2 * t**3 - 3 * t**2 + 1, t**3 - 2 * t**2 + t
    h01, h11 = -2 * t**3 + 3 * t**2, t**3 - t**2
    return h00 * p1 + h10 * m1 + h01 * p2 + h11 * m2


def test_catmull_rom_equals_hermite_form_and_passes_through_points():
    xs = np.array([0.0, 1.0, 3.0, 4.0, 7.0])
    ys = np.array([0.0, 0.8, 0.2, 0.5, 0.1])
    assert np.allclose(catmull_rom(xs, ys, xs), ys)
    t = np.linspace(0, 1, 11)
    x = 1.0 + 2.0 * t                 # segment P2 = (1, 0.8) .. P3 = (3, 0.2)
    assert np.allclose(catmull_rom(xs, ys, x), hermite_catmull_rom(0.0, 0.8, 0.2, 0.5, t))
    # first segment: the end point is repeated as its outer neighbour
    x0 = 0.0 + 1.0 * t
    assert np.allclose(catmull_rom(xs, ys, x0), hermite_catmull_rom(0.0, 0.0, 0.8, 0.2, t))


def test_opacity_is_clamped_and_constant_outside():
    tf = TransferFunction1D([(0, 0.0), (1, 1.0), (2, 1.0), (3, 0.0)], [(0, (1, 0, 0))])
    x = np.linspace(-5, 8, 500)
    a = tf.opacity(x)
    assert a.min() >= 0 and a.max() <= 1
    assert np.all(a[x < 0] == 0) and np.all(a[x > 3] == 0)


def test_colors_interpolate_linearly():
    tf = TransferFunction1D([(0, 0.5)], [(0, (0, 0, 0)), (10, (1, 0.5, 0))])
    assert np.allclose(tf.color([5.0, 20.0, -3.0]), [[0.5, 0.25, 0], [1, 0.5, 0], [0, 0, 0]])


def test_lut_samples_the_domain_ends_inclusive():
    tf = preset("ct-bone")
    lut = tf.lut(256, (-1024, 3033))
    assert lut.shape == (256, 4) and lut.dtype == np.float32
    assert np.allclose(lut[0, 3], tf.opacity(-1024.0)) and np.allclose(lut[-1, :3], tf.color(3033.0))
    assert lut[0, 3] == 0 and lut[-1, 3] > 0.7     # air clear, dense bone opaque


def test_slicer_preset_values_are_the_published_ones():
    bone = preset("ct-bone")
    assert bone.opacity(641.385) == pytest.approx(0.715686)
    assert np.allclose(bone.color(-16.4458), (0.729412, 0.254902, 0.301961))
    assert preset("mr-default").opacity(1024) == pytest.approx(0.5)


def test_json_round_trip():
    tf = preset("ct-aaa")
    back = TransferFunction1D.from_json(tf.to_json())
    x = np.linspace(-1000, 3000, 97)
    assert np.allclose(back.opacity(x), tf.opacity(x)) and np.allclose(back.color(x), tf.color(x))
    with pytest.raises(ParameterError):
        TransferFunction1D.from_json("{not json")


def test_extinction_inverts_opacity_per_unit_distance():
    a = np.array([0.0, 0.3, 0.7])
    sigma = extinction(a, unit_distance_mm=2.0)
    assert np.allclose(1 - np.exp(-sigma * 2.0), a, atol=1e-6)


def test_bad_functions_are_refused():
    with pytest.raises(ParameterError, match="share a value"):
        TransferFunction1D([(0, 0.1), (0, 0.2)], [(0, (0, 0, 0))])
    with pytest.raises(ParameterError, match=r"\[0, 1\]"):
        TransferFunction1D([(0, 1.5)], [(0, (0, 0, 0))])


def test_unsorted_or_non_finite_points_are_refused():
    with pytest.raises(ParameterError, match="increasing order.*point 2 \\(0\\) comes after point 1 \\(5\\)"):
        TransferFunction1D([(5, 0.1), (0, 0.2)], [(0, (0, 0, 0))])
    with pytest.raises(ParameterError, match="increasing order"):
        TransferFunction1D([(0, 0.1)], [(3, (0, 0, 0)), (1, (1, 1, 1))])
    with pytest.raises(ParameterError, match="finite"):
        TransferFunction1D([(float("nan"), 0.1)], [(0, (0, 0, 0))])


def test_every_preset_is_its_own_curve_under_its_own_label():
    """Each preset, asked for by its key, is the transfer function of that key: labelled as
    the UI shows it, its opacity rising somewhere (not empty), and no two presets the same
    curve (a preset pointing at another's would pass a test comparing it with itself)."""
    from volumina.core.transfer import PRESETS, preset
    curves = {}
    for name in PRESETS.names():
        tf = preset(name)
        assert tf is PRESETS.value(name) and tf.name == PRESETS[name].label
        assert max(o for _, o in tf.opacity_points) > 0.1
        curves[name] = (tuple(tf.opacity_points), tuple((x, tuple(c)) for x, c in tf.color_stops))
    assert len(set(curves.values())) == len(curves)
