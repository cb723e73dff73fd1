"""The GLSL ray caster (Blender's gpu module, offscreen) against the NumPy reference and the
analytic slab. Tolerances: the GPU filters in its own float arithmetic and composites in
float32; early termination is tested per step there and per chunk of steps in NumPy (both
bounded by the 1e-3 transmittance threshold)."""
import math
import sys

import numpy as np
import pytest

from volumina.core import fields as field_math
from volumina.core import raycast
from volumina.core import transfer_tree as tt
from volumina.core.camera import Camera
from volumina.core.cast_settings import Outline
from volumina.core.errors import ParameterError
from volumina.core.io.phantom import ct_head_phantom
from volumina.core.transfer import TransferFunction1D as TF
from volumina.core.transfer import preset
from volumina.core.volume import Volume

MAX_DIFF = 3e-3     # largest pixel difference GPU vs NumPy (measured: 1e-3, 3e-5 without
MEAN_DIFF = 3e-4    # early termination); mean (measured: 3e-5)
# Lit and outlined samples use normals, whose direction is ill-conditioned where the
# gradient nearly vanishes (inside the phantom's constant tissues): a few pixels differ more.
MAX_DIFF_NORMALS = 1e-2   # measured: 6.6e-3 on 12 of 16384 values


@pytest.fixture(scope="module")
def gpu_rc(bl):
    from volumina.shaders import gpu_raycast
    return gpu_raycast


@pytest.fixture(scope="module")
def head():
    return ct_head_phantom(64)


def front_camera(scale=260.0, **kw):
    return Camera.look_at((0, -600, 0), (0, 0, 0), up=(0, 0, 1), scale_mm=scale, **kw)


def assert_agree(gpu_img, ref_img, max_diff=MAX_DIFF):
    d = np.abs(gpu_img - ref_img)
    assert d.max() < max_diff and d.mean() < MEAN_DIFF, (d.max(), d.mean())


@pytest.mark.parametrize("kwargs", [
    {}, {"model": "shaded"}, {"model": "absorption", "background": (1.0, 1.0, 1.0)},
    {"model": "emission"}, {"classification": "pre"},
    {"outline": Outline(3.0, "smooth")}, {"outline": Outline(3.0, "sharp")},
])
def test_gpu_matches_the_numpy_reference(gpu_rc, head, kwargs):
    kw = dict(kwargs)
    background = kw.pop("background", (0.0, 0.0, 0.0))
    tf = preset("ct-bone")
    if kw.get("model") == "emission":
        tf = preset("ct-aaa")   # emission only: fewer bright samples
    cam = front_camera()
    caster = gpu_rc.GPURayCaster(head, tf=tf, **kw)
    gpu_img = caster.render(cam, 64, 64, background=background)
    ref = raycast.render(head, cam, 64, 64, tf=tf, background=background, **kw).image
    assert ref[..., 3].max() > 0.5 or kw.get("model") == "emission"
    normals = kw.get("model") == "shaded" or "outline" in kw
    if kw.get("model") == "emission":     # an unbounded sum (c sigma L, far above 1): relative
        scale = np.maximum(np.abs(ref), 1.0)
        assert_agree(gpu_img / scale, ref / scale)
    else:
        assert_agree(gpu_img, ref, MAX_DIFF_NORMALS if normals else MAX_DIFF)


def test_gpu_perspective_and_a_tree_match_the_reference(gpu_rc, head):
    gm = field_math.gradient_magnitude(head)
    tree = {"type": "threshold", "field": "gradient_magnitude", "threshold": 20.0,
            "below": {"type": "component", "field": "scalar", "tf": preset("ct-skin-bone").to_dict()},
            "above": {"type": "sum", "weights": [0.5, 1.0], "inputs": [
                {"type": "component", "field": "scalar", "tf": preset("ct-bone").to_dict()},
                {"type": "component", "field": "gradient_magnitude",
                 "tf": TF([(0, 0), (400, 0.8)], [(0, (0, 0, 1)), (400, (0, 1, 0))]).to_dict()}]}}
    cam = Camera.look_at((300, -500, 100), (0, 0, 0), up=(0, 0, 1), projection="perspective",
                         fov=math.radians(35))
    caster = gpu_rc.GPURayCaster(head, tree=tree, fields={"gradient_magnitude": gm})
    gpu_img = caster.render(cam, 48, 40)
    ref = raycast.render(head, cam, 48, 40, tree=tree, fields={"gradient_magnitude": gm}).image
    assert gpu_img.shape == (40, 48, 4) and ref[..., 3].max() > 0.5
    # the tree's components are 4096-entry look-ups on the GPU, exact functions in NumPy
    d = np.abs(gpu_img - ref)
    assert d.max() < 2e-2 and d.mean() < 1e-3, (d.max(), d.mean())


