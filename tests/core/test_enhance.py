"""Post-processing kernels (thesis 3.2.2) on impulses, constants and edges."""
import numpy as np
import pytest

from volumina.core import enhance
from volumina.core.errors import ParameterError


def test_highpass_of_a_constant_is_zero_and_enhancement_keeps_it():
    img = np.full((9, 9, 4), 0.4, np.float32)
    np.testing.assert_allclose(enhance.convolve3x3(img, enhance.highpass_kernel(0.7)), 0.0, atol=1e-7)
    np.testing.assert_allclose(enhance.enhance_details(img, 0.7), img, atol=1e-6)


def test_highpass_impulse_response_is_the_kernel():
    img = np.zeros((7, 7, 1), np.float32)
    img[3, 3] = 1.0
    m = 0.8
    out = enhance.convolve3x3(img, enhance.highpass_kernel(m))[..., 0]
    want = np.zeros((7, 7))
    want[2:5, 2:5] = -m / 8
    want[3, 3] = m
    np.testing.assert_allclose(out, want, atol=1e-7)


def test_screen_blend_formula_and_edge_enhancement():
    c0, c1 = np.float32(0.3), np.float32(0.5)
    assert enhance.screen(c0, c1) == pytest.approx(1 - 0.7 * 0.5)
    # a step edge: the bright side gets brighter, the dark side darker, far pixels stay
    img = np.zeros((5, 10, 3), np.float32)
    img[:, :5] = 0.2
    img[:, 5:] = 0.6
    out = enhance.enhance_details(img, 1.0)
    assert out[2, 5, 0] > 0.6 and out[2, 4, 0] < 0.2
    np.testing.assert_allclose(out[:, [0, 9]], img[:, [0, 9]], atol=1e-6)
    # exactly 1 - (1 - c0)(1 - c1) with c1 the high-passed image
    c1 = enhance.convolve3x3(img, enhance.highpass_kernel(1.0))
    np.testing.assert_allclose(out, np.clip(1 - (1 - img) * (1 - c1), 0, 1), atol=1e-6)


def test_blur_sharpen_emboss_on_impulses_and_constants():
    img = np.zeros((5, 5, 3), np.float32)
    img[2, 2] = 1.0
    blur = enhance.apply_kernel(img, "blur")[..., 0]
    assert blur.sum() == pytest.approx(1.0) and blur[2, 2] == pytest.approx(0.25)
    flat = np.full((5, 5, 3), 0.5, np.float32)
    for name in ("blur", "sharpen"):        # kernels summing to 1 keep a constant
        np.testing.assert_allclose(enhance.apply_kernel(flat, name), flat, atol=1e-6)
    np.testing.assert_allclose(enhance.apply_kernel(flat, "emboss"), 0.5, atol=1e-6)  # sums to 1
    rgba = np.concatenate([img, np.full((5, 5, 1), 0.25, np.float32)], axis=2)
    assert np.all(enhance.apply_kernel(rgba, "sharpen")[..., 3] == 0.25)  # alpha untouched


def test_post_specs_parse_and_bad_ones_are_clear():
    assert enhance.parse_post("highpass:m=0.25") == ("highpass", {"m": 0.25})
    assert enhance.parse_post("blur") == ("blur", {})
    img = np.random.default_rng(0).uniform(size=(6, 6, 3)).astype(np.float32)
    chained = enhance.post_process(img, ["blur", "highpass:m=0.5"])
    np.testing.assert_allclose(chained, enhance.enhance_details(enhance.apply_kernel(img, "blur"), 0.5))
    for bad, msg in (("median", "unknown"), ("highpass:m=x", "number"), ("blur:m=1", "only highpass"),
                     ("highpass:k=2", "only highpass")):
        with pytest.raises(ParameterError, match=msg):
            enhance.parse_post(bad)


def test_png_round_trip_with_srgb_encoding(tmp_path):
    from volumina.core.io.png import read_png, write_png
    img = np.zeros((3, 4, 4), np.float32)
    img[..., 0] = 0.5          # linear 0.5 is sRGB 0.7354 -> 188
    img[..., 1] = 0.002        # linear part of the curve: 12.92 x -> 0.0258 -> 7
    img[..., 3] = 1.0
    img[0, 0, 2] = 1.0
    path = write_png(str(tmp_path / "a.png"), img)
    px = read_png(path)
    assert px.shape == (3, 4, 4)
    assert px[1, 1, 0] == 188 and px[1, 1, 1] == 7 and px[0, 0, 2] == 255 and px[2, 3, 2] == 0
    assert not any(p.name.endswith(".tmp") for p in tmp_path.iterdir())
