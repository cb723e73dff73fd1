"""Volumina's own renderers inside Blender (scene camera, panel settings, command line), the
slab transmittance of Cycles and EEVEE against the analytic value, and compositor
post-processing against core.enhance."""
import numpy as np
import pytest
from helpers.cli import run_cli
from helpers.layout import draw_panel

from volumina.core import enhance
from volumina.core import transfer_tree as tt
from volumina.core.engines import ENGINES
from volumina.core.io.png import read_png
from volumina.core.transfer import TransferFunction1D
from volumina.core.volume import Volume
from volumina.panels.render_panel import VOLUMINA_PT_render
from volumina.services.classification import apply_tree, apply_tree_preclassified
from volumina.services.render import render_study
from volumina.services.study import Study
from volumina.services.study_object import create_study_object
from volumina.shaders.compositor import GROUP_NAME, build_post_group, post_compositor
from volumina.shaders.volume_material import MATERIAL_LUT_SIZE, set_lut

SLAB_ALPHA = 0.05     # opacity per mm
SLAB_DEPTH = 20       # mm along the view
# Measured with bpy 5.2.3 here (transmittance over the central 8x8 pixels, analytic
# 0.3585): Cycles (ray marching, 16 samples) mean 0.3578, std 0.0005, range 0.3567-0.3587;
# EEVEE (64 froxel slices over 30 mm) mean 0.3567, std 0.0004, range 0.3555-0.3577.
SLAB_TOLERANCE = {"CYCLES": 0.005, "BLENDER_EEVEE": 0.01}   # scene.render.engine ids


def png_pixels(bpy, path):
    """Any PNG (Blender writes filtered rows), as 0-255 ints, row 0 at the top."""
    img = bpy.data.images.load(str(path))
    w, h = img.size
    px = np.array(img.pixels[:], np.float32).reshape(h, w, 4)[::-1]
    bpy.data.images.remove(img)
    return np.rint(px * 255).astype(int)


def load_phantom(bpy, size=40):
    assert bpy.ops.volumina.load_sample(sample="phantom", phantom_size=size, preset="ct-bone") == {"FINISHED"}
    return bpy.context.view_layer.objects.active


def test_volumina_engines_render_the_framed_study_alike(scene, bl, tmp_path):
    load_phantom(bl)
    paths = {e: render_study(bl.context, str(tmp_path / f"{e}.png"), e, 64)
             for e in ("volumina-gpu", "volumina-ref")}
    gpu, ref = (read_png(paths[e]).astype(int) for e in ("volumina-gpu", "volumina-ref"))
    assert gpu.shape == (64, 64, 4)
    d = np.abs(gpu - ref)[..., :3]
    assert d.mean() < 0.5 and np.percentile(d, 99) <= 4, (d.mean(), np.percentile(d, 99))
    background = gpu[0, 0, :3]
    covered = np.abs(gpu[..., :3] - background).max(axis=2) > 20
    assert 0.15 < covered.mean() < 0.8          # the head, framed, on the world color


def test_volumina_view_matches_the_eevee_render_of_the_same_camera(scene, bl, tmp_path):
    """The scene camera becomes the ray caster's camera: the skull's silhouette agrees."""
    obj = load_phantom(bl)
    obj.volumina.preset = "ct-aaa"               # bone only: a crisp silhouette
    eevee = png_pixels(bl, render_study(bl.context, str(tmp_path / "e.png"), "eevee", 64, samples=4))
    ours = png_pixels(bl, render_study(bl.context, str(tmp_path / "g.png"), "volumina-gpu", 64))
    masks = [np.abs(im[..., :3] - im[0, 0, :3]).max(axis=2) > 25 for im in (eevee, ours)]
    iou = (masks[0] & masks[1]).sum() / (masks[0] | masks[1]).sum()
    assert masks[1].mean() > 0.1 and iou > 0.8, iou