def test_a_batch_equals_its_images_rendered_one_by_one(gpu_rc, head):
    caster = gpu_rc.GPURayCaster(head, tf=preset("ct-bone"))
    views = [gpu_rc.View(front_camera(), step_voxels=1.0),
             gpu_rc.View(front_camera(200.0), step_voxels=0.5, opacity_scale=0.3),
             gpu_rc.View(Camera.look_at((600, 0, 0), (0, 0, 0), up=(0, 0, 1), scale_mm=260.0),
                         tf=preset("ct-skin-bone"))]
    batch = caster.render_batch(views, 32, 32)
    assert batch.shape == (3, 32, 32, 4)
    for v, img in zip(views, batch):
        single = caster.render(v.camera, 32, 32, step_voxels=v.step_voxels,
                               opacity_scale=v.opacity_scale, tf=v.tf)
        np.testing.assert_allclose(img, single, atol=1e-6)
        ref = raycast.render(head, v.camera, 32, 32, tf=v.tf or preset("ct-bone"),
                       step_voxels=v.step_voxels, opacity_scale=v.opacity_scale).image
        assert_agree(img, ref)
    assert np.abs(batch[0] - batch[1]).max() > 0.1 and np.abs(batch[0] - batch[2]).max() > 0.1


def test_empty_space_jumps_take_the_same_samples_as_marching_every_step(gpu_rc):
    """The long jumps over empty space (blocks holding how far their emptiness reaches)
    skip only samples of zero opacity: the image equals the one marched step by step, from
    the front, obliquely in perspective and from above, with one function per image of a
    batch, on specks scattered in empty space (every jump ends next to one) and on the head."""
    rng = np.random.default_rng(7)
    data = np.zeros((40, 44, 48), np.float32)
    data[tuple(rng.integers(2, 38, (3, 60)) % np.array(data.shape)[:, None])] = 1000.0
    specks = Volume(data=data, spacing=(2.0, 2.0, 2.0))
    tf = TF([(0.0, 0.0), (400.0, 0.0), (600.0, 0.9), (1000.0, 0.9)], [(0.0, (1, 1, 1)), (1000.0, (1, 0.5, 0.2))])
    cams = [Camera.look_at((0, -600, 0), (0, 0, 0), up=(0, 0, 1), scale_mm=110.0),
            Camera.look_at((420, -380, 260), (0, 0, 0), up=(0, 0, 1), projection="perspective", fov=0.3),
            Camera.look_at((0, 0, 700), (0, 0, 0), up=(0, 1, 0), scale_mm=100.0),
            Camera.look_at((-380, 420, -260), (0, 0, 0), up=(0, 0, 1), scale_mm=100.0),   # every axis descending
            Camera.look_at((8, -5, -62), (0, 0, 0), up=(0, 1, 0), projection="perspective", fov=1.6)]  # all octants
    for volume, views in ((specks, [gpu_rc.View(c, step_voxels=s) for c, s in zip(cams, (1.0, 0.6, 1.3, 0.9, 1.0))]),
                          (ct_head_phantom(64), [gpu_rc.View(front_camera()),
                                                 gpu_rc.View(cams[1], tf=preset("ct-skin-bone"))])):
        kw = dict(tf=tf if volume is specks else preset("ct-aaa"), model="shaded", early_termination=None)
        jumping = gpu_rc.GPURayCaster(volume, skip_empty=True, **kw).render_batch(views, 64, 64)
        marching = gpu_rc.GPURayCaster(volume, skip_empty=False, **kw).render_batch(views, 64, 64)
        np.testing.assert_allclose(jumping, marching, atol=1e-6)
        assert all(img[..., 3].max() > 0.3 for img in jumping)      # something is seen in each


