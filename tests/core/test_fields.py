"""Derived fields (thesis 3.1.3-3.1.5) against analytic cases."""
import numpy as np
import pytest

from volumina.core import distance, fields
from volumina.core.errors import ParameterError
from volumina.core.volume import Volume


def grid(shape, spacing=(1.0, 1.0, 1.0)):
    z, y, x = np.meshgrid(*[np.arange(n) * s for n, s in zip(shape, spacing)], indexing="ij")
    return z, y, x


@pytest.mark.parametrize("method", ["central", "sobel27"])
def test_gradient_of_a_linear_ramp_is_exact_with_anisotropic_spacing(method):
    sp = (3.0, 2.0, 0.5)
    z, y, x = grid((12, 14, 16), sp)
    f = (0.7 * z - 1.5 * y + 4.0 * x).astype(np.float32)
    g = fields.gradient(f, sp, method, "mm")[:, 1:-1, 1:-1, 1:-1]
    assert np.allclose(g[0], 0.7, atol=1e-4) and np.allclose(g[1], -1.5, atol=1e-4)
    assert np.allclose(g[2], 4.0, atol=1e-3)
    gv = fields.gradient(f, sp, method, "voxel")[:, 1:-1, 1:-1, 1:-1]
    assert np.allclose(gv[0], 0.7 * 3.0, atol=1e-3) and np.allclose(gv[2], 4.0 * 0.5, atol=1e-3)
    mag = fields.gradient_magnitude(f, sp, method)[1:-1, 1:-1, 1:-1]
    assert np.allclose(mag, np.sqrt(0.7**2 + 1.5**2 + 4.0**2), atol=1e-3)


def test_slab_boundaries_do_not_show():
    """A volume bigger than one slab gives the same gradient as computing it whole."""
    f = np.random.default_rng(0).random((70, 64, 64)).astype(np.float32)
    old = fields.SLAB_BYTES
    try:
        fields.SLAB_BYTES = 64 * 64 * 4 * 8 * 3   # force minimum-height slabs (several per volume)
        small = fields.gradient(f, method="sobel27")
        mag = fields.gradient_magnitude(f)
        kap = fields.curvature(f)
    finally:
        fields.SLAB_BYTES = old
    assert np.array_equal(small, fields.gradient(f, method="sobel27"))
    assert np.allclose(mag, fields.gradient_magnitude(f))
    assert np.allclose(kap, fields.curvature(f), atol=1e-6)


def test_27_neighbour_gradient_is_more_accurate_on_a_noisy_sphere():
    z, y, x = grid((40, 40, 40))
    c = 19.5
    d = np.stack([z - c, y - c, x - c])
    r = np.sqrt((d**2).sum(0))
    f = (1.0 / (1.0 + np.exp(r - 12.0))).astype(np.float32)
    f += np.random.default_rng(1).normal(0, 0.05, f.shape).astype(np.float32)
    shell = np.abs(r - 12.0) < 1.0
    true_dir = -d / r
    errors = {}
    for method in ("central", "sobel27"):
        n = fields.normalized_gradient(f, method=method)
        cos = np.clip((n * true_dir).sum(0), -1, 1)
        errors[method] = np.degrees(np.arccos(cos[shell])).mean()
    assert errors["sobel27"] < 0.8 * errors["central"], errors


@pytest.mark.parametrize("radius", [6.0, 10.0, 15.0])
def test_curvature_is_one_over_r_on_spheres_and_zero_on_planes(radius):
    z, y, x = grid((40, 42, 44))
    c = np.array([19.3, 20.6, 21.8])
    r = np.sqrt((z - c[0])**2 + (y - c[1])**2 + (x - c[2])**2).astype(np.float32)
    kappa = fields.curvature(r)
    shell = np.abs(r - radius) < 0.5
    assert kappa[shell].mean() == pytest.approx(1 / radius, rel=0.05)
    flat = fields.flatness(r)
    assert flat[shell].mean() < np.sqrt(3) and flat[shell].mean() > 1.5
    plane = (0.3 * z + 0.5 * y - 0.8 * x).astype(np.float32)   # an oblique plane family
    assert fields.curvature(plane)[2:-2, 2:-2, 2:-2].max() < 2e-3
    assert np.allclose(fields.flatness(plane)[2:-2, 2:-2, 2:-2], np.sqrt(3), atol=1e-4)


