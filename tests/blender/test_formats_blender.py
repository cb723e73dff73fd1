"""The formats people bring, in Blender, from the UI and the command line: a hospital's
JPEG-lossless CT with its DICOM-SEG rendered structure by structure, its figure's legend
naming what it shows; a micro-CT TIFF stack imported through the dialog with a
TotalSegmentator mask folder (its structures listed in the Study panel); a cryo-EM map shown
enlarged with its true scale; a 16-bit TIFF stack of 512 x 512 x 400 read within the memory
bound of the same study as .nii.gz."""
import os

import bpy
import highdicom as hd
import nibabel as nib
import numpy as np
import pydicom
import pytest
import tifffile
from helpers.cli import run_cli, run_cli_peak
from helpers.compressed_dicom import write_series_gdcm
from helpers.images import blender_pixels
from helpers.layout import draw_panel
from pydicom.sr.codedict import codes

from volumina.core.io import write_nifti
from volumina.core.io.read import read_volume
from volumina.core.volume import Volume
from volumina.panels.import_study_panel import VOLUMINA_PT_structures
from volumina.services.ingest import ImportOptions, import_study
from volumina.services.study import Study
from volumina.services.study_figure import structure_legend

SMALL = ("--size", "64", "--samples", "4")


def ct_with_organs():
    """A CT-like study (air, a soft-tissue body) with two organs: liver and spleen."""
    z, y, x = np.mgrid[0:20, 0:32, 0:32]
    data = np.full((20, 32, 32), -1000, np.int16)
    body = (y - 16) ** 2 + (x - 16) ** 2 < 14 ** 2
    data[body] = 40
    liver = body & (x < 14) & (z > 4) & (z < 15)
    spleen = body & (x > 20) & (y > 10) & (z > 6) & (z < 12)
    data[liver], data[spleen] = 60, 50
    vol = Volume(data, spacing=(2.5, 0.8, 0.8), origin=np.array([-12.8, -12.8, 0.0]))
    return vol, liver, spleen


def write_ct_and_seg(folder):
    vol, liver, spleen = ct_with_organs()
    files = write_series_gdcm(str(folder / "ct"), vol, "jpeg-lossless-sv1")
    src = [pydicom.dcmread(f) for f in files]
    seg = hd.seg.Segmentation(
        source_images=src, pixel_array=np.stack([liver, spleen], -1).astype(np.uint8),
        segmentation_type=hd.seg.SegmentationTypeValues.BINARY,
        segment_descriptions=[hd.seg.SegmentDescription(
            segment_number=i + 1, segment_label=name, segmented_property_category=codes.SCT.Organ,
            segmented_property_type=kind, algorithm_type=hd.seg.SegmentAlgorithmTypeValues.MANUAL,
            display_color=hd.color.CIELabColor(*lab))
            for i, (name, kind, lab) in enumerate([("liver", codes.SCT.Liver, (53.24, 80.09, 67.20)),
                                                   ("spleen", codes.SCT.Spleen, (87.73, -86.18, 83.18))])],
        series_instance_uid=hd.UID(), series_number=2, sop_instance_uid=hd.UID(), instance_number=1,
        manufacturer="t", manufacturer_model_name="t", software_versions="1", device_serial_number="1")
    seg.save_as(str(folder / "seg.dcm"))
    return folder / "ct", folder / "seg.dcm"


def test_a_compressed_ct_with_its_dicom_seg_renders_each_structure_in_its_color(tmp_path):
    ct, seg = write_ct_and_seg(tmp_path)
    out = tmp_path / "organs.png"
    done = run_cli("render", "--input", ct, "--labels", seg, "--preset", "labels", "--engine", "cycles",
                   *SMALL, "--out", out, cache=tmp_path / "cache")
    assert done.returncode == 0, done.stderr
    assert "2 labelled structures" in done.stdout
    px = blender_pixels(bpy, out)[..., :3] / 255.0
    red = (px[..., 0] > 0.3) & (px[..., 1] < 0.5 * px[..., 0]) & (px[..., 2] < 0.5 * px[..., 0])
    green = (px[..., 1] > 0.3) & (px[..., 0] < 0.6 * px[..., 1]) & (px[..., 2] < 0.6 * px[..., 1])
    assert red.sum() > 20 and green.sum() > 5, (red.sum(), green.sum())


def test_a_labelled_figure_has_a_legend_of_what_it_shows(scene, bl, tmp_path):
    ct, seg = write_ct_and_seg(tmp_path)
    obj, summary = import_study(bl.context, str(ct), ImportOptions(label_map=str(seg)))
    study = Study(obj)
    from volumina.services import classification
    classification.apply_labels(bl.context, study)
    legend = structure_legend(study, ["front", "left", "top"])
    assert [name for name, _, _ in legend] == ["liver", "spleen"]          # the larger one first
    assert np.allclose(legend[0][1], (1.0, 0.0, 0.0), atol=0.01)
    assert legend[0][2] > legend[1][2] > 0
    assert structure_legend(study, ["left"])[0][0] in ("liver", "spleen")
    layout = draw_panel(VOLUMINA_PT_structures, bl.context)
    assert "1  liver" in layout.labels and "2  spleen" in layout.labels


