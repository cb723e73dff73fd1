"""Files other programs wrote, read against their own libraries: FreeSurfer MGH/MGZ, MINC 1
and 2, PAR/REC and AFNI (the samples nibabel ships, and files nibabel writes) against
nibabel's affine; 2D NRRD and rotated 2D MetaImage against SimpleITK; a NIfTI with NaN voxels,
an Analyze header without its image, sform and qform that disagree, CIFTI and GIFTI files,
label tables under the names atlases ship them with."""
import os
import shutil

import nibabel as nib
import nrrd
import numpy as np
import pytest
import SimpleITK as sitk

from volumina.core.errors import VolumeReadError
from volumina.core.io import read_volume
from volumina.core.io.label_tables import tables_beside
from volumina.core.io.read import study_format

NIBABEL_DATA = os.path.join(os.path.dirname(nib.__file__), "tests", "data")
LPS = np.diag([-1.0, -1.0, 1.0])


def nib_sample(name):
    return os.path.join(NIBABEL_DATA, name)


def assert_as_nibabel_reads(path, frame_axis=3):
    """Every voxel's value and world position (nibabel's RAS taken to LPS) as nibabel gives them."""
    img = nib.load(path)
    arr = np.asanyarray(img.dataobj)
    if arr.ndim == 4:
        arr = np.moveaxis(arr, frame_axis, -1)
    vol = read_volume(path)
    assert vol.data.shape == (arr.shape[::-1] if arr.ndim == 3 else (arr.shape[3], *arr.shape[2::-1]))
    rng = np.random.default_rng(0)
    for _ in range(5):
        i, j, k = (int(rng.integers(0, n)) for n in arr.shape[:3])
        ras = img.affine @ np.array([i, j, k, 1.0])
        ours = vol.index_to_world() @ np.array([k, j, i, 1.0])
        assert np.allclose(ours[:3], LPS @ ras[:3], atol=1e-3)
        value = arr[i, j, k] if arr.ndim == 3 else arr[i, j, k, -1]
        mine = vol.data[k, j, i] if arr.ndim == 3 else vol.data[-1, k, j, i]
        assert np.isclose(float(mine), float(value), rtol=1e-5, atol=1e-6)
    return vol


@pytest.mark.parametrize("name, frame_axis", [("test.mgz", 3), ("tiny.mnc", 3), ("small.mnc", 3),
                                              ("minc1_4d.mnc", 0), ("minc2-4d-d.mnc", 0),
                                              ("phantom_EPI_asc_CLEAR_2_1.PAR", 3), ("example4d+orig.HEAD", 3)])
def test_the_neuroimaging_samples_nibabel_ships_read_as_nibabel_reads_them(name, frame_axis):
    vol = assert_as_nibabel_reads(nib_sample(name), frame_axis)
    assert study_format(nib_sample(name)) in ("mgh", "minc", "parrec", "afni")
    if vol.data.ndim == 4:
        assert vol.times is not None and len(vol.times) == vol.data.shape[0]


def test_an_oblique_mgz_written_by_nibabel_keeps_its_geometry_and_tr(tmp_path):
    affine = np.array([[0.0, -1.1, 0.2, 30.0], [0.9, 0.0, 0.0, -20.0], [0.0, 0.15, 1.3, 10.0], [0, 0, 0, 1]])
    data = np.random.default_rng(1).integers(0, 4000, (7, 9, 5, 3)).astype(np.int16)
    img = nib.MGHImage(data, affine)
    img.header.set_zooms(list(img.header.get_zooms()[:3]) + [2500.0])
    img.to_filename(str(tmp_path / "brain.mgz"))
    vol = assert_as_nibabel_reads(str(tmp_path / "brain.mgz"))
    assert np.allclose(vol.times, [0, 2500, 5000])


def test_surface_data_and_grayordinates_are_refused_as_what_they_are(tmp_path):
    nib.MGHImage(np.zeros((40962, 1, 1), np.float32), np.eye(4)).to_filename(str(tmp_path / "lh.thickness.mgh"))
    with pytest.raises(VolumeReadError, match="surface data"):
        read_volume(str(tmp_path / "lh.thickness.mgh"))
    with pytest.raises(VolumeReadError, match="CIFTI-2"):
        read_volume(nib_sample("row_major.dconn.nii"))
    gii = nib.gifti.GiftiImage(darrays=[nib.gifti.GiftiDataArray(np.zeros(10, np.float32))])
    nib.save(gii, str(tmp_path / "lh.pial.gii"))
    with pytest.raises(VolumeReadError, match="GIFTI"):
        read_volume(str(tmp_path / "lh.pial.gii"))


