"""DICOM as devices and other programs write it, read against pydicom (the independent
reader) on the sample files pydicom ships: images without a place in the body (secondary
capture, ultrasound), color (RGB, YBR, palette) never rescaled, RT Dose placed by its grid
frame offsets, nuclear-medicine tomograms, cines as time frames, images stored twice,
objects that hold no image, damaged code streams, files given alone."""
import os
import shutil

import numpy as np
import pydicom
import pytest
from helpers.dicom_factory import write_multiframe, write_series
from pydicom.data import get_testdata_file
from pydicom.dataset import Dataset
from pydicom.encaps import encapsulate, generate_frames
from pydicom.pixels import apply_color_lut
from pydicom.uid import generate_uid

from volumina.core.errors import ParameterError, VolumeReadError
from volumina.core.io import read_volume
from volumina.core.io.units import luma


def world(vol, z, y, x):
    return (vol.index_to_world() @ np.array([z, y, x, 1.0]))[:3]


def alone(tmp_path, name, as_name=None):
    """A pydicom sample copied into a folder of its own."""
    dst = tmp_path / (as_name or name)
    shutil.copy(get_testdata_file(name), dst)
    return str(dst)


def test_an_ultrasound_image_without_position_is_a_slice_at_an_assumed_place(tmp_path):
    path = alone(tmp_path, "examples_rgb_color.dcm")
    vol = read_volume(path)
    ref = pydicom.dcmread(path).pixel_array
    assert vol.shape == (1, 240, 320) and vol.true_color
    assert np.array_equal(vol.data[0], luma(ref))                   # its scalar: the luma
    for k in range(3):
        assert np.array_equal(vol.channels[k].data[0], ref[..., k])  # its colors: the file's
    assert np.allclose(vol.origin, 0) and np.allclose(vol.direction, np.eye(3)[::-1])
    notes = " ".join(vol.meta["notes"])
    assert "no place in the body" in notes and "own colors" in notes and vol.unit == ""


def test_spacing_may_be_given_for_images_without_geometry_and_is_refused_for_the_others(tmp_path):
    path = alone(tmp_path, "examples_rgb_color.dcm")
    vol = read_volume(path, spacing=(2.0, 0.25, 0.3))
    assert vol.spacing == pytest.approx((1.0, 0.25, 0.3))
    with pytest.raises(ParameterError, match="own geometry"):
        read_volume(alone(tmp_path, "CT_small.dcm"), spacing=(1.0, 1.0, 1.0))


def test_palette_color_is_its_palette_s_luma_never_its_indices(tmp_path):
    path = alone(tmp_path, "examples_palette.dcm")
    ds = pydicom.dcmread(path)
    vol = read_volume(path)
    rgb = apply_color_lut(ds.pixel_array, ds)
    for k in range(3):
        assert np.array_equal(vol.channels[k].data[0], rgb[..., k])
    assert np.allclose(vol.data[0], luma(rgb), atol=0.5)
    region = ds.SequenceOfUltrasoundRegions[0]
    assert vol.spacing[1] == pytest.approx(10 * region.PhysicalDeltaY)
    assert any("PALETTE COLOR" in n for n in vol.meta["notes"])


def test_ybr_jpeg_reads_as_the_same_picture_as_its_lossless_rgb(tmp_path):
    rgb = read_volume(alone(tmp_path, "SC_rgb_rle.dcm"))
    for name in ("SC_rgb_dcmtk_+eb+cy+np.dcm", "SC_ybr_full_422_uncompressed.dcm", "SC_rgb_jpeg_dcmtk.dcm"):
        sub = tmp_path / name.replace("+", "_")
        sub.mkdir()
        ybr = read_volume(alone(sub, name))
        assert ybr.shape == rgb.shape and ybr.true_color
        for k in range(3):
            diff = np.abs(ybr.channels[k].data.astype(float) - rgb.channels[k].data)
            assert diff.mean() < 6.0, (name, k, diff.mean())       # (lossy JPEG, chroma subsampled)


