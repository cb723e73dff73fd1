"""Studies at their full size: budgets per engine known before reading, sparse grids that
render as the dense ones, a warm cache that reads no source voxel."""
import os

import nibabel as nib
import numpy as np
import pytest
from helpers.cli import run_cli
from helpers.images import blender_pixels

from volumina.core import vdb
from volumina.core.derived import FieldOptions
from volumina.core.engines import GPU_TEXTURE_AXIS, voxel_budget
from volumina.core.io import limits
from volumina.core.volume import Volume
from volumina.services import classification, ingest, previews
from volumina.services.ingest import ImportOptions, import_study, import_summary
from volumina.services.render import render_study
from volumina.services.study import Study
from volumina.services.study_object import create_study_object, study_thumbnail_name


def write_nifti(path, data, spacing=(0.8, 0.8, 1.5)):
    nib.save(nib.Nifti1Image(np.asarray(data).T.copy(), np.diag([*spacing, 1.0])), str(path))
    return str(path)


def ball(n=32, air_noise=0.0):
    """A CT-like ball of soft tissue and bone in air (-1024), the air's noise (HU, float
    values) optional."""
    z, y, x = np.mgrid[0:n, 0:n, 0:n]
    r = np.sqrt((z - n / 2) ** 2 + (y - n / 2) ** 2 + (x - n / 2) ** 2) / (n / 2)
    data = np.full((n, n, n), -1024, np.float32 if air_noise else np.int16)
    data[r < 0.8] = 40
    data[(r > 0.6) & (r < 0.8)] = 900
    if air_noise:
        air = r >= 0.8
        data[air] += np.random.default_rng(0).uniform(0, air_noise, int(air.sum())).astype(np.float32)
    return data


def test_a_warm_import_reads_no_source_voxel(scene, bl, tmp_path, monkeypatch):
    path = write_nifti(tmp_path / "ct.nii", ball())
    obj, summary = import_study(bl.context, path)
    assert "read from the cache" not in summary
    first = (tuple(obj.volumina.dims), tuple(obj.volumina.window), obj.data.filepath)

    def refuse(*a, **k):
        raise AssertionError("a warm import read the source")
    monkeypatch.setattr(ingest, "read_volume", refuse)
    previews.drop(study_thumbnail_name(obj.name))
    for o in list(bl.data.objects):
        bl.data.objects.remove(o)
    obj, summary = import_study(bl.context, path)
    assert "read from the cache" in summary
    assert (tuple(obj.volumina.dims), tuple(obj.volumina.window), obj.data.filepath) == first
    assert previews.icon(study_thumbnail_name(obj.name)) is not None       # its pictures came with it
    os.utime(path, ns=(1, 1))                                              # the file changed: read again
    with pytest.raises(AssertionError, match="read the source"):
        import_study(bl.context, path)


def test_fields_asked_again_are_found_not_computed(scene, bl, tmp_path, monkeypatch):
    """The same study (imported again from the cache) asking for the same fields with the
    same options gets the entry an earlier run wrote: no voxel read, no field computed; a
    changed option computes again."""
    path = write_nifti(tmp_path / "ct.nii", ball())
    study = Study(import_study(bl.context, path)[0])
    ranges = classification.attach_fields(bl.context, study, ["gradient_magnitude"])
    first = (study.obj.data.filepath, study.fields)
    for o in list(bl.data.objects):
        bl.data.objects.remove(o)
    study = Study(import_study(bl.context, path)[0])
    assert "gradient_magnitude" not in study.fields

    def refuse(*a, **k):
        raise AssertionError("fields were computed again")
    monkeypatch.setattr(classification, "compute_fields", refuse)
    monkeypatch.setattr(Study, "time_series", refuse)
    assert classification.attach_fields(bl.context, study, ["gradient_magnitude"]) == ranges
    assert (study.obj.data.filepath, study.fields) == first
    with pytest.raises(AssertionError, match="computed again"):
        classification.attach_fields(bl.context, study, ["gradient_magnitude"],
                                     FieldOptions(gradient_method="central"))


def test_the_gpu_engines_limits_are_known_before_reading(scene, bl, tmp_path):
    """From the header alone: a study longer than a 3D texture along one axis is fitted to
    it (the import dialog's line says so before reading); the render downsamples it with
    one note saying from what to what and why."""
    long = np.zeros((4, 4, GPU_TEXTURE_AXIS + 952), np.int16)
    long[:, :, ::7] = 500
    path = write_nifti(tmp_path / "long.nii", long)
    line = import_summary(path, ImportOptions(engine="volumina-gpu"))
    assert line.startswith(f"{GPU_TEXTURE_AXIS + 952} x 4 x 4 voxels") and f"-> {GPU_TEXTURE_AXIS} x" in line
    assert "->" not in import_summary(path, ImportOptions(engine="cycles"))
    done = run_cli("render", "--input", path, "--engine", "volumina-gpu", "--size", "32", "--out", tmp_path / "g.png",
                   cache=tmp_path / "cache")
    assert done.returncode == 0, done.stderr[-500:]
    assert f"downsampled from {GPU_TEXTURE_AXIS + 952} x 4 x 4 to {GPU_TEXTURE_AXIS} x" in done.stdout
    assert f"{GPU_TEXTURE_AXIS} along an axis" in done.stdout


