"""Distance to a triangle mesh (core/distance.distance_to_mesh), against brute force over
every triangle (trimesh's point-triangle closest point) and against an analytic box."""
import numpy as np
import pytest
import trimesh
from trimesh.triangles import closest_point

from volumina.core import distance
from volumina.core.errors import ParameterError
from volumina.core.volume import Volume


def _voxel_centres(vol, idx):
    return np.c_[idx, np.ones(len(idx))] @ vol.index_to_world()[:3].T


def test_sphere_mesh_matches_brute_force_within_half_a_voxel():
    vol = Volume(data=np.zeros((40, 44, 48), np.float32), spacing=(1.5, 1.0, 0.8),
                 origin=(-30.0, -22.0, -19.0))
    c = np.array([-11.0, 1.0, 12.5])
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=12.0)
    d = distance.distance_to_mesh(vol, sphere.vertices + c, sphere.faces)
    rng = np.random.default_rng(0)
    idx = np.argwhere(np.ones(vol.shape, bool))
    idx = idx[rng.choice(len(idx), 2000, replace=False)]
    pts = _voxel_centres(vol, idx)
    best, nearest = np.full(len(pts), np.inf), np.zeros_like(pts)
    for tri in sphere.triangles + c:
        cp = closest_point(np.repeat(tri[None], len(pts), 0), pts)
        dd = np.linalg.norm(pts - cp, axis=1)
        closer = dd < best
        best[closer], nearest[closer] = dd[closer], cp[closer]
    inside = ((pts - nearest) * (nearest - c)).sum(axis=1) < 0       # convex: outward normal
    ref = np.where(inside, -best, best)
    got = d[tuple(idx.T)]
    assert np.all(np.sign(got) == np.sign(ref))
    err = np.abs(got - ref)
    assert err.max() <= 0.5 * min(vol.spacing)          # measured: 0.32 mm, voxels 0.8-1.5 mm
    near = best < 1.5 * max(vol.spacing)                # exact in the band next to the surface
    assert err[near].max() < 1e-4


def test_box_with_large_faces_gives_the_analytic_box_distance():
    vol = Volume(data=np.zeros((30, 30, 30), np.float32), spacing=(1.0, 1.0, 1.0))
    half = np.array([6.0, 9.0, 4.0])
    centre = np.array([14.2, 15.1, 13.7])
    box = trimesh.creation.box(extents=2 * half)             # 12 triangles across the grid
    d = distance.distance_to_mesh(vol, box.vertices + centre, box.faces)
    pts = _voxel_centres(vol, np.argwhere(np.ones(vol.shape, bool))).reshape(*vol.shape, 3)
    q = np.abs(pts - centre) - half
    outside = np.linalg.norm(np.maximum(q, 0), axis=-1)
    ref = outside + np.minimum(q.max(axis=-1), 0)            # signed box distance
    assert np.abs(d - ref).max() <= 0.5
    assert np.sign(d[15, 15, 14]) < 0 < d[0, 0, 0]


def test_unsigned_distance_of_an_open_mesh_and_errors():
    vol = Volume(data=np.zeros((10, 10, 10), np.float32))
    square = np.array([[2.0, 2, 5], [8, 2, 5], [8, 8, 5], [2, 8, 5]])
    faces = np.array([[0, 1, 2], [0, 2, 3]])
    with pytest.raises(ParameterError, match="not closed"):
        distance.distance_to_mesh(vol, square, faces)
    d = distance.distance_to_mesh(vol, square, faces, signed=False)
    world_z = _voxel_centres(vol, np.array([[9, 5, 5]]))[0]   # above the square's middle
    assert d[9, 5, 5] == pytest.approx(np.linalg.norm(world_z - [world_z[0], world_z[1], 5.0]), abs=1e-4)
    with pytest.raises(ParameterError, match="only 4"):
        distance.distance_to_mesh(vol, square, np.array([[0, 1, 7]]), signed=False)
    with pytest.raises(ParameterError, match="NaN"):
        distance.distance_to_mesh(vol, square * np.nan, faces, signed=False)
    with pytest.raises(ParameterError, match="placed in the study"):
        distance.distance_to_mesh(vol, square + 1000.0, faces, signed=False)


