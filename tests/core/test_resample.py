"""Reconstruction filters (thesis 2.1.2) on signals with known answers."""
import numpy as np
import pytest

from volumina.core.resample import (
    DOWNSAMPLE_FILTERS,
    box,
    cubic_bspline,
    fit_to_budget,
    resample,
    resample_array,
    resample_isotropic,
    tent,
    weight_matrix,
)
from volumina.core.volume import Volume


def test_kernels_match_equations():
    x = np.array([-1.5, -0.5, -0.25, 0.0, 0.49, 0.5, 1.0])
    assert np.array_equal(box(x), (np.abs(x) < 0.5).astype(float))        # Eq. 2.3, T = 1/2
    assert np.allclose(tent(x), np.maximum(0, 1 - np.abs(x)))            # Eq. 2.4, T = 1
    # Cubic B-spline: the known values 2/3, 1/6 and a partition of unity at any shift.
    assert cubic_bspline(np.array([0.0, 1.0, 2.0])) == pytest.approx([2 / 3, 1 / 6, 0])
    for shift in (0.0, 0.3, 0.77):
        assert cubic_bspline(shift - np.arange(-3, 4)).sum() == pytest.approx(1.0)
    # Windowed sinc (Eq. 2.2 times a Lanczos window): 1 at 0, 0 at the other integers.
    w = DOWNSAMPLE_FILTERS.value("sinc")[0](np.arange(-3, 4, dtype=float))
    assert np.allclose(w, [0, 0, 0, 1, 0, 0, 0])


def test_sinc_reconstructs_a_band_limited_signal_better_than_tent():
    n, m = 64, 256
    x = np.arange(n)
    f = np.sin(2 * np.pi * x * 9 / n)
    c = (np.arange(m) + 0.5) * n / m - 0.5
    truth = np.sin(2 * np.pi * c * 9 / n)
    inner = slice(16, -16)
    err = {k: np.abs(weight_matrix(n, m, k) @ f - truth)[inner].max() for k in ("sinc", "tent")}
    assert err["sinc"] < 0.02 < err["tent"]


@pytest.mark.parametrize("name", list(DOWNSAMPLE_FILTERS))
def test_constant_is_preserved_by_every_filter(name):
    data = np.full((9, 10, 11), 7.5, np.float32)
    for shape in [(4, 5, 6), (18, 20, 22)]:
        assert np.allclose(resample_array(data, shape, name), 7.5, atol=1e-5)


@pytest.mark.parametrize("name", ["tent", "bspline"])
def test_linear_ramp_is_reproduced_away_from_edges(name):
    n, m = 40, 64
    W = weight_matrix(n, m, name)
    x_in = np.arange(n, dtype=float)
    centres = (np.arange(m) + 0.5) * n / m - 0.5
    out = W @ (3.0 * x_in + 1.0)
    interior = (centres > 4) & (centres < n - 5)
    assert np.allclose(out[interior], 3.0 * centres[interior] + 1.0, atol=1e-3)


def test_tent_interpolates_and_box_picks_nearest():
    W = weight_matrix(4, 8, "tent")   # centres at -0.25, 0.25, 0.75, ...
    v = np.array([0.0, 10.0, 20.0, 30.0])
    assert np.allclose((W @ v)[1:7], [2.5, 7.5, 12.5, 17.5, 22.5, 27.5])
    Wb = weight_matrix(4, 8, "box")
    assert np.allclose(Wb @ v, [0, 0, 10, 10, 20, 20, 30, 30])


def test_downsampling_removes_frequencies_above_the_new_nyquist():
    n = 256
    x = np.arange(n)
    low = np.sin(2 * np.pi * x * 4 / n)       # 4 cycles: kept at 64 samples
    high = np.sin(2 * np.pi * x * 100 / n)    # 100 cycles: above 64-sample Nyquist (32)
    for name in ("sinc", "bspline", "box"):
        W = weight_matrix(n, 64, name)
        c = (np.arange(64) + 0.5) * 4 - 0.5
        kept = W @ low
        expect = np.sin(2 * np.pi * c * 4 / n)
        assert np.abs(kept - expect)[4:-4].max() < 0.05, name
    assert np.abs(weight_matrix(n, 64, "sinc") @ high)[4:-4].max() < 0.05
    naive = high[::4]                          # plain decimation aliases
    assert np.abs(naive).max() > 0.5


def test_resample_keeps_world_extent():
    vol = Volume(data=np.zeros((10, 20, 30), np.int16), spacing=(3.0, 1.0, 0.5),
                 origin=(5.0, 6.0, 7.0))
    out = resample(vol, (5, 10, 10), "tent")
    assert out.spacing == pytest.approx((6.0, 2.0, 1.5))
    assert np.allclose(out.world_extent()[0], vol.world_extent()[0])
    assert np.allclose(out.world_extent()[1], vol.world_extent()[1])
    iso = resample_isotropic(vol)
    assert iso.spacing == pytest.approx((0.5, 0.5, 0.5)) and iso.shape == (60, 40, 30)


def test_fit_to_budget():
    vol = Volume(data=np.ones((64, 64, 64), np.float32))
    small = fit_to_budget(vol, 20000)
    assert np.prod(small.shape) <= 20000 and min(small.shape) >= 26
    assert fit_to_budget(vol, 10 ** 6) is vol
