"""Blender glue: study objects, material, renders in Cycles and EEVEE, errors, command line."""
import json
import os

import numpy as np
import pytest
from helpers.bad_inputs import build
from helpers.cli import run_cli

from volumina.core import fields as field_math
from volumina.core import vdb
from volumina.core.derived import compute_fields
from volumina.core.io import ct_head_phantom, write_nifti, write_npz
from volumina.core.transfer import preset
from volumina.core.volume import Volume
from volumina.services.render import render_study
from volumina.services.study import Study


def load_phantom(bpy, preset="ct-bone", size=40):
    assert bpy.ops.volumina.load_sample(sample="phantom", phantom_size=size, preset=preset) == {"FINISHED"}
    return bpy.context.view_layer.objects.active


def render_pixels(bpy, path, engine, size=64, samples=8):
    bpy.context.scene.volumina_render.transparent = True
    render_study(bpy.context, str(path), engine, size, samples, "preview")
    img = bpy.data.images.load(str(path))
    px = np.array(img.pixels[:], dtype=np.float32).reshape(size, size, 4)
    bpy.data.images.remove(img)
    return px


def test_study_object_has_true_size_and_facts(scene, bl):
    obj = load_phantom(bl)
    assert obj.type == "VOLUME" and obj.volumina.is_study
    assert {g.name for g in obj.data.grids} == {"value"}
    # 240 mm field of view at 0.001 units per mm: 0.24 units across (the grid's active part
    # is a little smaller: air voxels are inactive).
    assert max(obj.dimensions) == pytest.approx(0.24, rel=0.08)
    assert tuple(obj.volumina.dims) == (40, 40, 40)
    assert obj.volumina.value_min == -1000 and obj.volumina.value_max == 1200


def test_material_reads_the_density_grid_through_the_lut(scene, bl):
    obj = load_phantom(bl)
    mat = obj.data.materials[0]
    nodes = mat.node_tree.nodes
    assert nodes["Value grid"].attribute_name == "value"
    vol = next(n for n in nodes if n.bl_idname == "ShaderNodeVolumePrincipled")
    assert vol.inputs["Density Attribute"].default_value == ""
    lut = np.array(nodes["Transfer function"].image.pixels[:]).reshape(-1, 4)
    expect = preset("ct-bone").lut(lut.shape[0], (-1000, 1200))
    assert np.allclose(lut, expect, atol=1e-6)
    obj.volumina.preset = "ct-skin-bone"           # the panel's preset switch rebakes it
    lut2 = np.array(nodes["Transfer function"].image.pixels[:]).reshape(-1, 4)
    assert np.allclose(lut2, preset("ct-skin-bone").lut(lut.shape[0], (-1000, 1200)), atol=1e-6)


@pytest.mark.parametrize("engine", ["cycles", "eevee"])
def test_render_shows_opaque_skull_on_empty_background(scene, bl, tmp_path, engine):
    load_phantom(bl, preset="ct-bone")
    px = render_pixels(bl, tmp_path / f"{engine}.png", engine)
    alpha = px[..., 3]
    corners = np.concatenate([alpha[:6, :6].ravel(), alpha[-6:, -6:].ravel(),
                              alpha[:6, -6:].ravel(), alpha[-6:, :6].ravel()])
    assert corners.max() < 0.02                      # nothing rendered outside the head
    centre = px[24:40, 24:40]
    assert centre[..., 3].mean() > 0.95              # the skull is opaque
    assert centre[..., :3].mean() > 0.25             # and lit: bone color, not black
    # the head fills a plausible share of the frame (front 3/4 view of a 24 cm cube)
    covered = (alpha > 0.5).mean()
    assert 0.15 < covered < 0.8


