"""The NumPy reference ray caster against analytic solutions of the volume rendering
integral (Eq. 2.13-2.15), and its speed-ups against itself."""
import itertools
import math

import numpy as np
import pytest

from volumina.core import fields as field_math
from volumina.core import raycast
from volumina.core.camera import Camera
from volumina.core.cast_settings import Outline, Shading
from volumina.core.empty_space import empty_reach
from volumina.core.errors import ParameterError
from volumina.core.io.phantom import ct_head_phantom
from volumina.core.transfer import TransferFunction1D as TF
from volumina.core.transfer import preset
from volumina.core.volume import Volume

WHITE = [(0, (1, 1, 1)), (1, (1, 1, 1))]


def constant_tf(alpha, color=(1, 1, 1), lo=-1e3, hi=1e3):
    return TF([(lo, alpha), (hi, alpha)], [(lo, color), (hi, color)])


def close(actual, desired, rtol=1e-5):
    np.testing.assert_allclose(actual, np.broadcast_to(desired, np.shape(actual)), rtol=rtol)


def top_camera(volume, width_mm, **kw):
    lo, hi = volume.world_extent()
    c = (lo + hi) / 2
    return Camera.look_at(c + [0, 0, 400], c, up=(0, 1, 0), scale_mm=width_mm, **kw)


def test_constant_slab_matches_exp_minus_sigma_l_for_every_model():
    v = Volume(np.ones((40, 8, 8), np.float32), spacing=(1.5, 1.0, 1.0))  # 60 mm along z
    alpha, c, bg = 0.05, np.array([1.0, 0.5, 0.25]), np.array([0.2, 0.3, 0.4])
    tf = constant_tf(alpha, tuple(c))
    sigma, length = -math.log(1 - alpha), 60.0
    t = math.exp(-sigma * length)
    cam = top_camera(v, 6.0)
    for step in (7.9, 2.0, 1.0, 0.37, 0.1):
        ea = raycast.render(v, cam, 4, 4, tf=tf, step_voxels=step, background=tuple(bg)).image
        ab = raycast.render(v, cam, 4, 4, tf=tf, step_voxels=step, model="absorption", background=tuple(bg)).image
        em = raycast.render(v, cam, 4, 4, tf=tf, step_voxels=step, model="emission", background=tuple(bg)).image
        # emission-absorption and absorption are exact for a constant medium at any step
        close(ea[..., :3], c * (1 - t) + bg * t)
        close(ea[..., 3], 1 - t)
        close(ab[..., :3], bg * t)
        # emission only (Eq. 2.13 with k = 0): c sigma L, exact at any step too
        close(em[..., :3], c * sigma * length + bg)


def antialiased_sphere(n=48, radius=18.0, supersample=4):
    g = (np.arange(n * supersample) + 0.5) / supersample - 0.5 - (n - 1) / 2
    z, y, x = np.meshgrid(g, g, g, indexing="ij", sparse=True)
    inside = (z * z + y * y + x * x <= radius * radius).astype(np.float32)
    s = supersample
    frac = inside.reshape(n, s, n, s, n, s).mean(axis=(1, 3, 5))
    return Volume(frac, origin=-(n - 1) / 2 * np.ones(3))


