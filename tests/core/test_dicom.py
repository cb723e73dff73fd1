"""DICOM series reading: geometry from ImagePositionPatient/ImageOrientationPatient."""
import os

import numpy as np
import pydicom
import pytest
from helpers.dicom_factory import write_series
from helpers.paths import SUNNYBROOK
from pydicom.uid import generate_uid

from volumina.core.errors import VolumeReadError
from volumina.core.io import read_dicom, read_volume


def world(vol, z, y, x):
    return (vol.index_to_world() @ np.array([z, y, x, 1.0]))[:3]


def test_shuffled_files_are_ordered_by_position(tmp_path):
    z = np.array([10.0, 12.5, 15.0, 17.5, 20.0])
    order = [3, 0, 4, 1, 2]  # file names sort in this scrambled order
    pix = write_series(tmp_path, [(0, 0, z[k]) for k in order],
                       names=[f"f{i}.dcm" for i in range(5)], slope=2.0, intercept=-1000)
    vol = read_dicom(str(tmp_path))
    assert vol.shape == (5, 16, 12)
    assert vol.spacing == pytest.approx((2.5, 0.8, 0.6))
    assert np.allclose(vol.origin, (0, 0, 10))
    for i, k in enumerate(order):  # slice at z[k] holds the pixels written for it, rescaled
        assert np.array_equal(vol.data[k], pix[i] * 2 - 1000)
    assert vol.modality == "CT" and vol.unit == "HU"


def test_oblique_orientation_places_voxels(tmp_path):
    a = np.deg2rad(30)
    row = np.array([np.cos(a), np.sin(a), 0.0])
    col = np.array([0.0, 0.0, -1.0])       # a coronal-ish oblique plane
    normal = np.cross(row, col)
    p0 = np.array([5.0, -3.0, 40.0])
    write_series(tmp_path, [p0 + normal * 3.0 * k for k in range(4)], iop=(*row, *col))
    vol = read_dicom(str(tmp_path))
    # Independent check: DICOM's own pixel-to-patient formula (PS3.3 C.7.6.2.1.1).
    for (k, r, c) in [(0, 0, 0), (2, 5, 7), (3, 15, 11)]:
        expect = p0 + normal * 3.0 * k + row * 0.6 * c + col * 0.8 * r
        assert np.allclose(world(vol, k, r, c), expect)


def test_gantry_tilt_becomes_a_sheared_slice_axis(tmp_path):
    step = np.array([0.0, 1.2, 3.0])       # slices shifted in y as the gantry tilts
    write_series(tmp_path, [step * k for k in range(6)])
    vol = read_dicom(str(tmp_path))
    assert vol.spacing[0] == pytest.approx(np.linalg.norm(step))
    assert np.allclose(world(vol, 5, 0, 0), step * 5)
    assert np.allclose(world(vol, 5, 3, 2), step * 5 + [2 * 0.6, 3 * 0.8, 0])


def test_uneven_spacing_is_detected(tmp_path):
    write_series(tmp_path, [(0, 0, z) for z in (0, 2, 4, 7, 9)])
    with pytest.raises(VolumeReadError, match="uneven slice spacing"):
        read_dicom(str(tmp_path))


def test_missing_slice_is_named(tmp_path):
    write_series(tmp_path, [(0, 0, z) for z in (0, 2, 4, 8, 10)])
    with pytest.raises(VolumeReadError, match="missing slice between positions 4.00 and 8.00"):
        read_dicom(str(tmp_path))


def test_two_series_are_listed_and_one_can_be_chosen(tmp_path):
    a, b = generate_uid(), generate_uid()
    write_series(tmp_path, [(0, 0, z) for z in range(3)], uid=a, names=["a0", "a1", "a2"])
    write_series(tmp_path, [(0, 0, z) for z in range(4)], uid=b, names=["b0", "b1", "b2", "b3"])
    with pytest.raises(VolumeReadError) as err:
        read_dicom(str(tmp_path))
    assert a in str(err.value) and b in str(err.value) and "2 DICOM series" in str(err.value)
    assert read_dicom(str(tmp_path), series_uid=b).shape[0] == 4


def test_non_dicom_files_are_skipped_and_empty_folder_errors(tmp_path):
    (tmp_path / "README.txt").write_text("not an image")
    with pytest.raises(VolumeReadError, match="no DICOM images"):
        read_volume(str(tmp_path))