def test_a_color_ct_screenshot_gets_no_hounsfield_rescale(tmp_path):
    ds = pydicom.dcmread(get_testdata_file("SC_rgb_rle.dcm"))
    ds.Modality = "CT"
    ds.RescaleSlope, ds.RescaleIntercept = 1.0, -1024.0
    ds.save_as(tmp_path / "color_ct.dcm", enforce_file_format=False)
    vol = read_volume(str(tmp_path / "color_ct.dcm"))
    assert vol.unit != "HU" and vol.data.min() >= 0 and max(c.data.max() for c in vol.channels) == 255


def test_rt_dose_is_placed_by_its_grid_frame_offsets_and_scaled_to_its_unit(tmp_path):
    path = alone(tmp_path, "rtdose.dcm")
    ds = pydicom.dcmread(path)
    vol = read_volume(path)
    n = int(ds.NumberOfFrames)
    assert vol.shape == (n, int(ds.Rows), int(ds.Columns)) and vol.modality == "RTDOSE"
    assert np.allclose(vol.data, ds.pixel_array * float(ds.DoseGridScaling), rtol=1e-6)
    ipp = np.array(ds.ImagePositionPatient, float)
    offsets = np.array(ds.GridFrameOffsetVector, float)
    for k in (0, 7, n - 1):
        expect = ipp + offsets[k] * np.array([0, 0, 1.0]) + np.array([3 * 10.0, 2 * 10.0, 0])
        assert np.allclose(world(vol, k, 2, 3), expect, atol=1e-3)


def test_rt_dose_in_grays_says_so_and_absolute_offsets_are_read_as_coordinates(tmp_path):
    ds = pydicom.dcmread(get_testdata_file("rtdose.dcm"))
    ds.DoseUnits = "GY"
    z0 = float(ds.ImagePositionPatient[2])
    ds.GridFrameOffsetVector = [z0 + 5.0 * k for k in range(int(ds.NumberOfFrames))]
    ds.save_as(tmp_path / "dose.dcm", enforce_file_format=False)
    vol = read_volume(str(tmp_path / "dose.dcm"))
    assert vol.unit == "Gy" and vol.spacing[0] == pytest.approx(5.0)
    assert world(vol, 4, 0, 0)[2] == pytest.approx(z0 + 20.0)


def _nm_tomogram(path, frames):
    ds = pydicom.dcmread(get_testdata_file("CT_small.dcm"))
    n, rows, cols = frames.shape
    ds.Modality = "NM"
    ds.ImageType = ["ORIGINAL", "PRIMARY", "RECON TOMO", "EMISSION"]
    for kw in ("ImagePositionPatient", "ImageOrientationPatient", "RescaleSlope", "RescaleIntercept"):
        delattr(ds, kw)
    det = Dataset()
    det.ImageOrientationPatient = [0.0, 1.0, 0.0, 0.0, 0.0, -1.0]        # a sagittal tomogram
    det.ImagePositionPatient = [-50.0, -60.0, 70.0]
    ds.DetectorInformationSequence = [det]
    ds.SpacingBetweenSlices = 4.42
    ds.PixelSpacing = [4.42, 4.42]
    ds.NumberOfFrames = n
    ds.Rows, ds.Columns = rows, cols
    ds.BitsAllocated, ds.BitsStored, ds.HighBit, ds.PixelRepresentation = 16, 16, 15, 0
    ds.PixelData = frames.astype(np.uint16).tobytes()
    ds.save_as(path, enforce_file_format=False)


def test_a_nuclear_medicine_tomogram_is_placed_by_its_detector_and_slice_spacing(tmp_path):
    frames = np.random.default_rng(3).integers(0, 900, (6, 8, 10))
    _nm_tomogram(tmp_path / "nm.dcm", frames)
    vol = read_volume(str(tmp_path / "nm.dcm"))
    assert vol.shape == (6, 8, 10) and np.array_equal(vol.data, frames)
    row, col = np.array([0.0, 1, 0]), np.array([0.0, 0, -1])
    expect = np.array([-50.0, -60.0, 70.0]) + 3 * 4.42 * np.cross(row, col) + 5 * 4.42 * col + 2 * 4.42 * row
    assert np.allclose(world(vol, 3, 5, 2), expect, atol=1e-3)