def test_sphere_matches_analytic_chords_and_converges():
    """Constant extinction sigma inside a sphere of radius R: T = exp(-sigma 2 sqrt(R^2 - b^2))."""
    radius = 18.0
    v = antialiased_sphere(radius=radius)
    tf = TF([(0, 0), (1, 1e-3)], WHITE)
    scale = 50.0
    sigma = -math.log(1 - 1e-3) * scale  # opacity 1e-3 f: extinction linear in f to 5e-4
    cam = top_camera(v, 48.0)
    o, _ = cam.rays(48, 48)
    b = np.hypot(*(o[:, :2] - 0).T).reshape(48, 48)
    chord = 2 * np.sqrt(np.clip(radius ** 2 - b ** 2, 0, None))
    inner = b < 0.8 * radius
    fine = {}
    for model, bg in (("emission-absorption", 0.0), ("absorption", 1.0)):
        want = np.exp(-sigma * chord) if model == "absorption" else 1 - np.exp(-sigma * chord)
        images = {s: raycast.render(v, cam, 48, 48, tf=tf, opacity_scale=scale, step_voxels=s, model=model,
                              background=(bg,) * 3).image[..., 0] for s in (2.0, 1.0, 0.5, 0.05)}
        rel = np.abs(images[0.05] - want)[inner] / want[inner]
        assert rel.max() < 0.01, (model, rel.max())
        diffs = [np.abs(images[s] - images[0.05]).max() for s in (2.0, 1.0, 0.5)]
        assert diffs[0] > diffs[1] > diffs[2], diffs
        fine[model] = images[0.05]
    # same medium: emission-absorption with white color = 1 - absorption transmittance
    np.testing.assert_allclose(fine["emission-absorption"], 1 - fine["absorption"], atol=1e-5)


def test_perspective_rays_cross_a_slab_along_their_slant():
    v = Volume(np.ones((10, 200, 200), np.float32))          # 10 mm thick, 200 mm wide
    alpha = 0.1
    cam = top_camera(v, 1.0, projection="perspective", fov=math.radians(20))  # all in the slab
    origins, dirs = cam.rays(16, 16)
    img = raycast.render(v, cam, 16, 16, tf=constant_tf(alpha)).image
    cos = np.abs(dirs[:, 2]).reshape(16, 16)
    want = 1 - np.exp(math.log(1 - alpha) * 10.0 / cos)
    np.testing.assert_allclose(img[..., 3], want, rtol=1e-5)
    assert cos.min() < 0.98   # the corner rays really are slanted


def test_early_termination_and_empty_space_skipping_change_work_not_image():
    head = ct_head_phantom(128)
    cam = Camera.look_at((0, -600, 0), (0, 0, 0), up=(0, 0, 1), scale_mm=260)
    tf = preset("ct-aaa")      # only bone is visible: skin, fat and brain are empty space
    full = raycast.render(head, cam, 48, 48, tf=tf, early_termination=None, skip_empty=False)
    ess = raycast.render(head, cam, 48, 48, tf=tf, early_termination=None, skip_empty=True)
    both = raycast.render(head, cam, 48, 48, tf=tf)
    assert full.samples == full.positions
    assert np.abs(ess.image - full.image).max() < 1e-6     # skipping is exact
    assert ess.samples < 0.8 * full.samples
    assert np.abs(both.image - full.image).max() <= 1e-3   # bounded by the termination threshold
    assert both.positions < 0.8 * full.positions


@pytest.mark.parametrize("density", [0.002, 0.05, 0.0])
def test_empty_reach_is_the_edge_of_the_empty_cube_ahead_in_each_octant(density):
    """Per block, the largest cube of empty blocks with the block at a corner, extending the
    way the octant heads: by brute force, the Chebyshev distance to the nearest visible block
    lying ahead along every axis at once."""
    visible = np.random.default_rng(4).random((7, 11, 13)) < density
    cells = np.argwhere(np.ones_like(visible))
    seen = np.argwhere(visible)
    for signs in itertools.product((1, -1), repeat=3):
        reach = empty_reach(visible, signs)
        if not visible.any():
            assert np.all(reach == 14)                   # nothing ahead: past the grid's size
            continue
        offset = (seen[None] - cells[:, None]) * np.array(signs)       # cell -> visible, octant-wise
        dist = np.where((offset >= 0).all(axis=2), offset.max(axis=2), 14).min(axis=1)
        np.testing.assert_array_equal(reach, dist.reshape(visible.shape))
    with pytest.raises(ValueError, match="signs"):
        empty_reach(visible, (1, 0, 1))