def test_gpu_line_pass_gives_the_same_distances(bl):
    """Blender's compute-shader pass (shaders/gpu_edt.py) against the NumPy one: the same
    squared distances, the same nearest voxels up to ties, for iso-surfaces and meshes."""
    from volumina.core import edt
    from volumina.shaders.gpu_edt import GPULinePass
    lp = GPULinePass()
    rng = np.random.default_rng(4)
    feat = rng.uniform(size=(21, 34, 18)) < 0.02
    sp = np.array([1.5, 1.0, 0.8])
    a, na = edt.squared_edt(feat, sp, True)
    b, nb = edt.squared_edt(feat, sp, True, line_pass=lp)
    np.testing.assert_allclose(a, b, rtol=1e-6)                    # float32 rounding only
    here = np.stack(np.indices(feat.shape), axis=-1)

    def dist(n):
        return (((np.stack(np.unravel_index(n, feat.shape), axis=-1) - here) * sp) ** 2).sum(-1)
    np.testing.assert_allclose(dist(na), dist(nb), rtol=1e-6)      # ties may pick another voxel
    vol = Volume(np.zeros((24, 24, 24), np.float32))
    ball = trimesh.creation.icosphere(subdivisions=3, radius=7.0)
    v = np.asarray(ball.vertices) + 11.5
    np.testing.assert_allclose(distance.distance_to_mesh(vol, v, ball.faces, line_pass=lp),
                               distance.distance_to_mesh(vol, v, ball.faces), atol=1e-5)
    iso = Volume(np.where(rng.uniform(size=(20, 24, 28)) < 0.3, 500.0, 0.0).astype(np.float32), spacing=(2, 1, 1))
    np.testing.assert_allclose(distance.distance_to_isosurface(iso, 250.0, line_pass=lp),
                               distance.distance_to_isosurface(iso, 250.0), atol=1e-5)


def test_glsl_renders_stay_right_after_a_gpu_line_pass_is_freed(bl):
    """A freed compute shader once spoilt later GLSL renders (a post-classified render, then
    a pre-classified one, came out wrong: max error 1.0). shaders/gpu_edt.py now keeps its
    compiled passes for the process; both renders must match the NumPy reference."""
    import gc
    from volumina.core import edt
    from volumina.core import raycast as R
    from volumina.core.camera import Camera
    from volumina.core.io.phantom import ct_head_phantom
    from volumina.core.transfer import preset
    from volumina.shaders.gpu_edt import GPULinePass
    from volumina.shaders.gpu_raycast import GPURayCaster
    lp = GPULinePass()
    feat = np.random.default_rng(4).uniform(size=(21, 34, 18)) < 0.02
    edt.squared_edt(feat, (1.5, 1.0, 0.8), True, line_pass=lp)
    vol = Volume(np.zeros((24, 24, 24), np.float32))
    ball = trimesh.creation.icosphere(subdivisions=3, radius=7.0)
    distance.distance_to_mesh(vol, np.asarray(ball.vertices) + 11.5, ball.faces, line_pass=lp)
    del lp
    gc.collect()
    head = ct_head_phantom(64)
    cam = Camera.look_at((0, -600, 0), (0, 0, 0), up=(0, 0, 1), scale_mm=260.0)
    for kw in ({}, {"classification": "pre"}):
        img = GPURayCaster(head, tf=preset("ct-bone"), **kw).render(cam, 64, 64)
        ref = R.render(head, cam, 64, 64, tf=preset("ct-bone"), **kw).image
        assert np.abs(img - ref).max() < 3e-3, kw