def test_outline_and_post_settings_change_the_volumina_render(scene, bl, tmp_path):
    load_phantom(bl)
    settings = bl.context.scene.volumina_render
    plain = read_png(render_study(bl.context, str(tmp_path / "a.png"), "volumina-gpu", 64)).astype(int)
    settings.use_outline, settings.outline_thickness, settings.outline_mode = True, 4.0, "SHARP"
    outlined = read_png(render_study(bl.context, str(tmp_path / "b.png"), "volumina-gpu", 64)).astype(int)
    settings.use_outline = False
    settings.post, settings.post_m = "HIGHPASS", 1.0
    sharpened = read_png(render_study(bl.context, str(tmp_path / "c.png"), "volumina-gpu", 64)).astype(int)
    settings.post = "NONE"
    dark = lambda im: (im[..., :3].max(axis=2) < 8).sum()  # noqa: E731  (black outline pixels)
    assert dark(outlined) > dark(plain) + 30
    lap = lambda im: np.abs(enhance.convolve3x3(im[..., :3].astype(np.float32), enhance.highpass_kernel(1.0))).mean()  # noqa: E731
    assert lap(sharpened) > 1.2 * lap(plain)


def slab_study(bpy):
    # SLAB_DEPTH slices of 1 between two slices of 0 each side: with trilinear
    # reconstruction the value crosses 0.5 exactly on the slab's faces, and the function
    # below is transparent under 0.5 (so is everything outside the grid).
    data = np.zeros((SLAB_DEPTH + 4, 16, 16), np.float32)
    data[2:-2] = 1.0
    obj = create_study_object(bpy.context, Volume(data), "ct-bone")
    black = TransferFunction1D([(0, 0), (0.49, 0), (0.51, SLAB_ALPHA), (1, SLAB_ALPHA)],
                               [(0, (0, 0, 0)), (1, (0, 0, 0))])
    set_lut(obj.data.materials[0], black.lut(MATERIAL_LUT_SIZE, (obj.volumina.value_min, obj.volumina.value_max)))
    return obj


@pytest.mark.parametrize("engine", ["CYCLES", "BLENDER_EEVEE"])
def test_cycles_and_eevee_slab_transmittance_is_analytic(scene, bl, tmp_path, engine):
    """A black absorber of opacity a per mm, L mm thick, over a white world: T = (1 - a)^L."""
    sc = bl.context.scene
    slab_study(bl)
    cam = bl.data.objects.new("Top", bl.data.cameras.new("Top"))
    sc.collection.objects.link(cam)
    cam.data.type, cam.data.ortho_scale = "ORTHO", 0.008
    cam.data.clip_start, cam.data.clip_end = 0.001, 1.0
    cam.location = (0.0075, 0.0075, 0.06)
    if sc.world is None:
        sc.world = bl.data.worlds.new("World")
    bg = sc.world.node_tree.nodes["Background"]
    settings = [(sc, "camera", cam), (sc.render, "engine", engine), (sc.render, "resolution_x", 16),
                (sc.render, "resolution_y", 16), (sc.render, "resolution_percentage", 100),
                (sc.render, "film_transparent", False), (sc.render.image_settings, "file_format", "OPEN_EXR"),
                (sc.view_settings, "view_transform", "Standard"), (bg.inputs["Color"], "default_value", (1, 1, 1, 1)),
                (bg.inputs["Strength"], "default_value", 1.0), (sc.cycles, "samples", 16),
                (sc.cycles, "use_denoising", False), (sc.cycles, "volume_biased", True),
                (sc.eevee, "taa_render_samples", 8), (sc.eevee, "use_volume_custom_range", True),
                (sc.eevee, "volumetric_start", 0.03), (sc.eevee, "volumetric_end", 0.065),
                (sc.eevee, "volumetric_samples", 64), (sc.render, "filepath", str(tmp_path / "slab.exr"))]
    saved = [(o, a, getattr(o, a)) for o, a, _ in settings]
    try:
        for o, a, v in settings:
            setattr(o, a, v)
        bl.ops.render.render(write_still=True)
    finally:
        for o, a, v in reversed(saved):
            setattr(o, a, v)
        bl.data.objects.remove(cam)
    img = bl.data.images.load(str(tmp_path / "slab.exr"))
    px = np.array(img.pixels[:], np.float32).reshape(16, 16, 4)
    bl.data.images.remove(img)
    t = px[4:12, 4:12, :3]
    want = (1 - SLAB_ALPHA) ** SLAB_DEPTH
    assert abs(float(t.mean()) - want) < SLAB_TOLERANCE[engine], (engine, float(t.mean()), want)
    assert float(t.std()) < 0.02