def test_a_batch_of_many_functions_keeps_its_tables_within_a_3d_texture(gpu_rc):
    """A stability map renders one image per transfer function: 60 functions seen from the
    front (four tables each: the view's x and z are 0) are 240 tables of 16 block layers,
    deeper than a 3D texture may be (2048 on llvmpipe, which reports 16384 for 2D ones): the
    batch is drawn in parts, each image as marched step by step."""
    head = ct_head_phantom(64)
    base = preset("ct-bone")
    tfs = [TF([(x + 4 * k, a) for x, a in base.opacity_points], base.color_stops) for k in range(60)]
    views = [gpu_rc.View(front_camera(), tf=tf) for tf in tfs]
    caster = gpu_rc.GPURayCaster(head, tf=base, model="shaded")
    batch = caster.render_batch(views, 16, 16)
    marching = gpu_rc.GPURayCaster(head, tf=base, model="shaded", skip_empty=False).render_batch(views, 16, 16)
    np.testing.assert_allclose(batch, marching, atol=1e-6)
    assert np.abs(batch[0] - batch[-1]).max() > 0.01          # the functions differ in what they show


def test_a_batch_whose_empty_space_tables_overflow_a_texture_is_drawn_in_parts(gpu_rc):
    """Each transfer function and octant of a batch needs its own empty-reach table, and one
    texture holds only so many: more are drawn in several passes (a view needing more than a
    texture holds marches the rest), each image as marched step by step."""
    head = ct_head_phantom(48)
    caster = gpu_rc.GPURayCaster(head, tf=preset("ct-bone"), model="shaded")
    caster.max_reach_tables = 3                # the front view alone needs four: x and z are 0
    tfs = [preset(name) for name in ("ct-bone", "ct-skin-bone", "ct-aaa")]
    cams = [front_camera(), Camera.look_at((300, 260, -200), (0, 0, 0), up=(0, 0, 1), projection="perspective",
                                           fov=0.5)]
    views = [gpu_rc.View(c, tf=tf) for tf in tfs for c in cams]
    keys = [caster._reach_keys(v, 32, 32) for v in views]
    assert len(list(caster._groups(keys, len(views)))) >= 3                       # drawn in three passes at least
    batch = caster.render_batch(views, 32, 32)
    marching = gpu_rc.GPURayCaster(head, tf=preset("ct-bone"), model="shaded", skip_empty=False)
    np.testing.assert_allclose(batch, marching.render_batch(views, 32, 32), atol=1e-6)


def test_gpu_slab_matches_exp_minus_sigma_l(gpu_rc):
    v = Volume(np.ones((40, 8, 8), np.float32), spacing=(1.5, 1.0, 1.0))
    alpha = 0.05
    tf = TF([(0, alpha), (2, alpha)], [(0, (1, 0.5, 0.25)), (2, (1, 0.5, 0.25))])
    lo, hi = v.world_extent()
    c = (lo + hi) / 2
    cam = Camera.look_at(c + [0, 0, 300], c, up=(0, 1, 0), scale_mm=6.0)
    t = math.exp(math.log(1 - alpha) * 60.0)
    for model, want in (("emission-absorption", 1 - t), ("absorption", t)):
        img = gpu_rc.GPURayCaster(v, tf=tf, model=model).render(cam, 4, 4, step_voxels=0.37,
                                                               background=(1.0, 1.0, 1.0))
        np.testing.assert_allclose(img[..., 0], want + (t if model != "absorption" else 0), rtol=2e-5)


