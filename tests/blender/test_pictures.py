"""Pictures people can trust, in every engine: the study framed by its true extent, the same
study outside its active voxels, one optical model (unshaded) integrated alike, the looks,
and the background."""
import numpy as np
import pytest
from helpers.images import blender_pixels

from volumina.core import transfer_tree as tt
from volumina.core.assess.compare import difference, sharpness
from volumina.core.io.phantom import ct_head_phantom
from volumina.core.transfer import TransferFunction1D
from volumina.core.volume import Volume
from volumina.services.classification import apply_tree
from volumina.services.ingest import create_study_object
from volumina.services.looks import SURFACE_MODIFIER
from volumina.services.render import render_study
from volumina.services.study import Study

ENGINES = ("volumina-ref", "volumina-gpu", "cycles", "eevee")
SIZE = 64


def render(bl, tmp_path, engine, name="r", quality="preview", samples=8):
    path = render_study(bl.context, str(tmp_path / f"{name}_{engine}.png"), engine, SIZE, samples, quality)
    return blender_pixels(bl, path) / 255.0


@pytest.mark.parametrize("engine", ENGINES)
def test_framing_centres_the_studys_true_extent(scene, bl, tmp_path, engine):
    """15 slices of 4 mm: Blender's bounding box is rounded up to 16 (8-voxel leaves), the
    study's own box is not; the framed study sits in the middle (within 5 %)."""
    data = np.full((15, 30, 22), -1000.0, np.float32)
    data[1:-1, 1:-1, 1:-1] = 1000.0
    obj = create_study_object(bl.context, Volume(data, spacing=(4.0, 1.5, 1.5)), "ct-bone")
    bl.context.view_layer.objects.active = obj
    bl.context.scene.volumina_render.transparent = True
    px = render(bl, tmp_path, engine)
    rows, cols = np.nonzero(px[..., 3] > 0.5)
    assert rows.size > 0.05 * SIZE * SIZE
    centre = np.array([(rows.min() + rows.max()) / 2, (cols.min() + cols.max()) / 2])
    assert np.all(np.abs(centre - (SIZE - 1) / 2) <= 0.05 * SIZE), centre


@pytest.mark.parametrize("engine", ("cycles", "eevee", "volumina-gpu"))
def test_outside_the_active_voxels_every_engine_sees_the_studys_background(scene, bl, tmp_path, engine):
    """A CT (air -1024 HU) with a small block of tissue (40 HU) and a tree whose opacity is
    not zero at 0 HU: only the block shows, in EEVEE too (it once read 0 HU there: fog)."""
    data = np.full((24, 48, 48), -1024.0, np.float32)
    data[8:16, 18:30, 18:30] = 40.0
    obj = create_study_object(bl.context, Volume(data, spacing=(2.0, 2.0, 2.0)), "ct-bone")
    bl.context.view_layer.objects.active = obj
    tree = tt.component("scalar", TransferFunction1D([(-1024, 0.0), (-600, 0.0), (-400, 0.6), (3000, 0.6)],
                                                     [(-1024, (1, 0.5, 0.4)), (3000, (1, 0.5, 0.4))]))
    apply_tree(bl.context, Study(obj), tree)
    bl.context.scene.volumina_render.transparent = True
    cover = (render(bl, tmp_path, engine)[..., 3] > 0.1).mean()
    ref = (render(bl, tmp_path, "volumina-ref")[..., 3] > 0.1).mean()
    assert 0.01 < ref < 0.2 and abs(cover - ref) < 0.03, (cover, ref)


# Measured with bpy 5.2.3 here on the 48^3 CT phantom at 64 px, final quality, unshaded
# (mean dE*ab to the reference / sharpness over the reference's): GPU 0.01 / 1.00, EEVEE
# 1.75 / 0.48 (a smooth phantom on few pixels: the froxels' blur weighs more than on the CT
# head at 128 px, where BENCHMARKS.md has EEVEE 1.04 / 0.62 and Cycles 0.78 / 0.76). Bounds:
# the dE (Cycles <= 4, EEVEE <= 6), sharpness with room under these measurements.
FIDELITY = {"volumina-gpu": (0.1, 0.95), "cycles": (4.0, 0.6), "eevee": (6.0, 0.4)}


def test_unshaded_every_engine_integrates_what_the_reference_does(scene, bl, tmp_path):
    obj = create_study_object(bl.context, ct_head_phantom(48), "ct-bone")
    bl.context.view_layer.objects.active = obj
    bl.context.scene.volumina_render.look = "unshaded"
    ref = render(bl, tmp_path, "volumina-ref", quality="final")[..., :3]
    for engine, (max_de, min_sharp) in FIDELITY.items():
        img = render(bl, tmp_path, engine, quality="final", samples=0)[..., :3]
        de = float(difference(img, ref, "delta_e", blur=False, encoded=True))
        sharp = sharpness(img, True) / sharpness(ref, True)
        assert de <= max_de and sharp >= min_sharp, (engine, de, sharp)


def test_looks_set_the_material_lights_and_the_surface(scene, bl, tmp_path):
    obj = create_study_object(bl.context, ct_head_phantom(40), "ct-bone")
    bl.context.view_layer.objects.active = obj
    mine = bl.data.objects.new("My light", bl.data.lights.new("My light", "POINT"))
    bl.context.scene.collection.objects.link(mine)
    s = bl.context.scene.volumina_render
    s.look, s.transparent = "cinematic", True
    cine = render(bl, tmp_path, "eevee", "cine")
    nodes = obj.data.materials[0].node_tree.nodes
    assert nodes["Ambient"].inputs[1].default_value == 0 and nodes["Volume"].inputs["Anisotropy"].default_value > 0
    assert {"Volumina Key Light", "Volumina Fill Light", "Volumina Rim Light"} <= set(bl.data.objects.keys())
    assert bl.context.scene.view_settings.view_transform == "AgX"
    s.look = "surface"
    surf = render(bl, tmp_path, "eevee", "surf")
    assert SURFACE_MODIFIER in obj.modifiers
    solid = surf[..., 3] > 0.99
    assert solid.mean() > 0.1 and (surf[..., 3] > 0.05).mean() - solid.mean() < 0.05   # hard edges: a surface
    assert (cine[..., 3] > 0.05).mean() > 0.1
    s.look = "unshaded"
    render(bl, tmp_path, "cycles", "flat")
    assert SURFACE_MODIFIER not in obj.modifiers and "Volumina Fill Light" not in bl.data.objects
    assert nodes["Ambient"].inputs[1].default_value == 1 and nodes["Albedo"].inputs["Scale"].default_value == 0
    assert bl.data.objects.get("My light") is mine                      # the user's light untouched


@pytest.mark.parametrize("engine", ENGINES)
def test_the_background_and_transparency_apply_to_every_engine(scene, bl, tmp_path, engine):
    obj = create_study_object(bl.context, ct_head_phantom(32), "ct-bone")
    bl.context.view_layer.objects.active = obj
    s = bl.context.scene.volumina_render
    s.background = (1.0, 1.0, 1.0)
    white = render(bl, tmp_path, engine, "white")
    assert white[:3, :3, :3].mean() > 0.96 and white[:3, :3, 3].min() > 0.99      # (Cycles' denoiser: a few %)
    s.transparent = True
    clear = render(bl, tmp_path, engine, "clear")
    assert clear[:3, :3, 3].max() < 0.02 and clear[SIZE // 2 - 4:SIZE // 2 + 4, SIZE // 2 - 4:SIZE // 2 + 4, 3].min() > 0.5
