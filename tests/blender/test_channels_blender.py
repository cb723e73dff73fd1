"""Multichannel and color studies in every engine: two overlapping channels render the
emission-absorption integral of their summed extinction (the analytic slab); a structure
present only in channel 2 appears only in channel 2's color in Cycles, EEVEE, the GPU caster
and the reference, and not at all when channel 2 is hidden; the GPU caster equals the
reference on two channels; an RGB stack's red cube renders red; a color DICOM series renders
in its colors."""
import colorsys
import math
import os

import numpy as np
import pydicom
import pytest
import tifffile
from helpers.dicom_factory import write_series
from helpers.layout import draw_panel
from PIL import Image

from volumina.core.channels import Channel, to_linear
from volumina.core.volume import Volume
from volumina.panels.channels_panel import VOLUMINA_PT_channels
from volumina.services import channels
from volumina.services.ingest import ImportOptions, import_study, load_sample
from volumina.services.render import render_study
from volumina.services.study import Study
from volumina.services.study_object import create_study_object
from volumina.shaders.volume_material import set_material_look

DEPTH = 6                 # slab thickness, mm
ALPHAS = (0.08, 0.15)     # the two channels' opacities per mm
COLORS = ((1.0, 0.1, 0.1), (0.1, 0.3, 1.0))   # display sRGB


def read_png(path) -> np.ndarray:
    """Any PNG (Blender's own or Volumina's) as (h, w, 4) uint8."""
    with Image.open(path) as im:
        return np.asarray(im.convert("RGBA"))


def _hue(rgb) -> float:
    return 360.0 * colorsys.rgb_to_hsv(*[float(v) for v in rgb])[0]


def _hue_gap(a, b) -> float:
    d = abs(a - b) % 360.0
    return min(d, 360.0 - d)


def _two_channel_slab(bl):
    data = np.zeros((DEPTH + 4, 16, 16), np.float32)
    data[2:-2] = 1.0
    chans = [Channel("one", data, COLORS[0], (0.49, 0.51)), Channel("two", data.copy(), COLORS[1], (0.49, 0.51))]
    obj = create_study_object(bl.context, Volume(data, channels=chans, meta={"source": "test"}))
    study = Study(obj)
    items = study.settings.channels
    for item, a in zip(items, ALPHAS):
        item.opacity = a                       # (each a rebuild: the material follows its list)
    set_material_look(study.material, 1.0, 0.0, 0.0)          # unshaded: emission-absorption exactly
    return study


@pytest.mark.parametrize("engine, tol", [("CYCLES", 0.01), ("BLENDER_EEVEE", 0.02)])
def test_overlapping_channels_render_the_ea_integral_of_their_summed_extinction(scene, bl, tmp_path, engine, tol):
    sc = bl.context.scene
    _two_channel_slab(bl)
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
                (sc.render.image_settings, "file_format", "OPEN_EXR"), (sc.view_settings, "view_transform", "Standard"),
                (bg.inputs["Color"], "default_value", (0, 0, 0, 1)), (sc.cycles, "samples", 16),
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
    got = px[4:12, 4:12, :3].reshape(-1, 3).mean(axis=0)
    sigma = [-math.log(1 - a) for a in ALPHAS]
    total = sum(sigma)
    mix = sum(s * np.array(to_linear(c)) for s, c in zip(sigma, COLORS)) / total
    want = mix * (1.0 - math.exp(-total * DEPTH))
    assert np.abs(got - want).max() < tol, (engine, got, want)


def _write_three_channel_ome_tiff(path):
    """Channel 2 (of 3) alone holds a cube; channels 1 and 3 hold nothing above their noise floor."""
    data = np.full((24, 3, 32, 32), 100, np.uint16)
    data[6:18, 1, 8:24, 8:24] = 3000
    meta = {"axes": "ZCYX", "PhysicalSizeX": 0.5, "PhysicalSizeY": 0.5, "PhysicalSizeZ": 0.5,
            "Channel": {"Name": ["nuclei", "actin", "mito"]}}
    tifffile.imwrite(path, data, photometric="minisblack", metadata=meta)
    return data


@pytest.mark.parametrize("engine", ["cycles", "eevee", "volumina-gpu", "volumina-ref"])
def test_a_structure_of_channel_2_shows_in_its_color_and_hides_with_it(scene, bl, tmp_path, engine):
    _write_three_channel_ome_tiff(tmp_path / "cells.ome.tif")
    obj, _ = import_study(bl.context, str(tmp_path / "cells.ome.tif"), ImportOptions(engine=engine))
    study = Study(obj)
    assert [c["name"] for c in study.channels] == ["nuclei", "actin", "mito"]
    channels.set_channels(study, windows={"1": (150, 3000), "2": (150, 3000), "3": (150, 3000)})
    for item in study.settings.channels:
        item.opacity = 0.2
    want = _hue(study.settings.channels[1].color)
    shown = read_png(render_study(bl.context, str(tmp_path / "on.png"), engine, 64, samples=8, study=study))
    rgb = shown[..., :3].astype(float) / 255.0
    background = rgb[0, 0]
    colored = np.abs(rgb - background).max(axis=2) > 0.15
    assert colored.sum() > 40, colored.sum()
    hues = [_hue(p) for p in rgb[colored]]
    gaps = np.array([_hue_gap(h, want) for h in hues])
    assert np.percentile(gaps, 90) < 10.0, (engine, want, np.percentile(gaps, 90))
    channels.set_channels(study, visible=["nuclei", "mito"])           # channel 2 hidden
    hidden = read_png(render_study(bl.context, str(tmp_path / "off.png"), engine, 64, samples=8, study=study))
    assert (np.abs(hidden[..., :3].astype(float) / 255.0 - background).max(axis=2) > 0.15).sum() == 0