def test_compositor_kernels_equal_core_inside_the_image(scene, bl, tmp_path):
    sc = bl.context.scene
    rng = np.random.default_rng(3)
    src = rng.uniform(0, 1, (16, 16, 4)).astype(np.float32)
    src[..., 3] = 1
    im = bl.data.images.new("src", 16, 16, float_buffer=True, alpha=True)
    im.colorspace_settings.name = "Non-Color"
    im.pixels.foreach_set(src[::-1].ravel())
    settings = [(sc.render, "engine", "BLENDER_WORKBENCH"), (sc.render, "resolution_x", 16),
                (sc.render, "resolution_y", 16), (sc.render, "resolution_percentage", 100),
                (sc.render.image_settings, "file_format", "OPEN_EXR"),
                (sc.render.image_settings, "color_depth", "32"), (sc.render, "use_compositing", True),
                (sc.view_settings, "view_transform", "Standard"), (sc.render, "filepath", str(tmp_path / "c.exr"))]
    saved = [(o, a, getattr(o, a)) for o, a, _ in settings]
    before = sc.compositing_node_group
    try:
        for o, a, v in settings:
            setattr(o, a, v)
        for spec, want in (("highpass:m=0.8", enhance.enhance_details(src, 0.8)),
                           ("emboss", enhance.convolve3x3(src, enhance.EMBOSS)),
                           ("blur", enhance.apply_kernel(src, "blur"))):
            sc.compositing_node_group = build_post_group(spec, source=im)
            bl.ops.render.render(write_still=True)
            out = bl.data.images.load(str(tmp_path / "c.exr"))
            got = np.array(out.pixels[:], np.float32).reshape(16, 16, 4)[::-1]
            bl.data.images.remove(out)
            inner = np.abs(got[1:-1, 1:-1, :3] - want[1:-1, 1:-1, :3])
            assert inner.max() < 1e-5, (spec, inner.max())
    finally:
        sc.compositing_node_group = before
        for o, a, v in saved:          # forward: the file format before its color depth
            setattr(o, a, v)
    # the render-time context manager leaves the scene's compositor as it found it
    with post_compositor(sc, "blur"):
        assert sc.compositing_node_group.name == GROUP_NAME
    assert sc.compositing_node_group is before and GROUP_NAME not in bl.data.node_groups


def test_cli_volumina_engines_outline_and_post(tmp_path):
    out = tmp_path / "ref.png"
    ok = run_cli("render", "--sample", "phantom", "--phantom-size", "32", "--engine", "volumina-ref",
                 "--size", "48", "--outline", "3", "--post", "highpass:m=0.5", "--out", str(out))
    assert ok.returncode == 0, ok.stderr[-2000:]
    assert read_png(str(out)).shape == (48, 48, 4)
    bad = run_cli("render", "--sample", "phantom", "--engine", "volumina-gpu", "--post", "median",
                  "--out", str(tmp_path / "x.png"))
    assert bad.returncode == 2 and "unknown post-processing 'median'" in bad.stderr
    bad = run_cli("render", "--sample", "phantom", "--engine", "volumina-ref", "--step", "0",
                  "--out", str(tmp_path / "y.png"))
    assert bad.returncode == 2 and "--step" in bad.stderr
    assert not (tmp_path / "x.png").exists() and not (tmp_path / "y.png").exists()


