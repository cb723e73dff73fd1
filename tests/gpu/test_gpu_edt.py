"""The GPU distance transform's line pass (shaders/gpu_edt.py) gives core/edt.py's distances,
and GLSL renders stay right after such a pass was freed."""
import gc

import numpy as np
import trimesh

from volumina.core import distance, edt, raycast
from volumina.core.camera import Camera
from volumina.core.io.phantom import ct_head_phantom
from volumina.core.transfer import preset
from volumina.core.volume import Volume
from volumina.shaders.gpu_edt import GPULinePass
from volumina.shaders.gpu_raycast import GPURayCaster


def test_gpu_line_pass_gives_the_same_distances(bl):
    """Blender's compute-shader pass (shaders/gpu_edt.py) against the NumPy one: the same
    squared distances, the same nearest voxels up to ties, for iso-surfaces and meshes."""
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
        ref = raycast.render(head, cam, 64, 64, tf=preset("ct-bone"), **kw).image
        assert np.abs(img - ref).max() < 3e-3, kw