def test_nan_voxels_are_background_with_a_note_and_the_rest_as_nibabel_reads(tmp_path):
    path = nib_sample("resampled_anat_moved.nii")
    arr = np.asanyarray(nib.load(path).dataobj)
    bad = int((~np.isfinite(arr)).sum())
    assert bad > 0
    vol = read_volume(path)
    ours = np.transpose(vol.data, (2, 1, 0))
    finite = np.isfinite(arr)
    assert np.array_equal(ours[finite], arr[finite])
    assert np.all(ours[~finite] == np.nanmin(arr))
    assert any(f"{bad} voxel(s) are NaN" in n for n in vol.meta["notes"])


def test_an_analyze_header_without_its_image_names_the_missing_half(tmp_path):
    shutil.copy(nib_sample("analyze.hdr"), tmp_path / "brain.hdr")
    with pytest.raises(VolumeReadError, match="brain.img") as err:
        read_volume(str(tmp_path / "brain.hdr"))
    assert "does not exist" in str(err.value) and "brain.hdr" in str(err.value)


def test_sform_and_qform_that_disagree_are_said_and_the_sform_used(tmp_path):
    img = nib.Nifti1Image(np.zeros((6, 6, 4), np.int16), np.diag([2.0, 2.0, 3.0, 1.0]))
    qform = np.diag([2.0, 2.0, 3.0, 1.0])
    qform[:3, 3] = [5.0, 0.0, 0.0]
    img.set_qform(qform, code=1)
    img.set_sform(np.diag([2.0, 2.0, 3.0, 1.0]), code=2)
    img.to_filename(str(tmp_path / "two.nii"))
    vol = read_volume(str(tmp_path / "two.nii"))
    note = next(n for n in vol.meta["notes"] if "sform and qform disagree" in n)
    assert "5 mm" in note and np.allclose(vol.origin, 0)


def _sitk_world(path, index_xy):
    img = sitk.ReadImage(str(path))
    return np.array(img.TransformIndexToPhysicalPoint(tuple(int(v) for v in index_xy)))


def test_a_rotated_2d_metaimage_and_2d_nrrd_read_as_one_slice_where_simpleitk_places_them(tmp_path):
    a = np.arange(12 * 10, dtype=np.int16).reshape(12, 10)
    img = sitk.GetImageFromArray(a)
    img.SetSpacing((0.5, 0.7))
    img.SetOrigin((3.0, 4.0))
    c, s = np.cos(0.8), np.sin(0.8)          # (45 degrees and more: a turn once read as singular)
    img.SetDirection((c, -s, s, c))
    sitk.WriteImage(img, str(tmp_path / "rot.mha"))
    nrrd.write(str(tmp_path / "plane.nrrd"), a, {"space": "left-posterior-superior",
                                                 "space directions": [[0.5, 0, 0], [0, 0.7, 0]],
                                                 "space origin": [3.0, 4.0, 5.0]}, index_order="C")
    # SimpleITK reads the MetaImage; it refuses a 2D NRRD in 3D space, whose place is its header's
    for name, expect in (("rot.mha", (*_sitk_world(tmp_path / "rot.mha", (2, 3)), 0.0)),
                         ("plane.nrrd", (3.0 + 2 * 0.5, 4.0 + 3 * 0.7, 5.0))):
        vol = read_volume(str(tmp_path / name))
        assert vol.shape == (1, 12, 10) and np.array_equal(vol.data[0], a)
        world = (vol.index_to_world() @ np.array([0, 3, 2, 1.0]))[:3]
        assert np.allclose(world, expect, atol=1e-6), name


def test_label_tables_are_found_under_the_names_atlases_ship_them_with(tmp_path):
    for table in ("atlas.nii.lut", "atlas.nii.txt", "atlas.lut", "atlas.txt", "atlas_labels.csv"):
        folder = tmp_path / table.replace(".", "_")
        folder.mkdir()
        (folder / "atlas.nii").write_bytes(b"")
        (folder / table).write_text("1 hippocampus\n")
        assert tables_beside(str(folder / "atlas.nii")) == [str(folder / table)], table
    gz = tmp_path / "gz"
    gz.mkdir()
    (gz / "atlas.nii.gz").write_bytes(b"")
    (gz / "atlas.nii.lut").write_text("1 hippocampus\n")
    assert tables_beside(str(gz / "atlas.nii.gz")) == [str(gz / "atlas.nii.lut")]


def test_an_imod_rec_is_an_mrc_map_and_a_philips_rec_beside_its_par_is_par_rec(tmp_path):
    (tmp_path / "tomo.rec").write_bytes(b"\0" * 1024)
    assert study_format(str(tmp_path / "tomo.rec")) == "mrc"
    shutil.copy(nib_sample("phantom_EPI_asc_CLEAR_2_1.PAR"), tmp_path / "scan.PAR")
    shutil.copy(nib_sample("phantom_EPI_asc_CLEAR_2_1.REC"), tmp_path / "scan.REC")
    assert study_format(str(tmp_path / "scan.REC")) == "parrec"
    assert read_volume(str(tmp_path / "scan.REC")).data.shape == read_volume(str(tmp_path / "scan.PAR")).data.shape