def sphere_study(bpy, radius=22.0, n=64):
    g = np.arange(n) - (n - 1) / 2
    z, y, x = np.meshgrid(g, g, g, indexing="ij", sparse=True)
    r = np.sqrt(z * z + y * y + x * x)
    vol = Volume((2000.0 / (1 + np.exp((r - radius) / 1.5)) - 1000).astype(np.float32),
                 origin=-(n - 1) / 2 * np.ones(3))
    obj = create_study_object(bpy.context, vol, "ct-bone")
    bpy.context.view_layer.objects.active = obj
    return obj


# Ring widths (mm, centre row, 0.5 mm pixels) measured with bpy 5.2.3, sharp magenta
# outlines on a sphere of radius 22 mm seen from above (orthographic):
#   T = 2: GPU 3.0, Cycles 3.0, EEVEE 2.5;  T = 4: 5.0 / 5.0 / 5.0;  T = 8: 9.0 / 9.5 / 9.0
# (about T + 1: the sphere's edge is a soft 1.5 mm sigmoid). Perspective (0.22 rad):
#   T = 2: 2.5 / 2.0 / 1.0;  T = 4: 4.5 / 4.0 / 3.0;  T = 8: 8.5 / 7.5 / 7.0.
def test_outline_nodes_in_cycles_and_eevee_match_the_ray_caster(scene, bl, tmp_path):
    sc = bl.context.scene
    obj = sphere_study(bl)
    cam = bl.data.objects.new("Top", bl.data.cameras.new("Top"))
    sc.collection.objects.link(cam)
    cam.data.type, cam.data.ortho_scale, cam.data.clip_start = "ORTHO", 0.064, 0.01
    cam.location = (0.0, 0.0, 0.3)
    s = sc.volumina_render
    saved = [(sc, "camera", sc.camera), (sc.eevee, "use_volume_custom_range", sc.eevee.use_volume_custom_range),
             (sc.eevee, "volumetric_start", sc.eevee.volumetric_start),
             (sc.eevee, "volumetric_end", sc.eevee.volumetric_end)]
    sc.camera = cam
    sc.eevee.use_volume_custom_range, sc.eevee.volumetric_start, sc.eevee.volumetric_end = True, 0.25, 0.35
    s.use_outline, s.outline_mode, s.outline_color = True, "SHARP", (1.0, 0.0, 1.0)
    s.look = "unshaded"            # the outline's own color, whatever the lights
    widths = {}
    try:
        for t in (2.0, 6.0):
            s.outline_thickness = t
            for eng in ("volumina-gpu", "cycles", "eevee"):
                px = png_pixels(bl, render_study(bl.context, str(tmp_path / f"{eng}{t}.png"), eng, 128,
                                                 samples=8, frame=False))
                row = px[64, :64]
                magenta = (row[:, 0] > 128) & (row[:, 2] > 128) & (row[:, 1] < 90)
                widths[eng, t] = magenta.sum() * 0.5
    finally:
        s.use_outline = False
        for o, a, v in saved:
            setattr(o, a, v)
        bl.data.objects.remove(cam)
    for eng in ("volumina-gpu", "cycles", "eevee"):
        assert widths[eng, 6.0] > widths[eng, 2.0] + 2.5, widths
        for t in (2.0, 6.0):
            assert abs(widths[eng, t] - widths["volumina-gpu", t]) <= 1.0, widths
            assert t <= widths[eng, t] <= t + 2.0, widths
    mat = obj.data.materials[0]
    assert "Volumina outline" not in mat.node_tree.nodes      # the material is as it was


def test_render_panel_offers_the_renderers_outlines_and_post(scene, bl):
    s = bl.context.scene.volumina_render
    s.renderer, s.use_outline, s.post = "volumina-gpu", True, "HIGHPASS"
    try:
        layout = draw_panel(VOLUMINA_PT_render, bl.context)
    finally:
        s.renderer, s.use_outline, s.post = "cycles", False, "NONE"
    names = [name for name, _ in layout.props]
    for name in ("renderer", "step_voxels", "use_outline", "outline_thickness", "outline_mode", "post", "post_m"):
        assert name in names, name
    (op, props), = [o for o in layout.ops if o[0] == "volumina.render_study"]
    assert props.engine == "volumina-gpu"
    assert set(ENGINES) == {"cycles", "eevee", "volumina-gpu", "volumina-ref"}