def test_clearer_preset_lets_more_light_through(scene, bl, tmp_path):
    load_phantom(bl, preset="ct-bone")
    opaque = render_pixels(bl, tmp_path / "a.png", "cycles")[..., 3]
    bl.context.view_layer.objects.active.volumina.opacity_scale = 0.02
    faint = render_pixels(bl, tmp_path / "b.png", "cycles")[..., 3]
    assert faint.mean() < 0.8 * opaque.mean()


def test_bad_input_reports_and_leaves_the_scene_unchanged(scene, bl, tmp_path):
    bpy = bl
    load_phantom(bpy)
    before = ({o.name for o in bpy.data.objects}, len(bpy.data.volumes), len(bpy.data.materials),
              len(bpy.data.images))
    cache = os.environ["VOLUMINA_CACHE"]
    cached = set(os.listdir(cache))
    bad = tmp_path / "nan.npy"
    np.save(bad, np.full((4, 4, 4), np.nan, np.float32))
    with pytest.raises(RuntimeError, match="NaN or infinite"):
        bpy.ops.volumina.import_volume(filepath=str(bad))
    after = ({o.name for o in bpy.data.objects}, len(bpy.data.volumes), len(bpy.data.materials),
             len(bpy.data.images))
    assert after == before and set(os.listdir(cache)) == cached


def test_import_operator_reads_a_file_and_downsamples_to_budget(scene, bl, tmp_path):
    path = tmp_path / "head.nii.gz"
    write_nifti(ct_head_phantom(32), str(path))
    assert bl.ops.volumina.import_volume(filepath=str(path), max_voxels=16 ** 3) == {"FINISHED"}
    obj = bl.context.view_layer.objects.active
    assert np.prod(obj.volumina.dims) <= 16 ** 3
    assert max(obj.dimensions) == pytest.approx(0.24, rel=0.15)


def test_cli_renders_and_fails_clearly(tmp_path):
    out = tmp_path / "p.png"
    ok = run_cli("render", "--sample", "phantom", "--phantom-size", "24", "--engine", "cycles",
                 "--size", "32", "--samples", "2", "--out", str(out),
                 env={"VOLUMINA_CACHE": str(tmp_path / "c")})
    assert ok.returncode == 0, ok.stderr
    assert out.is_file() and str(out) in ok.stdout
    missing = run_cli("render", "--input", str(tmp_path / "none.nii"), "--out", str(tmp_path / "x.png"))
    assert missing.returncode == 2
    assert missing.stderr.strip().splitlines()[-1].startswith("volumina: error:")
    assert "does not exist" in missing.stderr
    bad_arg = run_cli("render", "--engine", "povray")
    assert bad_arg.returncode == 2 and "invalid choice" in bad_arg.stderr
    assert not (tmp_path / "x.png").exists()
    helped = run_cli("render", "--help")
    assert helped.returncode == 0 and "--preset" in helped.stdout


def test_time_series_becomes_a_volume_sequence(scene, bl, tmp_path):
    frames = np.stack([np.pad(np.full((4, 4, 4), 100.0 * (t + 1), np.float32), 2) for t in range(3)])
    path = tmp_path / "cine.nii.gz"
    write_nifti(Volume(data=frames, times=[0, 30, 60]), str(path))
    assert bl.ops.volumina.import_volume(filepath=str(path)) == {"FINISHED"}
    obj = bl.context.view_layer.objects.active
    data = obj.data
    assert data.is_sequence and data.frame_duration == 3 and obj.volumina.frames == 3
    assert data.filepath.endswith("_0001.vdb")
    for frame in (1, 3):
        bl.context.scene.frame_set(frame)
        shown = obj.evaluated_get(bl.context.evaluated_depsgraph_get()).data.grids
        assert shown.frame_filepath.endswith(f"_{frame:04d}.vdb") and shown.is_loaded
    bl.context.scene.frame_set(1)