def test_curvature_in_mm_with_anisotropic_spacing():
    sp = (2.0, 1.0, 1.0)
    z, y, x = grid((30, 50, 50), sp)
    r = np.sqrt((z - 29.0)**2 + (y - 24.5)**2 + (x - 24.5)**2).astype(np.float32)
    kappa = fields.curvature(r, sp, units="mm")
    shell = np.abs(r - 16.0) < 0.5
    assert kappa[shell].mean() == pytest.approx(1 / 16.0, rel=0.08)


def test_distance_to_point_and_plane():
    vol = Volume(data=np.zeros((6, 7, 8), np.float32), spacing=(2.0, 1.0, 0.5),
                 origin=(10.0, 20.0, 30.0))
    p = np.array([11.0, 22.0, 33.0])
    d = distance.distance_to_point(vol, p)
    w = (vol.index_to_world() @ np.array([5, 6, 7, 1.0]))[:3]
    assert d[5, 6, 7] == pytest.approx(np.linalg.norm(w - p), rel=1e-6)
    s = distance.distance_to_plane(vol, p, (0.0, 0.0, 2.0))
    assert s[5, 0, 0] == pytest.approx(30.0 + 5 * 2.0 - 33.0)
    assert s[0, 0, 0] < 0 < s[5, 0, 0]
    with pytest.raises(ParameterError):
        distance.distance_to_plane(vol, p, (0, 0, 0))


@pytest.mark.parametrize("kind", ["point", "plane", "box"])
def test_distance_in_an_empty_frame_equals_the_frame_coordinates(kind):
    """Live distances (cutters, lenses) measured in a rotated, scaled and moved frame, as
    the shader measures them: against the frame coordinates of each voxel centre."""
    vol = Volume(data=np.zeros((6, 7, 8), np.float32), spacing=(1.5, 1.0, 0.8), origin=(3.0, -2.0, 5.0))
    a = 0.4
    rot = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1.0]])
    frame = np.eye(4)
    frame[:3, :3] = np.diag([0.5, 2.0, 1.0]) @ rot          # world -> frame: turned and scaled
    frame[:3, 3] = (-1.0, 4.0, -6.0)
    d = distance.distance_in_frame(vol, frame, kind, scale=0.25)
    idx = np.stack(np.meshgrid(*[np.arange(n) for n in vol.shape], indexing="ij"), -1).reshape(-1, 3)
    world = np.c_[idx, np.ones(len(idx))] @ vol.index_to_world().T
    p = world @ frame.T
    expected = {"point": np.linalg.norm(p[:, :3], axis=1), "plane": p[:, 2],
                "box": np.abs(p[:, :3]).max(axis=1)}[kind] / 0.25
    np.testing.assert_allclose(d.reshape(-1), expected, rtol=1e-5, atol=1e-4)
    with pytest.raises(ParameterError, match="unknown live distance"):
        distance.distance_in_frame(vol, frame, "cone")


def test_squared_edt_equals_brute_force():
    f = np.random.default_rng(2).random((9, 10, 11)) > 0.9
    sp = np.array([1.5, 1.0, 0.8])
    e = distance.squared_edt(f, sp)
    idx = np.argwhere(np.ones_like(f)) * sp
    pts = np.argwhere(f) * sp
    brute = ((idx[:, None] - pts[None]) ** 2).sum(-1).min(1).reshape(f.shape)
    assert np.allclose(e, brute, atol=1e-9)