def test_an_ultrasound_cine_is_a_2d_image_through_time(tmp_path):
    path = alone(tmp_path, "examples_ybr_color.dcm")
    ds = pydicom.dcmread(path)
    vol = read_volume(path)
    assert vol.data.shape == (30, 1, 240, 320) and vol.true_color
    assert np.allclose(vol.times, np.arange(30) * float(ds.FrameTime))
    assert np.array_equal(vol.channels[1].data[7, 0], ds.pixel_array[7][..., 1])
    assert np.array_equal(vol.data[7, 0], luma(ds.pixel_array[7]))


def test_a_multiframe_file_without_functional_groups_is_a_stack_with_its_assumption_said(tmp_path):
    path = alone(tmp_path, "SC_rgb_rle_2frame.dcm")
    vol = read_volume(path)
    assert vol.shape == (2, 100, 100)
    rgb = pydicom.dcmread(path).pixel_array
    assert np.array_equal(vol.data, luma(rgb)) and np.array_equal(vol.channels[2].data, rgb[..., 2])
    assert any("carry no positions" in n for n in vol.meta["notes"])


def test_one_image_stored_in_several_encodings_is_read_once_and_the_file_given_kept(tmp_path):
    names = ["MR_small.dcm", "MR_small_RLE.dcm", "MR_small_jpeg_ls_lossless.dcm", "MR_small_bigendian.dcm"]
    for name in names:
        shutil.copy(get_testdata_file(name), tmp_path / name)
    ref = pydicom.dcmread(get_testdata_file("MR_small.dcm")).pixel_array
    for given in names[1:3]:
        vol = read_volume(str(tmp_path / given))
        assert vol.shape == (1, 64, 64) and np.array_equal(vol.data[0], ref)
        note = next(n for n in vol.meta["notes"] if "stored 4 times" in n)
        assert f"'{given}'" in note and all(n in note for n in names if n != given)
    folder = read_volume(str(tmp_path))                   # the folder: one image too
    assert folder.shape == (1, 64, 64)


@pytest.mark.parametrize("name, kind", [("rtplan.dcm", "an RT Plan"), ("test-SR.dcm", "a Comprehensive SR"),
                                        ("waveform_ecg.dcm", "12-lead ECG Waveform"),
                                        ("reportsi.dcm", "a Basic Text SR")])
def test_objects_that_hold_no_image_say_so_and_name_the_file(tmp_path, name, kind):
    path = alone(tmp_path, name)
    with pytest.raises(VolumeReadError, match="holds no image") as err:
        read_volume(path)
    assert kind in str(err.value) and path in str(err.value)


def test_a_folder_of_plans_and_reports_names_what_it_holds(tmp_path):
    alone(tmp_path, "rtplan.dcm")
    alone(tmp_path, "test-SR.dcm")
    with pytest.raises(VolumeReadError, match="no DICOM images") as err:
        read_volume(str(tmp_path))
    assert "RT Plan" in str(err.value) and "Comprehensive SR" in str(err.value)


def test_a_segmentation_given_as_a_study_says_to_give_it_as_labels(tmp_path):
    with pytest.raises(VolumeReadError, match="--labels"):
        read_volume(alone(tmp_path, "liver_1frame.dcm"))