def test_gpu_bad_input_is_a_clear_error(gpu_rc, head):
    caster = gpu_rc.GPURayCaster(head, tf=preset("ct-bone"))
    cam = front_camera()
    with pytest.raises(ParameterError, match="step size"):
        caster.render(cam, 16, 16, step_voxels=0.0)
    with pytest.raises(ParameterError, match="step size"):
        caster.render(cam, 16, 16, step_voxels=-2.0)
    with pytest.raises(ParameterError, match="empty"):
        caster.render(cam, 0, 16)
    with pytest.raises(ParameterError, match="exceeds"):
        caster.render(cam, 100000, 16)
    with pytest.raises(ParameterError, match="inside the volume"):
        caster.render(Camera.look_at((0, 0, 0), (0, 1, 0), projection="perspective"), 16, 16)
    with pytest.raises(ParameterError, match="no camera ray"):
        caster.render(Camera.look_at((0, -600, 0), (0, -1000, 0), scale_mm=100.0), 16, 16)
    tree = {"type": "component", "field": "curvature", "tf": preset("ct-bone").to_dict()}
    with pytest.raises(ParameterError, match="curvature"):
        gpu_rc.GPURayCaster(head, tree=tree)


def test_without_the_gpu_module_the_error_says_what_to_use(gpu_rc, monkeypatch):
    from volumina.shaders import gpu_common
    monkeypatch.setitem(sys.modules, "gpu", None)   # import gpu -> ImportError
    with pytest.raises(gpu_common.GPUUnavailable, match="volumina-ref"):
        gpu_common.gpu_module()


@pytest.mark.parametrize("mode", ["axis", "view"])
def test_slice_stacks_converge_to_the_ray_caster(gpu_rc, head, mode):
    """Fig. 2.8: few slices show as slices; many approach the ray-cast image."""
    from volumina.shaders.gpu_slices import GPUSliceRenderer
    tf = preset("ct-bone")
    cam = Camera.look_at((250, -500, 200), (0, 0, 0), up=(0, 0, 1), scale_mm=300.0)
    ref = raycast.render(head, cam, 64, 64, tf=tf, early_termination=None).image
    slicer = GPUSliceRenderer(head, tf)
    errors = [np.abs(slicer.render(cam, 64, 64, slices=n, mode=mode) - ref).mean() for n in (4, 16, 64, 256)]
    assert all(b < a for a, b in zip(errors, errors[1:])), errors
    assert errors[0] > 5 * errors[-1] and errors[-1] < 0.012, errors
    with pytest.raises(ParameterError, match="slice count"):
        slicer.render(cam, 64, 64, slices=0, mode=mode)
    with pytest.raises(ParameterError, match="slicing"):
        slicer.render(cam, 64, 64, slices=8, mode="diagonal")


def test_gl_state_left_by_other_drawing_does_not_change_the_image(gpu_rc, head):
    """Blender's own drawing (EEVEE, the viewport) shares the GL context: blending, depth
    test or culling left on must not leak into the ray caster's passes."""
    import gpu
    caster = gpu_rc.GPURayCaster(head, classification="pre", tf=preset("ct-bone"))
    clean = caster.render(front_camera(), 32, 32)
    gpu.state.blend_set("ALPHA")
    gpu.state.face_culling_set("BACK")
    try:
        dirty = caster.render(front_camera(), 32, 32)
    finally:
        gpu.state.blend_set("NONE")
        gpu.state.face_culling_set("NONE")
    np.testing.assert_allclose(dirty, clean, atol=1e-6)


def _component(field, points, color):
    return {"type": "component", "field": field,
            "tf": TF(points, [(points[0][0], color), (points[-1][0], color)]).to_dict()}


BONE = _component("scalar", [(-1024, 0.0), (200, 0.0), (700, 0.6), (3000, 0.6)], (0.95, 0.9, 0.8))
SOFT = _component("scalar", [(-1024, 0.0), (-200, 0.0), (50, 0.08), (3000, 0.08)], (0.9, 0.45, 0.35))
EDGE = _component("gradient_magnitude", [(0, 0.0), (30, 0.0), (300, 0.5), (2000, 0.5)], (0.3, 0.6, 1.0))
CURVE = {"type": "field", "field": "curvature"}
NESTED_TREES = {
    # Eq. 3.11's own shape: product(sum(Tf_d, Tf_g; w_d, w_g), curvature; w_k)
    "sum-in-product": {"type": "product", "weight": 3.0, "inputs": [
        {"type": "sum", "weights": [0.2, 1.0], "inputs": [BONE, EDGE]}, CURVE]},
    "product-in-sum": {"type": "sum", "weights": [0.7, 1.6], "inputs": [
        SOFT, {"type": "product", "weight": 2.5, "inputs": [BONE, EDGE]}]},
    "threshold-in-sum": {"type": "sum", "weights": [1.8, 0.3], "inputs": [
        {"type": "threshold", "field": "scalar", "threshold": 150.0, "below": SOFT, "above": BONE}, EDGE]},
    "max-min-weighted": {"type": "max", "inputs": [
        {"type": "sum", "weights": [0.4], "inputs": [BONE]},
        {"type": "min", "inputs": [{"type": "sum", "weights": [2.0, 0.5], "inputs": [SOFT, EDGE]}, BONE]}]},
    "three-deep": {"type": "sum", "weights": [0.25, 1.5], "inputs": [
        {"type": "product", "weight": 1.7, "inputs": [
            {"type": "threshold", "field": "gradient_magnitude", "threshold": 80.0,
             "below": {"type": "sum", "weights": [0.6, 2.2], "inputs": [SOFT, BONE]}, "above": EDGE},
            {"type": "sum", "weights": [0.9, 0.1], "inputs": [BONE, SOFT]}]},
        SOFT]},
}