def test_cine_series_becomes_4d_ordered_by_trigger_time(tmp_path):
    positions, times = [], []
    for z in range(3):
        for t in (400.0, 0.0, 200.0):       # phases written out of order
            positions.append((0, 0, 5.0 * z))
            times.append(t)
    pix = write_series(tmp_path, positions, trigger_times=times)
    vol = read_dicom(str(tmp_path))
    assert vol.data.shape == (3, 3, 16, 12)
    assert np.allclose(vol.times, [0, 200, 400])
    assert np.array_equal(vol.data[0, 1], pix[4] - 1024)   # z index 1, t = 0 was file 4


def test_enhanced_multiframe_file(tmp_path):
    write_series(tmp_path, [(0, 0, 0)])
    ds = pydicom.dcmread(os.path.join(tmp_path, "img000.dcm"))
    n, rows, cols = 4, int(ds.Rows), int(ds.Columns)
    frames = np.arange(n * rows * cols, dtype=np.int16).reshape(n, rows, cols)
    ds.NumberOfFrames = n
    ds.PixelData = frames[::-1].tobytes()  # stored top-down: positions decrease
    per = []
    for k in range(n):
        f = pydicom.Dataset()
        pos, ori, pvt = pydicom.Dataset(), pydicom.Dataset(), pydicom.Dataset()
        pos.ImagePositionPatient = [0.0, 0.0, 3.0 * (n - 1 - k)]
        ori.ImageOrientationPatient = [1, 0, 0, 0, 1, 0]
        pvt.RescaleSlope, pvt.RescaleIntercept = 1.0, -1024.0
        f.PlanePositionSequence = [pos]
        f.PlaneOrientationSequence = [ori]
        f.PixelValueTransformationSequence = [pvt]
        per.append(f)
    ds.PerFrameFunctionalGroupsSequence = per
    meas = pydicom.Dataset()
    meas.PixelSpacing = [0.5, 0.4]
    shared = pydicom.Dataset()
    shared.PixelMeasuresSequence = [meas]
    ds.SharedFunctionalGroupsSequence = [shared]
    path = os.path.join(tmp_path, "multi.dcm")
    ds.save_as(path, enforce_file_format=False)
    os.remove(os.path.join(tmp_path, "img000.dcm"))
    vol = read_volume(path)
    assert vol.shape == (4, rows, cols)
    assert vol.spacing == pytest.approx((3.0, 0.5, 0.4))
    assert np.array_equal(vol.data, frames - 1024)   # sorted back to increasing z


@pytest.mark.skipif(not os.path.isdir(SUNNYBROOK), reason="../shared/data/sunnybrook is absent")
def test_sunnybrook_cine_is_13_positions_by_20_phases():
    vol = read_volume(SUNNYBROOK)
    assert vol.data.shape == (20, 13, 256, 256)
    assert vol.spacing[1:] == pytest.approx((1.367188, 1.367188))
    assert np.all(np.diff(vol.times) > 0)
    # Independent check: instance 20*(s-1)+p is slice s, phase p; its position must be the
    # volume's slice s (ordered along the normal) or its mirror when the normal runs the
    # other way from instance order.
    first = pydicom.dcmread(os.path.join(SUNNYBROOK, "1.dcm"))
    last = pydicom.dcmread(os.path.join(SUNNYBROOK, "241.dcm"))
    ends = {tuple(np.round(world(vol, z, 0, 0), 2)) for z in (0, 12)}
    assert ends == {tuple(np.round(np.array(first.ImagePositionPatient, float), 2)),
                    tuple(np.round(np.array(last.ImagePositionPatient, float), 2))}
    assert 8.0 < vol.spacing[0] < 12.0


def test_choosing_one_file_reads_its_own_series(tmp_path):
    a, b = generate_uid(), generate_uid()
    write_series(tmp_path, [(0, 0, z) for z in range(3)], uid=a, names=["a0", "a1", "a2"])
    write_series(tmp_path, [(0, 0, z) for z in range(5)], uid=b, names=["b0", "b1", "b2", "b3", "b4"])
    vol = read_volume(os.path.join(tmp_path, "b2"))
    assert vol.shape[0] == 5 and vol.meta["series_uid"] == b