def test_volumina_engines_render_pre_classified_studies(scene, bl, tmp_path):
    """The baked pre_color / pre_sigma grids render in Volumina's engines too, and look
    like the same tree post-classified."""
    obj = load_phantom(bl)
    bone = TransferFunction1D([(-3000, 0), (250, 0), (600, 0.8), (4000, 0.8)],
                              [(-3000, (0.9, 0.85, 0.7)), (4000, (1, 1, 1))])
    tree = tt.component("scalar", bone)
    apply_tree_preclassified(bl.context, Study(obj), tree)
    pre = {e: png_pixels(bl, render_study(bl.context, str(tmp_path / f"pre_{e}.png"), e, 48))
           for e in ("volumina-gpu", "volumina-ref")}
    d = np.abs(pre["volumina-gpu"] - pre["volumina-ref"])[..., :3]
    assert d.mean() < 0.5 and np.percentile(d, 99) <= 4
    apply_tree(bl.context, Study(obj), tree)
    post = png_pixels(bl, render_study(bl.context, str(tmp_path / "post.png"), "volumina-ref", 48))
    bg = post[0, 0, :3]
    cover = lambda im: (np.abs(im[..., :3] - bg).max(axis=2) > 20).mean()  # noqa: E731
    assert cover(pre["volumina-ref"]) > 0.1
    assert abs(cover(pre["volumina-ref"]) - cover(post)) < 0.1 * cover(post) + 0.02


def test_the_command_line_pre_classifies_a_tree_when_asked(bl, tmp_path):
    """render --tf T --pre-classify bakes the tree per voxel and renders it in Cycles: the
    same subject as post-classified, its edges a little softer (colors interpolated after
    classification); --pre-classify without a tree is one line, exit 2."""
    bone = TransferFunction1D([(-3000, 0), (250, 0), (600, 0.8), (4000, 0.8)],
                              [(-3000, (0.9, 0.85, 0.7)), (4000, (1, 1, 1))])
    tree = tmp_path / "bone.json"
    tree.write_text(tt.to_json(tt.component("scalar", bone)))
    common = ["render", "--sample", "phantom", "--phantom-size", "40", "--engine", "cycles", "--samples", "4",
              "--size", "48", "--tf", str(tree)]
    images = {}
    for how, extra in (("pre", ["--pre-classify"]), ("post", [])):
        done = run_cli(*common, *extra, "--out", str(tmp_path / f"{how}.png"), cache=tmp_path / "cache")
        assert done.returncode == 0, done.stderr[-800:]
        images[how] = png_pixels(bl, tmp_path / f"{how}.png")
    bg = images["post"][0, 0, :3]
    cover = {k: (np.abs(im[..., :3] - bg).max(axis=2) > 20).mean() for k, im in images.items()}
    assert cover["post"] > 0.1 and abs(cover["pre"] - cover["post"]) < 0.1 * cover["post"] + 0.02, cover
    assert not np.array_equal(images["pre"], images["post"])          # a different classification ran
    done = run_cli("render", "--sample", "phantom", "--pre-classify", "--out", str(tmp_path / "x.png"),
                   cache=tmp_path / "cache")
    assert done.returncode == 2 and "--pre-classify goes with --tf" in done.stderr
    assert not (tmp_path / "x.png").exists()


def test_render_operator_keeps_a_volumina_image_to_look_at(scene, bl, tmp_path):
    load_phantom(bl)
    path = str(tmp_path / "op.png")
    assert bl.ops.volumina.render_study(filepath=path, engine="volumina-gpu", size=32) == {"FINISHED"}
    shown = [i for i in bl.data.images if bl.path.abspath(i.filepath) == path]
    assert shown and tuple(shown[0].size) == (32, 32)
