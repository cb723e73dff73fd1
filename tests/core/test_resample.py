"""Reconstruction filters (thesis 2.1.2) on signals with known answers."""
import numpy as np
import pytest

from volumina.core.resample import (
    DOWNSAMPLE_FILTERS,
    box,
    budget_shape,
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


@pytest.mark.parametrize("suffix", [".nii", ".nii.gz"])
def test_a_study_downsampled_as_it_is_read_is_the_resampled_study(tmp_path, suffix):
    """Slice by slice from the file (core/io/streams.py), the same voxels and geometry as
    resampling the whole study read at once."""
    import nibabel as nib

    from volumina.core.io import read_volume
    from volumina.core.io.streams import open_stream
    from volumina.core.resample import resample, stream_to_shape
    a = (np.random.default_rng(3).random((30, 41, 52)) * 1000).astype(np.int16)
    path = str(tmp_path / f"s{suffix}")
    nib.save(nib.Nifti1Image(a.T.copy(), np.diag([0.7, 0.8, 1.5, 1.0])), path)
    stream = open_stream(path, "nifti")
    assert stream is not None and stream.shape == a.shape
    got = stream_to_shape(stream, (12, 20, 25))
    want = resample(read_volume(path), (12, 20, 25))
    np.testing.assert_allclose(got.data, want.data, atol=1e-3)
    np.testing.assert_allclose(got.index_to_world(), want.index_to_world(), atol=1e-9)


def test_a_dicom_series_downsampled_as_it_is_read_is_the_resampled_series(tmp_path):
    """A tilted series whose file names do not follow its positions: streamed in position
    order, file by file, it gives the voxels and geometry of the whole series resampled."""
    from helpers.dicom_factory import write_series

    from volumina.core.io import read_volume
    from volumina.core.io.streams import open_stream
    from volumina.core.resample import resample, stream_to_shape
    c, s = np.cos(0.3), np.sin(0.3)
    normal = np.cross([c, s, 0.0], [0.0, 0.0, -1.0])
    positions = [k * 2.5 * normal + np.array([10.0, -5.0, 3.0]) for k in range(14)]
    names = [f"img{(k * 5) % 14:03d}.dcm" for k in range(14)]
    write_series(tmp_path / "s", positions, iop=(c, s, 0, 0, 0, -1), names=names)
    stream = open_stream(str(tmp_path / "s"), "dicom")
    assert stream is not None and stream.shape == (14, 16, 12)
    got = stream_to_shape(stream, (6, 8, 5))
    want = resample(read_volume(str(tmp_path / "s")), (6, 8, 5))
    np.testing.assert_allclose(got.data, want.data, atol=1e-2)
    np.testing.assert_allclose(got.index_to_world(), want.index_to_world(), atol=1e-6)


def test_a_file_that_breaks_off_mid_stream_says_where(tmp_path):
    """A .nii.gz cut in half whose header is whole: the streamed read stops at the first
    slice it cannot inflate, with the file and the slice named."""
    import nibabel as nib

    from volumina.core.errors import VolumeReadError
    from volumina.services.ingest import ImportOptions, read_for_import
    a = (np.random.default_rng(0).random((60, 60, 60)) * 1000).astype(np.int16)
    whole, cut = tmp_path / "whole.nii.gz", tmp_path / "cut.nii.gz"
    nib.save(nib.Nifti1Image(a, np.eye(4)), str(whole))
    data = whole.read_bytes()
    cut.write_bytes(data[:len(data) // 2])
    with pytest.raises(VolumeReadError, match=r"cut\.nii\.gz'?: slice \d+ of 60 could not be read"):
        read_for_import(str(cut), ImportOptions(max_voxels=20 ** 3))
    assert read_for_import(str(whole), ImportOptions(max_voxels=20 ** 3))[1] == (60, 60, 60)


def test_a_single_slice_stays_one_slice_when_it_is_downsampled():
    assert budget_shape((1, 2000, 1000), 20_000) == (1, 200, 100)
    vol = Volume(np.arange(400 * 300, dtype=np.float32).reshape(1, 400, 300), spacing=(1.0, 0.5, 0.5))
    small = fit_to_budget(vol, 3000)
    assert small.shape[0] == 1 and np.prod(small.shape) <= 3000 and small.shape[1] > 2 * small.shape[2] * 0.6
    assert small.spacing[0] == 1.0 and abs(small.spacing[1] * small.shape[1] - 200.0) < 1e-6
