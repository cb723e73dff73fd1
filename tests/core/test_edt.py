"""The exact Euclidean distance transform (core/edt.py) against brute force over every
feature voxel, on volumes big enough to be cut into several chunks of lanes."""
import numpy as np
import pytest

from volumina.core import edt


def _brute(feature, spacing):
    pts = np.argwhere(feature) * spacing
    out = np.empty(feature.size)
    grid = np.argwhere(np.ones(feature.shape, bool)) * spacing
    for i in range(0, len(grid), 4096):
        out[i:i + 4096] = ((grid[i:i + 4096, None] - pts[None]) ** 2).sum(-1).min(1)
    return out.reshape(feature.shape)


@pytest.mark.parametrize("shape, density, spacing", [
    ((24, 40, 44), 0.004, (1.5, 1.0, 0.8)),
    ((40, 33, 50), 0.02, (0.7, 2.0, 1.1)),
    ((12, 60, 9), 0.5, (1.0, 1.0, 1.0)),        # dense: many lanes all feature
])
def test_squared_edt_and_feature_transform_equal_brute_force(shape, density, spacing, monkeypatch):
    monkeypatch.setattr(edt, "MIN_CHUNK_ELEMENTS", 1024)     # many chunks, of different lanes
    assert np.prod(shape) > 4 * edt._chunk_elements(shape)
    rng = np.random.default_rng(7)
    f = rng.random(shape) < density
    f[3] = False                                # a slab without features: lanes with none yet
    f[:, :, 5] = True if density > 0.1 else f[:, :, 5]
    sp = np.asarray(spacing)
    ref = _brute(f, sp)
    d, nearest = edt.squared_edt(f, sp, return_nearest=True)
    np.testing.assert_allclose(d, ref, rtol=2e-6, atol=1e-5)
    assert f.reshape(-1)[nearest].all()                      # the nearest is a feature voxel...
    here = np.stack(np.indices(shape), -1)
    dn = (((np.stack(np.unravel_index(nearest, shape), -1) - here) * sp) ** 2).sum(-1)
    np.testing.assert_allclose(dn, ref, rtol=2e-6, atol=1e-5)   # ...at that distance (ties free)
    d2, rank = edt.squared_edt(f, sp, return_nearest="rank")
    np.testing.assert_array_equal(np.flatnonzero(f)[rank], nearest)
    np.testing.assert_array_equal(d2, d)


def test_envelope_pass_is_the_lower_envelope_of_parabolas():
    rng = np.random.default_rng(1)
    n, lanes = 90, 300
    g = np.where(rng.random((n, lanes)) < 0.15, rng.random((n, lanes)) * 400, edt.BIG).astype(np.float32)
    g[0, :100] = edt.BIG                        # no feature at the first position
    labels = np.arange(n * lanes, dtype=np.int32).reshape(n, lanes)
    d, lab = edt.envelope_pass(g.copy(), labels)
    q, p = np.arange(n)[:, None, None], np.arange(n)[None, :, None]
    cost = (q - p) ** 2 + g[None].astype(np.float64)          # (q, p, lane)
    ref = cost.min(axis=1)
    finite = ref < 1e29
    np.testing.assert_allclose(d[finite], ref[finite], rtol=1e-6)
    assert np.all(d[~finite] >= 1e29)
    chosen = lab // lanes                                     # the position each q took
    got = np.take_along_axis(cost, chosen[:, None, :], axis=1)[:, 0]
    np.testing.assert_allclose(got[finite], ref[finite], rtol=1e-6)