def test_post_classification_shows_a_thin_peak_that_pre_classification_misses():
    """Fig. 3.2: a ramp 0..100 in steps of 10 per voxel and an opacity peak at 55 +- 2 that
    no voxel value reaches. Post-classification finds it between the voxels."""
    x = np.arange(11, dtype=np.float32) * 10
    v = Volume(np.broadcast_to(x, (6, 6, 11)).copy())
    tf = TF([(0, 0), (52, 0), (55, 0.9), (58, 0), (100, 0)], WHITE[:1] + [(100, (1, 1, 1))])
    cam = top_camera(v, 11.0)
    post = raycast.render(v, cam, 44, 8, tf=tf, step_voxels=0.1).image[..., 3]
    pre = raycast.render(v, cam, 44, 8, tf=tf, step_voxels=0.1, classification="pre").image[..., 3]
    assert pre.max() < 1e-6
    columns = post.max(axis=0)
    assert columns.max() > 0.5
    peak = int(np.argmax(columns))                 # column of world x = 5.5 mm: value 55
    assert abs(peak - 22) <= 1
    assert (columns > 0.05).sum() <= 4             # a thin line, not a band


def test_shading_follows_the_blinn_phong_of_a_tilted_light():
    """A ramp along z has normals along z everywhere; light 60 degrees off the view axis."""
    v = Volume(np.broadcast_to(np.arange(20, dtype=np.float32)[:, None, None], (20, 8, 8)).copy())
    tf = constant_tf(0.2, (0.6, 0.4, 0.2))
    theta = math.radians(60)
    light = (math.sin(theta), 0.0, math.cos(theta))      # camera looks along -z
    s = Shading(ambient=0.1, diffuse=0.9, specular=0.2, shininess=20, light=light)
    cam = top_camera(v, 6.0)
    img = raycast.render(v, cam, 4, 4, tf=tf, model="shaded", shading=s).image
    lit = np.array([0.6, 0.4, 0.2]) * (0.1 + 0.9 * math.cos(theta)) + 0.2 * math.cos(theta / 2) ** 20
    opacity = img[..., 3]
    close(img[..., :3], lit * opacity[..., None], rtol=1e-4)


def smooth_sphere(n=64, radius=22.0):
    g = np.arange(n) - (n - 1) / 2
    z, y, x = np.meshgrid(g, g, g, indexing="ij", sparse=True)
    r = np.sqrt(z * z + y * y + x * x)
    return Volume((100.0 / (1 + np.exp((r - radius) / 1.5))).astype(np.float32),
                  origin=-(n - 1) / 2 * np.ones(3))


def test_outline_ring_width_grows_with_thickness():
    """On a sphere of radius R, |v . n| < mDot with k = 1/R holds exactly on the outer ring
    of width T of its silhouette (mDot^2 = 1 - (1 - T/R)^2)."""
    radius = 22.0
    v = smooth_sphere(radius=radius)
    k = field_math.curvature(v)
    tf = TF([(0, 0), (45, 0), (50, 1), (100, 1)], WHITE)
    cam = top_camera(v, 64.0)
    widths = []
    for t in (2.0, 4.0, 8.0):
        sharp = raycast.render(v, cam, 128, 128, tf=tf, fields={"curvature": k},
                         outline=Outline(t, "sharp"), step_voxels=0.25).image
        smooth = raycast.render(v, cam, 128, 128, tf=tf, fields={"curvature": k},
                          outline=Outline(t, "smooth"), step_voxels=0.25).image
        row = sharp[64, :, 0]
        covered = sharp[64, :, 3] > 0.5
        dark = covered & (row < 0.5)
        widths.append(dark[:64].sum() * 0.5)          # pixels of 0.5 mm, left half
        inside = covered & (sharp[64, :, 3] > 0.99)
        # sharp: outline or surface color; smooth: also the values in between
        mid = lambda im: ((im[..., 0] > 0.1) & (im[..., 0] < 0.9) & (im[..., 3] > 0.99)).sum()  # noqa: E731
        assert mid(smooth) > 3 * max(mid(sharp), 1), (t, mid(smooth), mid(sharp))
        assert inside.sum() > 40
    assert widths[0] < widths[1] < widths[2], widths
    for t, w in zip((2.0, 4.0, 8.0), widths):
        assert abs(w - t) <= 0.35 * t + 0.5, (t, w)