def _ball(spacing, radius, profile):
    """A ball of ``radius`` mm off the grid's voxel centres: the data (``profile`` of the
    distance r to its centre), the iso value on its surface, the signed distance to that
    surface (negative inside, as distance_to_isosurface) and the centre's voxel."""
    sp = np.asarray(spacing, float)
    shape = (30, 34, 38)
    z, y, x = grid(shape, sp)
    c = np.array([15.3, 17.1, 18.8]) * sp
    r = np.sqrt((z - c[0]) ** 2 + (y - c[1]) ** 2 + (x - c[2]) ** 2)
    data, iso = {"linear": (radius - r, 0.0), "smooth": (np.tanh((radius - r) / 1.5), 0.0),
                 "binary": ((r <= radius) * 1000.0, 500.0)}[profile]
    return Volume(data=data.astype(np.float32), spacing=tuple(sp)), iso, r - radius, np.round(c / sp).astype(int)


ANISOTROPIC = [(1.0, 1.0, 1.0), (1.5, 1.0, 1.0), (1.0, 1.0, 2.0), (0.8, 1.3, 1.0)]


@pytest.mark.parametrize("spacing", ANISOTROPIC)
@pytest.mark.parametrize("profile", ["linear", "smooth"])
@pytest.mark.parametrize("radius", [6.0, 11.0])
def test_distance_to_isosurface_is_sub_voxel_on_anisotropic_spheres(spacing, profile, radius):
    vol, iso, truth, centre = _ball(spacing, radius, profile)
    err = np.abs(distance.distance_to_isosurface(vol, iso) - truth)
    sp = np.asarray(spacing)
    # measured along each grid axis through the centre: within half that axis's spacing
    # (placing the surface at voxel centres misses it: 0.94 mm off at 1.5 mm)
    for axis in range(3):
        line = list(centre)
        line[axis] = slice(None)
        assert err[tuple(line)].max() <= 0.5 * sp[axis], axis
    assert err.max() <= 0.5 * sp.max()
    assert err.mean() <= 0.15 * sp.min()          # sub-voxel: the binary placement's was ~0.25


def test_distance_to_isosurface_does_not_depend_on_the_grids_orientation():
    """The same voxels placed in a turned, moved frame (an oblique acquisition) measure the
    same distances: discs, normals and points live in the study's world frame."""
    vol, iso, _, _ = _ball((1.5, 1.0, 0.8), 7.0, "smooth")
    rot, _ = np.linalg.qr(np.random.default_rng(5).normal(size=(3, 3)))
    turned = Volume(data=vol.data, spacing=vol.spacing, origin=(12.0, -40.0, 7.5), direction=rot)
    np.testing.assert_allclose(distance.distance_to_isosurface(turned, iso),
                               distance.distance_to_isosurface(vol, iso), atol=1e-4)


@pytest.mark.parametrize("spacing", ANISOTROPIC)
def test_distance_to_a_binary_mask_is_within_its_voxels(spacing):
    """A step edge places the surface only to within a voxel: halfway between centres."""
    vol, iso, truth, _ = _ball(spacing, 8.0, "binary")
    err = np.abs(distance.distance_to_isosurface(vol, iso) - truth)
    assert err.max() <= 0.75 * max(spacing)
    assert err.mean() <= 0.3 * max(spacing)