def test_every_engine_renders_the_scene_frame_of_a_time_series(scene, bl, tmp_path):
    """A cube that grows from frame to frame: Volumina's engines show the frame the scene is
    on, as Cycles does (not always the first), and the CLI's --frame picks it."""
    halves = (3, 6, 9)
    frames = np.zeros((3, 24, 24, 24), np.float32)
    for t, h in enumerate(halves):
        frames[t, 12 - h:12 + h, 12 - h:12 + h, 12 - h:12 + h] = 1500.0
    path = tmp_path / "grow.nii.gz"
    write_nifti(Volume(data=frames - 1000.0, times=[0, 30, 60], modality="CT", unit="HU"), str(path))
    assert bl.ops.volumina.import_volume(filepath=str(path), preset="ct-bone") == {"FINISHED"}
    cover = {}
    for frame in (1, 3):
        bl.context.scene.frame_set(frame)
        for engine in ("volumina-ref", "volumina-gpu", "cycles"):
            px = render_pixels(bl, tmp_path / f"{engine}_{frame}.png", engine, 32, 4)
            cover[engine, frame] = float((px[..., 3] > 0.5).mean())
    bl.context.scene.frame_set(1)
    for engine in ("volumina-ref", "volumina-gpu", "cycles"):
        assert cover[engine, 3] > 4 * cover[engine, 1] > 0, cover      # (18/6)^2 = 9 times the area
        assert abs(cover[engine, 3] - cover["cycles", 3]) < 0.1, cover
    out = tmp_path / "cli.png"
    done = run_cli("render", "--input", path, "--frame", 3, "--engine", "volumina-ref", "--size", 32,
                   "--transparent", "--out", out)
    assert done.returncode == 0, done.stderr
    img = bl.data.images.load(str(out))
    alpha = np.array(img.pixels[:], np.float32).reshape(32, 32, 4)[..., 3]
    bl.data.images.remove(img)
    assert abs(float((alpha > 0.5).mean()) - cover["volumina-ref", 3]) < 0.02
    bad = run_cli("render", "--input", path, "--frame", 4, "--engine", "volumina-ref", "--out", out)
    assert bad.returncode == 2 and "3 frame(s)" in bad.stderr


def test_no_axis_swap_or_squash(scene, bl, tmp_path):
    """An anisotropic block must come out with its true extent on each Blender axis.
    (Blender bounds a grid by its 8^3 leaf nodes, so the shape is a multiple of 8.)"""
    rng = np.random.default_rng(5)
    data = (1.0 + rng.random((8, 16, 32))).astype(np.float32)   # z, y, x; nothing at 0
    vol = Volume(data=data, spacing=(3.0, 2.0, 1.5))            # x 48, y 32, z 24 mm
    path = tmp_path / "block.npz"
    write_npz(vol, str(path))
    assert bl.ops.volumina.import_volume(filepath=str(path)) == {"FINISHED"}
    obj = bl.context.view_layer.objects.active
    assert np.allclose(np.array(obj.dimensions), [0.048, 0.032, 0.024], atol=0.0031)


def test_isotropic_import_resamples_to_the_finest_spacing(scene, bl, tmp_path):
    vol = Volume(data=np.ones((6, 16, 16), np.int16), spacing=(4.0, 1.0, 1.0))
    path = tmp_path / "aniso.npz"
    write_npz(vol, str(path))
    assert bl.ops.volumina.import_volume(filepath=str(path), isotropic=True) == {"FINISHED"}
    s = bl.context.view_layer.objects.active.volumina
    assert tuple(s.dims) == (16, 16, 24) and np.allclose(s.spacing, (1.0, 1.0, 1.0))