def _truncated(src, dst, keep=0.6):
    ds = pydicom.dcmread(get_testdata_file(src))
    n = int(ds.get("NumberOfFrames", 1) or 1)
    frame = next(generate_frames(ds.PixelData, number_of_frames=n))
    cut = frame[:int(len(frame) * keep) // 2 * 2]
    ds.PixelData = encapsulate([cut])
    ds.save_as(dst, enforce_file_format=False)
    return str(dst)


@pytest.mark.parametrize("src", ["SC_rgb_jpeg_dcmtk.dcm", "MR_small_jpeg_ls_lossless.dcm", "SC_rgb_jpeg_gdcm.dcm",
                                 "MR_small_jp2klossless.dcm"])
def test_a_truncated_code_stream_is_damage_named_with_its_file(tmp_path, src):
    path = _truncated(src, tmp_path / "cut.dcm")
    with pytest.raises(VolumeReadError, match="damaged or truncated") as err:
        read_volume(path)
    assert path in str(err.value)


def test_a_file_with_an_empty_series_uid_is_read_alone(tmp_path):
    write_series(tmp_path, [(0, 0, z) for z in range(3)])
    ds = pydicom.dcmread(get_testdata_file("CT_small.dcm"))
    ds.SeriesInstanceUID = ""
    ds.save_as(tmp_path / "lonely.dcm", enforce_file_format=False)
    vol = read_volume(str(tmp_path / "lonely.dcm"))
    assert vol.shape == (1, 128, 128)
    assert np.array_equal(vol.data[0], ds.pixel_array + int(ds.RescaleIntercept))


def test_a_shared_series_uid_does_not_pull_in_another_study_s_images(tmp_path):
    uid = generate_uid()
    write_series(tmp_path, [(0, 0, z) for z in range(4)], uid=uid)
    other = pydicom.dcmread(get_testdata_file("MR_small.dcm"))
    other.SeriesInstanceUID = uid
    other.save_as(tmp_path / "other.dcm", enforce_file_format=False)
    vol = read_volume(str(tmp_path / "img001.dcm"))
    assert vol.shape == (4, 16, 12)
    assert any("other.dcm" in n and "left out" in n for n in vol.meta["notes"])
    alone_mr = read_volume(str(tmp_path / "other.dcm"))
    assert alone_mr.shape == (1, 64, 64) and alone_mr.modality == "MR"


def test_a_folder_of_images_without_positions_is_stacked_in_instance_order(tmp_path):
    ds = pydicom.dcmread(get_testdata_file("CT_small.dcm"))
    uid = generate_uid()
    rng = np.random.default_rng(5)
    stack = rng.integers(0, 1000, (3, 128, 128)).astype(np.int16)
    for k, number in enumerate([3, 1, 2]):
        d = pydicom.dcmread(get_testdata_file("CT_small.dcm"))
        del d.ImagePositionPatient, d.ImageOrientationPatient
        d.SeriesInstanceUID, d.SOPInstanceUID, d.InstanceNumber = uid, generate_uid(), number
        d.SpacingBetweenSlices = 2.5
        d.PixelData = stack[number - 1].tobytes()
        d.save_as(tmp_path / f"f{k}.dcm", enforce_file_format=False)
    vol = read_volume(str(tmp_path))
    assert vol.shape == (3, 128, 128) and vol.spacing[0] == pytest.approx(2.5)
    assert np.array_equal(vol.data, stack + int(ds.RescaleIntercept))
    assert any("InstanceNumber" in n for n in vol.meta["notes"])


def test_a_choose_one_line_stays_short_with_many_series(tmp_path):
    for k in range(30):
        write_series(tmp_path / f"s{k}", [(0, 0, 0)])
        shutil.move(str(tmp_path / f"s{k}" / "img000.dcm"), str(tmp_path / f"s{k}.dcm"))
    with pytest.raises(VolumeReadError, match="30 DICOM series") as err:
        read_volume(str(tmp_path))
    assert len(str(err.value)) < 700 and "24 more" in str(err.value)


def test_frames_with_two_pixel_spacings_are_refused_naming_the_field(tmp_path):
    path = tmp_path / "two_spacings.dcm"
    write_multiframe(path, np.zeros((3, 16, 12)))
    ds = pydicom.dcmread(path)
    meas = Dataset()
    meas.PixelSpacing = [0.4, 0.4]
    ds.PerFrameFunctionalGroupsSequence[1].PixelMeasuresSequence = [meas]
    ds.save_as(path, enforce_file_format=False)
    with pytest.raises(VolumeReadError, match="PixelSpacing"):
        read_volume(str(path))


def test_sample_files_given_alone_name_themselves_in_any_error(tmp_path):
    """Every sample pydicom ships, read from pydicom's own folder (many share series UIDs):
    an error names the file given, never another one."""
    folder = os.path.dirname(get_testdata_file("CT_small.dcm"))
    for name in sorted(os.listdir(folder)):
        if not name.endswith(".dcm"):
            continue
        path = os.path.join(folder, name)
        try:
            read_volume(path)
        except VolumeReadError as err:
            assert name in str(err), (name, str(err))
