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
from volumina.services.looks import SURFACE_MODIFIER
from volumina.services.render import render_study
from volumina.services.study import Study
from volumina.services.study_object import create_study_object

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


# Measured with bpy 5.2.3 here on the 48^3 CT phantom at 64 px, final quality, unshaded, no
# dither (mean dE*ab to the reference / sharpness over the reference's): GPU 0.00 / 1.00,
# Cycles 1.14 / 0.64, EEVEE 1.53 / 0.50 (a smooth phantom on few pixels: the volume steps'
# and froxels' blur weigh more than on the CT head at 128 px, where BENCHMARKS.md "Fidelity"
# has Cycles 0.29 / 0.80, EEVEE 0.52 / 0.68 with the presets' dither off). With Blender's default 1.5 px pixel filter
# this phantom measured 0.49 and 0.35. Bounds: dE within 4 (Cycles) and 6 (EEVEE), the engines' sampling;
# sharpness a little under these measurements.
FIDELITY = {"volumina-gpu": (0.1, 0.95), "cycles": (4.0, 0.55), "eevee": (6.0, 0.42)}


def test_unshaded_every_engine_integrates_what_the_reference_does(scene, bl, tmp_path):
    obj = create_study_object(bl.context, ct_head_phantom(48), "ct-bone")
    bl.context.view_layer.objects.active = obj
    bl.context.scene.volumina_render.look = "unshaded"
    # the settings users get: every quality preset turns Blender's 8-bit dither off (its
    # noise cost EEVEE a fifth of its sharpness; Volumina's engines have none)
    bl.context.scene.render.dither_intensity = 1.0                    # (Blender's default, before a render)
    ref = render(bl, tmp_path, "volumina-ref", quality="final")[..., :3]
    for engine, (max_de, min_sharp) in FIDELITY.items():
        img = render(bl, tmp_path, engine, quality="final", samples=0)[..., :3]
        assert engine.startswith("volumina") or bl.context.scene.render.dither_intensity == 0.0
        de = float(difference(img, ref, "delta_e", blur=False, encoded=True))
        sharp = sharpness(img, True) / sharpness(ref, True)
        print(f"fidelity {engine}: dE {de:.2f}, sharpness {sharp:.2f}")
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
    middle = clear[SIZE // 2 - 4:SIZE // 2 + 4, SIZE // 2 - 4:SIZE // 2 + 4, 3]
    assert clear[:3, :3, 3].max() < 0.02 and middle.min() > 0.5


@pytest.mark.parametrize("engine", ("volumina-gpu", "cycles", "eevee"))
def test_an_mr_study_0_to_4000_is_neither_blank_nor_washed_out(scene, bl, tmp_path, engine):
    """MR values have no absolute scale: the default preset (MR default) fits the study's
    percentile window, so the head shows and its brain differs from its scalp."""
    rng = np.random.default_rng(3)
    data = rng.normal(30.0, 10.0, (32, 48, 48)).clip(0)
    z, y, x = np.mgrid[:32, :48, :48]
    head = ((z - 16) / 14) ** 2 + ((y - 24) / 21) ** 2 + ((x - 24) / 19) ** 2 < 1
    brain = ((z - 16) / 11) ** 2 + ((y - 24) / 16) ** 2 + ((x - 24) / 14) ** 2 < 1
    data[head], data[brain] = 3200.0, 1800.0
    obj = create_study_object(bl.context, Volume(data.astype(np.float32), spacing=(3.0, 3.0, 3.0), modality="MR"))
    bl.context.view_layer.objects.active = obj
    assert obj.volumina.preset == "mr-default" and not obj.volumina.absolute_values
    bl.context.scene.volumina_render.transparent = True
    px = render(bl, tmp_path, engine)
    alpha = px[..., 3]
    assert 0.15 < (alpha > 0.5).mean() < 0.8, (alpha > 0.5).mean()       # the head, not the whole frame
    seen = px[..., :3][alpha > 0.5]
    assert seen.std() > 0.02                                              # shading and tissue differ


@pytest.fixture
def aal_like(scene, bl, tmp_path):
    """A 116-label atlas (slabs across x) with an AAL-style names file beside it, on a CT."""
    from volumina.core.io import write_nifti
    from volumina.services.ingest import ImportOptions, import_study
    ct = np.full((20, 24, 116), -1000.0, np.float32)
    ct[2:-2, 2:-2, :] = 40.0
    seg = np.zeros(ct.shape, np.int16)
    for i in range(116):
        seg[2:-2, 2:-2, i] = i + 1
    write_nifti(Volume(ct, spacing=(2.0, 2.0, 2.0)), str(tmp_path / "ct.nii.gz"))
    write_nifti(Volume(seg, spacing=(2.0, 2.0, 2.0)), str(tmp_path / "aal.nii.gz"))
    (tmp_path / "aal.nii.txt").write_text("".join(f"{i} Region_{i} {1000 + i}\n" for i in range(1, 117)))
    obj, _ = import_study(bl.context, str(tmp_path / "ct.nii.gz"),
                          ImportOptions(label_map=str(tmp_path / "aal.nii.gz")))
    return obj


@pytest.mark.parametrize("engine", ENGINES)
def test_a_116_label_atlas_renders_a_structure_by_name(aal_like, bl, tmp_path, engine):
    """'label:Region_90' shows label 90's slab alone: at the image column the front view puts
    x = 89.5 voxels (patient left on the image's right), no other label's."""
    study = Study(aal_like)
    assert len(study.atlas_table()) == 116
    tree = tt.component("label:Region_90", TransferFunction1D([(0, 0.0), (0.5, 1.0), (1, 1.0)],
                                                             [(0, (1, 0.6, 0.2)), (1, (1, 0.6, 0.2))]))
    apply_tree(bl.context, study, tree)
    bl.context.scene.volumina_render.transparent = True
    alpha = render(bl, tmp_path, engine)[..., 3]
    cols = np.nonzero((alpha > 0.2).any(axis=0))[0]
    # one 2 mm slab (seen obliquely: a few columns), not the 232 mm atlas (over 40 columns)
    assert 0 < cols.size <= 10, cols
    # the study is centred; label 90 lies 0.27 of its width toward the patient's left (+x)
    assert cols.mean() > SIZE / 2 + 5, cols


@pytest.mark.parametrize("engine", ENGINES)
def test_labels_preset_colors_each_structure_from_its_table(scene, bl, tmp_path, engine):
    """Three structures numbered 5, 17 and 300 (a FreeSurfer-style table beside the map:
    red, green, blue) side by side across x: the unshaded picture shows red at the image's
    left (patient right), green, then blue, each in its table's hue."""
    from volumina.core.io import write_nifti
    from volumina.services.classification import apply_labels
    from volumina.services.ingest import ImportOptions, import_study
    ct = np.full((16, 16, 48), -1000.0, np.float32)
    seg = np.zeros(ct.shape, np.int16)
    seg[4:12, 4:12, 2:16], seg[4:12, 4:12, 17:31], seg[4:12, 4:12, 32:46] = 5, 17, 300
    write_nifti(Volume(ct, spacing=(2.0, 2.0, 2.0)), str(tmp_path / "ct.nii.gz"))
    write_nifti(Volume(seg, spacing=(2.0, 2.0, 2.0)), str(tmp_path / "aseg.nii.gz"))
    (tmp_path / "aseg_LUT.txt").write_text("0 Unknown 0 0 0 0\n5 Red-Thing 255 0 0 0\n17 Green-Thing 0 255 0 0\n"
                                           "300 Blue-Thing 0 0 255 0\n")
    obj, _ = import_study(bl.context, str(tmp_path / "ct.nii.gz"),
                          ImportOptions(label_map=str(tmp_path / "aseg.nii.gz")))
    bl.context.view_layer.objects.active = obj
    apply_labels(bl.context, Study(obj))
    s = bl.context.scene.volumina_render
    s.look, s.transparent = "unshaded", True
    px = render(bl, tmp_path, engine, quality="final")
    seen = px[..., 3] > 0.5
    rgb = px[..., :3]
    hue = np.argmax(rgb, axis=2)                     # 0 red, 1 green, 2 blue
    dominant = (rgb.max(axis=2) > 1.5 * np.sort(rgb, axis=2)[..., 1] + 0.02) & seen
    cols = {c: np.nonzero(dominant & (hue == c))[1] for c in range(3)}
    assert all(len(v) > 20 for v in cols.values()), {c: len(v) for c, v in cols.items()}
    assert cols[0].mean() < cols[1].mean() < cols[2].mean()