def test_import_with_a_label_map_attaches_its_atlas(scene, bl, tmp_path):
    vol = ct_head_phantom(16)
    study, seg_path = tmp_path / "head.nii.gz", tmp_path / "seg.nii.gz"
    write_nifti(vol, str(study))
    seg = np.zeros(vol.shape, np.int16)
    seg[4:12, 4:12, 4:12] = 2
    write_nifti(Volume(data=seg, spacing=vol.spacing, origin=vol.origin, direction=vol.direction), str(seg_path))
    assert bl.ops.volumina.import_volume(filepath=str(study), label_map=str(seg_path)) == {"FINISHED"}
    obj = bl.context.view_layer.objects.active
    atlas = json.loads(obj["volumina_atlas"])
    assert atlas["bits"] == 1 and list(atlas["table"]) == ["2"] and atlas["table"]["2"][0] == "label 2"
    assert "label_bit_0" in {g.name for g in obj.data.grids}
    from volumina.services.study import Study
    assert np.array_equal(Study(obj).volume().label_mask("label 2"), (seg == 2).astype(np.uint8))


def test_fields_of_a_time_series_are_computed_frame_by_frame(scene, bl, tmp_path):
    """A moving sphere over 3 frames: each frame's file gets that frame's gradient
    magnitude (core computes them frame by frame; the sequence's files are rewritten)."""
    g = np.arange(24)
    z, y, x = np.meshgrid(g, g, g, indexing="ij")
    frames = np.stack([np.where((z - 12) ** 2 + (y - 12) ** 2 + (x - 8 - 4 * t) ** 2 < 25, 200.0, 0.0)
                       for t in range(3)]).astype(np.float32)
    cine = Volume(data=frames, times=[0, 40, 80])
    core = compute_fields(cine, ["gradient_magnitude"])["gradient_magnitude"]
    assert core.shape == (3, 24, 24, 24)
    for t in range(3):
        np.testing.assert_allclose(core[t], field_math.gradient_magnitude(Volume(frames[t]), method="sobel27"),
                                   rtol=1e-6)
    path = tmp_path / "cine.nii.gz"
    write_nifti(cine, str(path))
    assert bl.ops.volumina.import_volume(filepath=str(path)) == {"FINISHED"}
    obj = bl.context.view_layer.objects.active
    assert bl.ops.volumina.compute_fields(fields={"gradient_magnitude"}) == {"FINISHED"}
    files = Study(obj).frame_files()
    assert len(files) == 3 and all(os.path.isfile(f) for f in files)
    peaks = []
    for t, f in enumerate(files):
        grid = vdb.read_grids(f)["grids"]["gradient_magnitude"]
        a = grid["array"]
        peaks.append(np.unravel_index(np.argmax(a), a.shape)[2] + grid["origin_index"][2])
        assert a.max() == pytest.approx(core[t].max(), rel=1e-5)
    assert peaks[0] < peaks[1] < peaks[2]                 # the field moves with the sphere


def test_hostile_files_in_the_ui_are_one_report_each(scene, bl, tmp_path):
    """What the CLI refuses in one line, the operators report as one error, the scene unchanged."""
    bpy = bl
    load_phantom(bpy)
    cases = build(tmp_path)
    bad_trees = [c.args[c.args.index("--tf") + 1] for c in cases if c.name.startswith("tf-")]
    bad_studies = [c.args[c.args.index("--input") + 1] for c in cases
                   if c.name.startswith(("nifti-", "npy-", "npz-", "nrrd-", "inv3-", "dicom-"))]
    assert len(bad_trees) == 3 and len(bad_studies) >= 12
    state = ({o.name for o in bpy.data.objects}, len(bpy.data.volumes), len(bpy.data.materials))
    for path in bad_trees:
        with pytest.raises(RuntimeError, match=r"^Error: Volumina: ") as err:
            bpy.ops.volumina.load_transfer_tree(filepath=path)
        assert "Traceback" not in str(err.value) and str(err.value).count("\n") <= 1, path
    for path in bad_studies:
        with pytest.raises(RuntimeError, match=r"^Error: Volumina: ") as err:
            bpy.ops.volumina.import_volume(filepath=path)
        assert "Traceback" not in str(err.value), path
    assert ({o.name for o in bpy.data.objects}, len(bpy.data.volumes), len(bpy.data.materials)) == state