def test_the_gpu_caster_equals_the_reference_on_two_channels(scene, bl, tmp_path):
    obj, _ = load_sample(bl.context, "cells", 48, ImportOptions(engine="volumina-gpu"))
    study = Study(obj)
    gpu, ref = (read_png(render_study(bl.context, str(tmp_path / f"{e}.png"), e, 64, study=study)).astype(int)
                for e in ("volumina-gpu", "volumina-ref"))
    d = np.abs(gpu - ref)[..., :3]
    assert np.percentile(d, 99) <= 3 and d.mean() < 0.5, (np.percentile(d, 99), d.mean())
    assert (np.abs(gpu[..., :3] - gpu[0, 0, :3]).max(axis=2) > 20).mean() > 0.05      # cells shown


def test_an_rgb_stack_s_red_cube_renders_red(scene, bl, tmp_path):
    folder = tmp_path / "section"
    folder.mkdir()
    for z in range(24):
        a = np.zeros((32, 32, 3), np.uint8)           # black embedding medium: the background
        if 6 <= z < 18:
            a[8:24, 8:24] = (200, 30, 20)
        Image.fromarray(a).save(folder / f"s{z:02d}.png")
    obj, summary = import_study(bl.context, str(folder), ImportOptions())
    study = Study(obj)
    assert study.true_color and "own colors" in summary
    for engine in ("cycles", "volumina-gpu"):
        px = read_png(render_study(bl.context, str(tmp_path / f"{engine}.png"), engine, 64, samples=8,
                                   study=study))[..., :3].astype(float)
        colored = np.abs(px - px[0, 0]).max(axis=2) > 30
        assert colored.sum() > 40, engine
        r, g, b = (px[colored][:, k].mean() for k in range(3))
        assert r > 2.5 * g and r > 2.5 * b, (engine, r, g, b)


def test_a_color_dicom_series_renders_in_its_colors(scene, bl, tmp_path):
    write_series(tmp_path / "ct", [(0, 0, 2.0 * k) for k in range(8)])
    for f in sorted((tmp_path / "ct").iterdir()):
        ds = pydicom.dcmread(f)
        k = int(ds.InstanceNumber) - 1
        rgb = np.zeros((int(ds.Rows), int(ds.Columns), 3), np.uint8)
        if 2 <= k < 6:
            rgb[4:12, 3:9] = (20, 180, 40)
        ds.SamplesPerPixel, ds.PhotometricInterpretation, ds.PlanarConfiguration = 3, "RGB", 0
        ds.BitsAllocated, ds.BitsStored, ds.HighBit, ds.PixelRepresentation = 8, 8, 7, 0
        ds.PixelData = rgb.tobytes()
        ds.save_as(f, enforce_file_format=False)
    obj, _ = import_study(bl.context, str(tmp_path / "ct"), ImportOptions())
    study = Study(obj)
    assert study.true_color and obj.volumina.unit != "HU"
    px = read_png(render_study(bl.context, str(tmp_path / "green.png"), "cycles", 64, samples=8,
                               study=study))[..., :3].astype(float)
    colored = np.abs(px - px[0, 0]).max(axis=2) > 30
    assert colored.sum() > 20
    r, g, b = (px[colored][:, k].mean() for k in range(3))
    assert g > 2 * r and g > 2 * b, (r, g, b)
    assert os.path.isfile(tmp_path / "green.png")


def test_the_channels_panel_lists_the_channels_and_its_edits_change_the_material(scene, bl):
    assert bl.ops.volumina.load_sample(sample="cells", phantom_size=32) == {"FINISHED"}
    obj = bl.context.view_layer.objects.active
    study = Study(obj)
    drawn = draw_panel(VOLUMINA_PT_channels, bl.context)
    assert drawn is not None and "list" in drawn.templates and "icon" in drawn.templates     # list, histogram
    assert {"window", "opacity"} <= {n for n, _ in drawn.props}
    item = obj.volumina.channels[1]
    item.visible = False
    assert study.tree["weights"] == [1.0, 0.0]
    item.visible = True
    item.color = (1.0, 0.0, 0.0)
    assert study.tree["inputs"][1]["tf"]["color_stops"][0][1] == pytest.approx([1.0, 0.0, 0.0])
    assert bl.ops.volumina.solo_channel(index=0) == {"FINISHED"}
    assert [c.visible for c in obj.volumina.channels] == [True, False] and study.tree["weights"] == [1.0, 0.0]
    assert bl.ops.volumina.solo_channel(index=0) == {"FINISHED"}
    assert study.tree["weights"] == [1.0, 1.0]
    assert draw_panel(VOLUMINA_PT_channels, bl.context) is not None
    bl.ops.volumina.load_sample(sample="phantom", phantom_size=16)
    assert draw_panel(VOLUMINA_PT_channels, bl.context) is None          # a one-value study has no list