def test_visibility_output_equals_the_baked_visibility_field():
    """Axis-aligned orthographic rays through voxel centres at one-voxel steps sample
    exactly what core.fields.visibility accumulates slice by slice."""
    head = ct_head_phantom(32)
    head = Volume(head.data, spacing=(1, 1, 1), origin=np.zeros(3))
    tf = preset("ct-skin-bone")
    lo, hi = head.world_extent()
    c = (lo + hi) / 2
    cam = Camera.look_at(c + [0, -100, 0], c, up=(0, 0, 1), scale_mm=32.0)
    r = raycast.render(head, cam, 32, 32, tf=tf, visibility=True, early_termination=None,
                 skip_empty=False, lut_size=1 << 16)
    baked = field_math.visibility(head, tf.opacity, cam.forward)
    assert np.abs(r.visibility - baked).max() < 2e-3
    assert baked.max() > 0.1


def test_nearest_trilinear_and_bspline_reconstruction():
    """Trilinear and cubic B-spline reproduce a linear function inside the grid."""
    rng = np.random.default_rng(1)
    z, y, x = np.meshgrid(*[np.arange(10.0)] * 3, indexing="ij")
    f = (2 * z - 3 * y + 0.5 * x + 7).astype(np.float32)
    p = rng.uniform(1.5, 7.5, (200, 3))
    want = 2 * p[:, 0] - 3 * p[:, 1] + 0.5 * p[:, 2] + 7
    for name in ("trilinear", "bspline"):
        got = raycast._sample([f.ravel()], p, f.shape, name)[0]
        np.testing.assert_allclose(got, want, atol=1e-4)
    got = raycast._sample([f.ravel()], p, f.shape, "nearest")[0]
    np.testing.assert_allclose(got, f[tuple(np.rint(p).astype(int).T)])


def test_labels_render_with_their_own_function():
    v = Volume(np.zeros((16, 16, 16), np.float32),
               labels={"core": np.pad(np.ones((4, 4, 4), np.uint8), 6)})
    tree = {"type": "component", "field": "label:core",
            "tf": TF([(0, 0), (0.5, 0), (1, 0.9)], [(0, (1, 0, 0)), (1, (1, 0, 0))]).to_dict()}
    img = raycast.render(v, top_camera(v, 16.0), 16, 16, tree=tree).image
    assert img[8, 8, 3] > 0.9 and img[1, 1, 3] == 0
    assert img[8, 8, 0] > 0.9 and img[8, 8, 1] == 0


@pytest.mark.parametrize("kwargs, message", [
    ({"step_voxels": 0}, "step size"), ({"step_voxels": -1}, "step size"),
    ({"step_voxels": float("nan")}, "step size"), ({"model": "xray"}, "optical model"),
    ({"filter": "cubic"}, "reconstruction"), ({"width": 0}, "empty"),
    ({"width": 20000}, "exceeds"), ({"tree": {"type": "component", "field": "curvature",
                                              "tf": constant_tf(0.1).to_dict()}}, "curvature"),
])
def test_bad_input_is_a_clear_error(kwargs, message):
    v = Volume(np.ones((8, 8, 8), np.float32))
    args = dict(width=8, height=8, tf=constant_tf(0.1))
    if "tree" in kwargs:
        args.pop("tf")
    args.update(kwargs)
    with pytest.raises(ParameterError, match=message):
        raycast.render(v, top_camera(v, 8.0), **args)


def test_camera_inside_or_facing_away_is_a_clear_error():
    v = Volume(np.ones((8, 8, 8), np.float32))
    tf = constant_tf(0.1)
    inside = Camera.look_at((3.5, 3.5, 3.5), (3.5, 3.5, 100), up=(0, 1, 0), projection="perspective")
    with pytest.raises(ParameterError, match="inside the volume"):
        raycast.render(v, inside, 8, 8, tf=tf)
    away = Camera.look_at((3.5, 3.5, 50), (3.5, 3.5, 100), up=(0, 1, 0), scale_mm=8)
    with pytest.raises(ParameterError, match="no camera ray"):
        raycast.render(v, away, 8, 8, tf=tf)