@pytest.fixture(scope="module")
def head_fields(head):
    return {"gradient_magnitude": field_math.gradient_magnitude(head),
            "curvature": np.clip(field_math.curvature(head), 0, 1)}


@pytest.mark.parametrize("classification", ["post", "pre"])
@pytest.mark.parametrize("name", list(NESTED_TREES))
def test_nested_weighted_trees_match_the_reference(gpu_rc, head, head_fields, name, classification):
    """Every weight and threshold lands in its own slot, whatever the nesting (the GLSL
    generator and the packer number them from core/transfer_tree.py's one walk)."""
    tree = NESTED_TREES[name]
    cam = front_camera()
    caster = gpu_rc.GPURayCaster(head, tree=tree, fields=head_fields, classification=classification)
    gpu_img = caster.render(cam, 48, 48)
    ref = raycast.render(head, cam, 48, 48, tree=tree, fields=head_fields, classification=classification).image
    assert ref[..., 3].max() > 0.2, ref[..., 3].max()
    assert_agree(gpu_img, ref)
    # and each number matters: another weight or threshold changes both images alike
    for kind in ("weight", "threshold"):
        for t in tt.tunables(tree, kind):
            moved = tt.set_tunable(tree, kind, t.number, t.value * 0.5 + (40.0 if kind == "threshold" else 0.0))
            if classification == "pre":
                break   # baked per caster; the post-classified run checks every slot
            g = caster.render(cam, 24, 24, tree=moved)
            r = raycast.render(head, cam, 24, 24, tree=moved, fields=head_fields).image
            assert_agree(g, r)


def test_label_names_any_person_gives_become_distinct_glsl_names(gpu_rc):
    """InVesalius names masks like 'Máscara 1'; names may differ only in punctuation.
    Each gets its own sampler, and the image is the reference's."""
    names = ["Máscara 1", "Máscara-1", "label:x", "a b"]
    ids = gpu_rc.glsl_names(names)
    assert len(set(ids.values())) == len(names) and all(i.isascii() and i.isidentifier() for i in ids.values())
    data = np.zeros((24, 24, 24), np.float32)
    first = np.zeros(data.shape, np.uint8)
    second = np.zeros(data.shape, np.uint8)
    first[4:12, 6:18, 6:18] = 1
    second[12:20, 6:18, 6:18] = 1
    vol = Volume(data, labels={"Máscara 1": first, "Máscara-1": second})
    tree = {"type": "sum", "weights": [1.0, 0.5], "inputs": [
        _component("label:Máscara 1", [(0, 0.0), (1, 0.7)], (1.0, 0.1, 0.1)),
        _component("label:Máscara-1", [(0, 0.0), (1, 0.7)], (0.1, 0.2, 1.0))]}
    cam = Camera.look_at((0, -200, 0), (0, 0, 0), up=(0, 0, 1), scale_mm=30.0)
    gpu_img = gpu_rc.GPURayCaster(vol, tree=tree).render(cam, 32, 32)
    ref = raycast.render(vol, cam, 32, 32, tree=tree).image
    assert ref[..., 0].max() > 0.3 and ref[..., 2].max() > 0.3       # both structures show
    assert_agree(gpu_img, ref)