@pytest.mark.parametrize("spacing", [(1.0, 1.0, 1.0), (1.5, 1.0, 1.0), (1.0, 1.0, 2.0)])
def test_distance_to_a_planar_isosurface_is_exact_at_it(spacing):
    """Linear data: the surface is a plane, found exactly next to it; farther away within
    a small fraction of a voxel wherever the nearest point of the plane is on the grid."""
    shape = (20, 22, 24)
    sp = np.asarray(spacing)
    z, y, x = grid(shape, sp)
    n = np.array([0.3, -0.5, 0.81]) / np.linalg.norm([0.3, -0.5, 0.81])
    signed = z * n[0] + y * n[1] + x * n[2] - 14.2
    vol = Volume(data=(3.0 * signed + 100.0).astype(np.float32), spacing=spacing)
    err = np.abs(distance.distance_to_isosurface(vol, 100.0) + signed)
    foot = np.stack([z, y, x], -1) - signed[..., None] * n
    on_grid = np.all((foot >= 0) & (foot <= (np.array(shape) - 1) * sp), axis=-1)
    assert err[np.abs(signed) < 0.5 * sp.min()].max() < 0.03 * sp.min()
    assert err[on_grid].max() <= 0.15 * sp.max()


def test_distance_to_isosurface_refuses_an_iso_value_outside_the_data():
    vol, _, _, _ = _ball((1.0, 1.0, 1.0), 6.0, "linear")
    with pytest.raises(ParameterError, match="does not cross"):
        distance.distance_to_isosurface(vol, 1e6)


@pytest.mark.parametrize("direction", [(1.0, 0.0, 0.0), (1.0, 0.3, 0.2)])
def test_visibility_behind_an_opaque_wall_is_zero_and_in_front_is_own_opacity(direction):
    d = np.zeros((20, 24, 40), np.float32)
    d[:, :, 18:22] = 2.0          # an opaque wall across x
    d[:, :, 5:8] = 1.0            # a translucent layer in front of it (seen from -x)
    d[:, :, 30:33] = 1.0          # the same layer behind it
    opacity = lambda v: np.where(v > 1.5, 0.999, np.where(v > 0.5, 0.1, 0.0))  # noqa: E731
    vis = fields.visibility(Volume(data=d), opacity, direction)
    front, behind = vis[5:15, 8:16, 5], vis[5:15, 8:16, 31]
    assert front.mean() == pytest.approx(0.1, rel=0.15)         # nothing in front: a_v
    assert vis[5:15, 8:16, 7].mean() < front.mean()              # partly hidden by the layer
    assert behind.max() < 1e-3
    assert vis[:, :, 0:4].max() == 0.0                           # empty voxels are invisible


def test_visibility_table_for_integer_data_matches_direct_evaluation():
    rng = np.random.default_rng(4)
    data = rng.integers(-1000, 2000, (12, 14, 16)).astype(np.int16)
    from volumina.core.transfer import preset
    op = preset("ct-bone").opacity
    a = fields.visibility(Volume(data=data), op, (0.2, -1.0, 0.4))
    b = fields.visibility(Volume(data=data.astype(np.float32)), op, (0.2, -1.0, 0.4))
    assert np.allclose(a, b, atol=1e-6)


def test_world_normals_point_up_the_gradient_in_world_axes():
    """A ramp along world x on a grid whose array axes are permuted and sheared."""
    from volumina.core.derived import compute_fields
    direction = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [1.0, 0.2, 0.0]])   # columns: z, y, x axes
    direction /= np.linalg.norm(direction, axis=0)
    vol = Volume(data=np.zeros((12, 13, 14), np.float32), spacing=(2.0, 1.0, 1.5), direction=direction)
    m = vol.index_to_world()
    idx = np.indices(vol.shape).reshape(3, -1)
    world = (m[:3, :3] @ idx + m[:3, 3:]).reshape(3, *vol.shape)
    vol.data[...] = 3.0 * world[0] - 1.0 * world[2]           # grad = (3, 0, -1) in world
    n = compute_fields(vol, ["normal"])["normal"]
    expect = np.array([3.0, 0.0, -1.0]) / np.sqrt(10.0)
    inner = n[:, 2:-2, 2:-2, 2:-2].reshape(3, -1)
    assert np.allclose(inner, expect[:, None], atol=1e-5)
    assert np.allclose(np.linalg.norm(inner, axis=0), 1.0, atol=1e-6)