def test_a_micro_ct_stack_and_a_mask_folder_through_the_import_operator(scene, bl, tmp_path):
    """A folder of TIFF slices (ImageJ wrote 5 µm pixels and slices) picked in the dialog,
    with a TotalSegmentator-style mask folder on its grid."""
    data = np.full((12, 24, 24), 100, np.uint16)
    data[3:9, 6:18, 6:18] = 3000
    stack = tmp_path / "scan"
    stack.mkdir()
    for z in range(12):
        tifffile.imwrite(stack / f"scan_{z + 1}.tif", data[z], imagej=True, resolution=(200.0, 200.0),
                         metadata={"spacing": 0.005, "unit": "mm"})
    vol = read_volume(str(stack))
    masks = tmp_path / "segmentations"
    masks.mkdir()
    bone = (data > 1000).astype(np.uint8)
    marrow = np.zeros_like(bone)
    marrow[4:8, 9:15, 9:15] = 1
    for name, m in (("bone", bone), ("marrow", marrow)):
        write_nifti(Volume(m, vol.spacing, vol.origin, vol.direction), str(masks / f"{name}.nii.gz"))
    assert bl.ops.volumina.import_volume(filepath=str(stack / "scan_3.tif"), label_map=str(masks)) == {"FINISHED"}
    obj = bl.context.view_layer.objects.active
    s = obj.volumina
    assert tuple(s.dims) == (24, 24, 12) and s.length_scale == 1000.0      # 0.12 mm across: shown 1000 x
    assert np.allclose(s.spacing, 0.005 * 1000.0)
    table = Study(obj).atlas_table()
    assert sorted(e.name for e in table.values()) == ["bone", "marrow"]
    layout = draw_panel(VOLUMINA_PT_structures, bl.context)
    assert any(label.endswith("marrow") for label in layout.labels)


def test_a_cryo_em_map_renders_enlarged_and_says_its_true_size(tmp_path):
    import mrcfile
    z, y, x = np.mgrid[0:32, 0:32, 0:32]
    density = np.exp(-((z - 16) ** 2 + (y - 14) ** 2 + (x - 18) ** 2) / 30.0).astype(np.float32)
    density += np.random.default_rng(0).normal(0, 0.02, density.shape).astype(np.float32)
    with mrcfile.new(str(tmp_path / "emd.map")) as m:
        m.set_data(density)
        m.voxel_size = 1.06
    out = tmp_path / "emd.png"
    done = run_cli("render", "--input", tmp_path / "emd.map", "--engine", "cycles", *SMALL, "--out", out,
                   cache=tmp_path / "cache")
    assert done.returncode == 0, done.stderr
    assert "3.39 nm across" in done.stdout and "1e+08 times enlarged" in done.stdout
    fig = tmp_path / "emd_fig.png"
    done = run_cli("figure", "--input", tmp_path / "emd.map", "--engine", "eevee", "--size", "96", "--views",
                   "front", "--out", fig, cache=tmp_path / "cache")
    assert done.returncode == 0 and os.path.getsize(fig) > 0, done.stderr


@pytest.mark.parametrize("n", [400])
def test_a_16_bit_tiff_stack_reads_within_the_bound_of_the_same_nifti(tmp_path, n):
    """512 x 512 x 400 uint16 (210 MB): read page by page into one uint16 array, as a
    .nii.gz is inflated into its array; peak memory within 10 % of the NIfTI's."""
    rng = np.random.default_rng(0)
    stack = tmp_path / "tiff"
    stack.mkdir()
    page = rng.integers(0, 4000, (512, 512)).astype(np.uint16)
    for z in range(n):
        tifffile.imwrite(stack / f"s{z:04d}.tif", np.roll(page, z, axis=1))
    img = nib.Nifti1Image(np.stack([np.roll(page, z, axis=1) for z in range(n)]).T.copy(), np.eye(4))
    nib.save(img, str(tmp_path / "same.nii.gz"))
    del img
    peaks = {}
    for name, path in (("tiff", stack), ("nifti", tmp_path / "same.nii.gz")):
        done, peak = run_cli_peak("render", "--input", path, "--engine", "volumina-gpu", "--size", "32",
                                  "--out", tmp_path / f"{name}.png", cache=tmp_path / f"cache-{name}")
        assert done.returncode == 0, done.stderr
        peaks[name] = peak
    assert peaks["tiff"] <= 1.1 * peaks["nifti"], {k: v / 2**30 for k, v in peaks.items()}