def test_the_gpu_engine_takes_what_its_gpu_allocates(bl, monkeypatch):
    """Asked for more than any test GPU holds (1024^3 voxels: 16 GiB of gradient texels),
    the measure finds a cube whose textures this GPU allocates, the next larger one refused;
    no study is involved (it runs before a file is read)."""
    from volumina.shaders import gpu_common
    monkeypatch.setattr(gpu_common, "_GRID_LIMIT", [])
    monkeypatch.setattr(gpu_common, "gpu_budget", lambda software: 1024 ** 3)
    voxels, why = gpu_common.gpu_grid_limit()
    n = round(voxels ** (1 / 3))
    assert n ** 3 == voxels and 64 < n <= 1024 and f"{voxels:,} voxels" in why
    gpu = gpu_common.gpu_module()
    textures = [gpu.types.GPUTexture((n, n, n), format=fmt) for fmt in gpu_common.GRID_FORMATS]
    del textures
    if n < 1024:                                   # (a GPU of more than 20 GiB takes it all)
        with pytest.raises((ValueError, RuntimeError, SystemError)):
            gpu.types.GPUTexture((int(n / 0.93) + 1,) * 3, format=gpu_common.GRID_FORMATS[0])


def test_cycles_keeps_full_resolution_within_a_share_of_memory(scene, bl, tmp_path, monkeypatch):
    data = ball(48)
    path = write_nifti(tmp_path / "ct.nii", data)
    obj, summary = import_study(bl.context, path)                     # this machine: far within
    assert tuple(obj.volumina.dims) == (48, 48, 48) and "downsampled" not in summary
    monkeypatch.setattr(limits, "DEFAULT_BUDGET", 8 ** 3)                     # a computer of little memory:
    monkeypatch.setattr(limits, "physical_memory", lambda: 48 ** 3 * 4 * 8 // 2)   # half the grid fits
    budget, axis, why = voxel_budget("cycles")
    assert budget == 48 ** 3 // 2 and axis is None
    obj, summary = import_study(bl.context, path)
    assert "downsampled from 48 x 48 x 48" in summary and "eighth of this computer's memory" in summary
    assert np.prod(obj.volumina.dims) <= 48 ** 3 // 2


@pytest.mark.parametrize("engine", ["cycles", "eevee", "volumina-gpu"])
def test_sparse_grids_render_as_the_dense_ones(scene, bl, tmp_path, monkeypatch, engine):
    """Noisy air within half a look-up-table texel of the minimum is written as background:
    the grid holds far fewer active voxels, the picture is the dense grid's."""
    vol = Volume(ball(40, air_noise=0.9), spacing=(1.0, 1.0, 1.0), modality="CT", unit="HU")
    pictures, active = {}, {}
    for mode, fraction in (("sparse", vdb.BACKGROUND_FRACTION), ("dense", 0.0)):
        monkeypatch.setattr(vdb, "BACKGROUND_FRACTION", fraction)
        for o in list(bl.data.objects):
            bl.data.objects.remove(o)
        obj = create_study_object(bl.context, vol, preset="ct-skin-bone")
        assert obj.data.render.clipping == 0.0     # sparse already: Cycles would copy the grid to clip it
        grid = vdb.read_grids(obj.data.filepath)["grids"]["value"]
        active[mode] = int(np.count_nonzero(grid["array"]))
        out = tmp_path / f"{mode}.png"
        render_study(bl.context, str(out), engine, 48, samples=4, study=Study(obj))
        pictures[mode] = blender_pixels(bl, out)[..., :3] / 255.0
    assert active["sparse"] < 0.6 * active["dense"], active
    assert np.abs(pictures["sparse"] - pictures["dense"]).mean() < 0.01
    assert pictures["dense"].std() > 0.02                               # (a picture with something in it)


def test_a_study_larger_than_its_budget_is_downsampled_as_it_is_read(tmp_path):
    """A 200 MB uint16 NIfTI for a budget of 128^3 voxels: the import holds the 8 MB output
    and a slice, not the study: its peak grows by far less than the source's size over
    that of a study already of the budget's size (the same grid rendered)."""
    from helpers.cli import run_cli_peak
    big = np.zeros((400, 512, 512), np.uint16)
    big[100:300, 100:400, 100:400] = 1000
    write_nifti(tmp_path / "big.nii", big)
    write_nifti(tmp_path / "tiny.nii", big[::3, ::4, ::4][:128, :128, :128])
    source = big.nbytes
    del big
    peaks = {}
    for name in ("tiny", "big"):
        done, peaks[name] = run_cli_peak("render", "--input", tmp_path / f"{name}.nii", "--engine", "volumina-ref",
                                         "--size", "16", "--max-voxels", str(128 ** 3), "--out", tmp_path / "r.png",
                                         cache=tmp_path / f"cache-{name}")
        assert done.returncode == 0, done.stderr[-400:]
    assert "as it was read" in done.stdout
    assert peaks["big"] - peaks["tiny"] < 0.25 * source, {k: v / 2**20 for k, v in peaks.items()}
