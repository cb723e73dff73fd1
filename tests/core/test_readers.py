"""NIfTI, NRRD, InVesalius, NumPy and raw readers, and the Volume checks on bad input."""
import io
import os
import plistlib
import tarfile

import nibabel as nib
import nrrd
import numpy as np
import pytest

from volumina.core.errors import ParameterError, VolumeDataError, VolumeReadError
from volumina.core.io import ct_head_phantom, read_raw, read_volume, write_nifti
from volumina.core.io.samples import ct_head_path
from volumina.core.volume import Volume

RAS_TO_LPS = np.diag([-1, -1, 1, 1.0])


def world(vol, z, y, x):
    return (vol.index_to_world() @ np.array([z, y, x, 1.0]))[:3]


def oblique_affine():
    rot, _ = np.linalg.qr(np.random.default_rng(1).normal(size=(3, 3)))
    a = np.eye(4)
    a[:3, :3] = rot @ np.diag([0.7, 1.1, 2.5])
    a[:3, 3] = (12.0, -40.0, 7.5)
    return a


def test_nifti_affine_matches_nibabel(tmp_path):
    data = np.random.default_rng(0).integers(-100, 100, (5, 6, 7)).astype(np.int16)  # i, j, k
    aff = oblique_affine()
    path = str(tmp_path / "a.nii.gz")
    nib.save(nib.Nifti1Image(data, aff), path)
    vol = read_volume(path)
    assert vol.shape == (7, 6, 5)
    for i, j, k in [(0, 0, 0), (4, 5, 6), (2, 1, 3)]:
        ras = nib.affines.apply_affine(aff, (i, j, k))
        assert np.allclose(world(vol, k, j, i), (RAS_TO_LPS[:3, :3] @ ras))
        assert vol.data[k, j, i] == data[i, j, k]


def test_nifti_round_trip_through_writer(tmp_path):
    vol = ct_head_phantom(16)
    vol.direction = np.linalg.qr(np.random.default_rng(2).normal(size=(3, 3)))[0]
    path = str(tmp_path / "p.nii")
    write_nifti(vol, path)
    back = read_volume(path)
    assert np.allclose(back.index_to_world(), vol.index_to_world())
    assert np.array_equal(back.data, vol.data)


def test_nifti_4d_example_from_nibabel():
    path = os.path.join(os.path.dirname(nib.__file__), "tests", "data", "example4d.nii.gz")
    img = nib.load(path)
    vol = read_volume(path)
    assert vol.shape == tuple(reversed(img.shape[:3])) and vol.is_time_series
    assert vol.data.shape[0] == img.shape[3]
    assert np.all(np.diff(vol.times) > 0)


def test_truncated_nifti_is_reported(tmp_path):
    path = tmp_path / "t.nii"
    nib.save(nib.Nifti1Image(np.ones((20, 20, 20), np.float32), np.eye(4)), str(path))
    raw = path.read_bytes()
    path.write_bytes(raw[: len(raw) // 2])
    with pytest.raises(VolumeReadError, match="truncated"):
        read_volume(str(path))


@pytest.mark.parametrize("offset", [np.inf, -np.inf, np.nan])
def test_a_nifti_vox_offset_that_is_no_number_is_named(tmp_path, offset):
    """nibabel turns vox_offset into an int as it loads (an OverflowError for infinity):
    the error names the field from the header as stored (found by tests/core/test_fuzz.py)."""
    from helpers.bad_values import nifti_bytes
    path = tmp_path / "offset.nii"
    path.write_bytes(nifti_bytes((8, 8, 8), vox_offset=offset))
    with pytest.raises(VolumeReadError, match="vox_offset"):
        read_volume(str(path))


def test_nrrd_space_directions_in_ras(tmp_path):
    data = np.arange(4 * 5 * 6, dtype=np.float32).reshape(4, 5, 6)  # z, y, x (C order)
    header = {"space": "right-anterior-superior",
              "space directions": np.diag([0.5, 0.75, 2.0]),    # x, y, z (file order)
              "space origin": np.array([10.0, 20.0, 30.0])}
    path = str(tmp_path / "v.nrrd")
    nrrd.write(path, data, header, index_order="C")
    vol = read_volume(path)
    assert vol.shape == (4, 5, 6) and vol.spacing == pytest.approx((2.0, 0.75, 0.5))
    # RAS (10 + 0.5 x, 20 + 0.75 y, 30 + 2 z) -> LPS negates x and y
    assert np.allclose(world(vol, 3, 4, 5), (-(10 + 2.5), -(20 + 3.0), 30 + 6.0))
    assert vol.data[3, 4, 5] == data[3, 4, 5]


def make_inv3(path, shape=(6, 8, 10), escape=False, truncate=False):
    data = np.arange(np.prod(shape), dtype=np.int16).reshape(shape)
    mask = np.zeros(tuple(s + 1 for s in shape), np.uint8)
    mask[0, :, :] = 1                      # the padding row InVesalius keeps
    mask[1 + 2:1 + 4, 1 + 3:1 + 5, 1 + 1:1 + 6] = 255
    main = {"matrix": {"dtype": "int16", "filename": "matrix.dat", "shape": list(shape)},
            "spacing": [0.5, 0.6, 1.5], "modality": "CT", "name": "test",
            "masks": {"0": "mask_0.plist"}}
    mplist = {"mask_file": "mask_0.dat", "mask_shape": list(mask.shape), "name": "bone"}
    files = {"main.plist": plistlib.dumps(main), "mask_0.plist": plistlib.dumps(mplist),
             "matrix.dat": data.tobytes()[: -10 if truncate else None], "mask_0.dat": mask.tobytes()}
    with tarfile.open(path, "w:gz") as tar:
        for name, blob in files.items():
            info = tarfile.TarInfo(("../" if escape and name == "matrix.dat" else "proj/") + name)
            info.size = len(blob)
            tar.addfile(info, io.BytesIO(blob))
    return data, mask


def test_inv3_volume_and_masks(tmp_path):
    path = str(tmp_path / "p.inv3")
    data, mask = make_inv3(path)
    vol = read_volume(path)
    assert np.array_equal(vol.data, data)
    assert vol.spacing == pytest.approx((1.5, 0.6, 0.5))
    assert np.array_equal(vol.labels["bone"], (mask[1:, 1:, 1:] == 255).astype(np.uint8))


def test_inv3_escaping_path_is_rejected(tmp_path):
    path = str(tmp_path / "evil.inv3")
    make_inv3(path, escape=True)
    with pytest.raises(VolumeReadError, match="unsafe.*outside its folder"):
        read_volume(path)
    assert not (tmp_path.parent / "matrix.dat").exists()


def test_inv3_truncated_matrix(tmp_path):
    path = str(tmp_path / "t.inv3")
    make_inv3(path, truncate=True)
    with pytest.raises(VolumeReadError, match="truncated"):
        read_volume(path)


@pytest.mark.skipif(ct_head_path() is None,
                    reason="sample CT head not installed (Debian package invesalius-examples)")
def test_real_ct_head_has_published_geometry_and_hu_range():
    vol = read_volume(ct_head_path())
    assert vol.shape == (108, 256, 256) and vol.modality == "CT"
    assert vol.spacing == pytest.approx((1.5, 0.957, 0.957), abs=1e-3)
    lo, hi = vol.value_range()
    assert lo == -1024 and 2000 < hi <= 3033
    assert len(vol.labels) == 2
    bone = max(vol.labels.values(), key=lambda m: (vol.data[m > 0] > 226).mean())
    assert (vol.data[bone > 0] >= 226).mean() > 0.95     # mask 1 thresholds bone at 226 HU


def test_npz_with_pickled_objects_is_refused(tmp_path):
    path = str(tmp_path / "p.npz")
    np.savez(path, data=np.array([{"a": 1}, None], dtype=object))
    with pytest.raises(VolumeReadError, match="pickled"):
        read_volume(path)


def test_npz_round_trip_keeps_geometry(tmp_path):
    from volumina.core.io import write_npz
    vol = ct_head_phantom(12)
    vol.origin = np.array([1.0, 2.0, 3.0])
    path = str(tmp_path / "v.npz")
    write_npz(vol, path)
    back = read_volume(path)
    assert np.allclose(back.index_to_world(), vol.index_to_world())
    assert np.array_equal(back.data, vol.data)


def test_raw_reader_checks_size(tmp_path):
    arr = np.arange(2 * 3 * 4, dtype=">u2").reshape(2, 3, 4)
    path = str(tmp_path / "v.raw")
    arr.tofile(path)
    vol = read_raw(path, (2, 3, 4), "uint16", (2.0, 1.0, 1.0), byte_order="big")
    assert np.array_equal(vol.data, arr.astype(np.uint16))
    with pytest.raises(VolumeReadError, match="needs 96"):
        read_raw(path, (4, 3, 4), "uint16")
    with pytest.raises(ParameterError, match="not a NumPy dtype"):
        read_raw(path, (2, 3, 4), "uint17")


@pytest.mark.parametrize("data, message", [
    (np.zeros((0, 4, 4)), "empty"),
    (np.zeros((1, 1, 1)), "single voxel"),
    (np.array([[[1.0, np.nan], [np.inf, 0.0]]]), "2 NaN or infinite"),
    (np.zeros((2, 2, 2), np.complex64), "not supported"),
    (np.zeros((4, 4)), "3 axes"),
])
def test_bad_arrays_are_refused_with_a_reason(data, message):
    with pytest.raises(VolumeDataError, match=message):
        Volume(data=data)


def test_unknown_extension_and_missing_file(tmp_path):
    p = tmp_path / "x.xyz"
    p.write_bytes(b"0" * 200)
    with pytest.raises(VolumeReadError, match="unknown file type"):
        read_volume(str(p))
    with pytest.raises(VolumeReadError, match="does not exist"):
        read_volume(str(tmp_path / "nothing.nii"))


def test_label_volume_must_match_the_data():
    with pytest.raises(VolumeDataError, match="label 'bone' has shape"):
        Volume(data=np.zeros((4, 5, 6)), labels={"bone": np.zeros((4, 5, 7), np.uint8)})


def test_label_map_becomes_an_atlas_placed_by_its_own_geometry(tmp_path):
    """A label map on the study's grid is taken as it is; one on another grid (cropped,
    moved) is placed by its geometry, each study voxel taking the nearest label; one that
    misses the study is refused as another scan's."""
    from volumina.core.io import attach_label_map
    vol = ct_head_phantom(16)
    seg = np.zeros(vol.shape, np.int16)
    seg[2:5, 3:6, 4:7], seg[8:10, 8:10, 8:10] = 1, 3
    path = tmp_path / "seg.nii.gz"
    write_nifti(Volume(data=seg, spacing=vol.spacing, origin=vol.origin, direction=vol.direction), str(path))
    attach_label_map(vol, str(path))
    assert sorted(vol.label_names()) == ["label 1", "label 3"]
    assert vol.label_mask("label 3").sum() == 8 and np.array_equal(vol.label_mask("1"), (seg == 1).astype(np.uint8))
    assert not any("grid" in n for n in vol.meta.get("notes", []))
    cropped = tmp_path / "other.nii.gz"         # the x range 0-7 only, same origin
    write_nifti(Volume(data=seg[:, :, :8], spacing=vol.spacing, origin=vol.origin, direction=vol.direction),
                str(cropped))
    study = ct_head_phantom(16)
    attach_label_map(study, str(cropped))
    expect = np.zeros_like(seg)
    expect[:, :, :8] = seg[:, :, :8]
    assert np.array_equal(study.atlas.ids, expect)
    assert any("another grid" in n or "other than the study's" in n for n in study.meta["notes"])
    step = np.asarray(vol.spacing)                # moved one voxel along +x (world), so one index along x
    moved = tmp_path / "moved.nii.gz"
    write_nifti(Volume(data=seg, spacing=vol.spacing, origin=vol.origin + vol.direction[:, 2] * step[2],
                       direction=vol.direction), str(moved))
    study = ct_head_phantom(16)
    attach_label_map(study, str(moved))
    assert np.array_equal(study.atlas.ids[:, :, 1:], seg[:, :, :-1])
    far = tmp_path / "far.nii.gz"
    write_nifti(Volume(data=seg, spacing=vol.spacing, origin=vol.origin + 5000.0, direction=vol.direction), str(far))
    with pytest.raises(VolumeReadError, match="outside the study"):
        attach_label_map(ct_head_phantom(16), str(far))


def test_a_header_declares_the_shape_the_reader_reads(tmp_path):
    """declared_shape (the import dialog's summary) reads headers only, and says what
    read_volume then reads; budget_shape is the grid fit_to_budget makes."""
    from volumina.core.io.read import declared_shape, study_format
    from volumina.core.resample import budget_shape, fit_to_budget
    vol = Volume(np.arange(5 * 6 * 7, dtype=np.int16).reshape(5, 6, 7), (2.0, 1.0, 0.5))
    write_nifti(vol, str(tmp_path / "a.nii.gz"))
    nrrd.write(str(tmp_path / "a.nrrd"), vol.data.transpose(2, 1, 0).copy())     # x fastest, as NRRD stores
    np.save(tmp_path / "a.npy", vol.data)
    (tmp_path / "a.raw").write_bytes(vol.data.tobytes())
    for name, fmt in (("a.nii.gz", "nifti"), ("a.nrrd", "nrrd"), ("a.npy", "numpy")):
        path = str(tmp_path / name)
        assert study_format(path) == fmt
        assert declared_shape(path) == read_volume(path).data.shape == (5, 6, 7), name
    series = nib.Nifti1Image(np.zeros((7, 6, 5, 3), np.int16), np.eye(4))
    nib.save(series, str(tmp_path / "t.nii"))
    assert declared_shape(str(tmp_path / "t.nii")) == (3, 5, 6, 7)
    assert study_format(str(tmp_path / "a.raw")) == "raw" and declared_shape(str(tmp_path / "a.raw")) is None
    (tmp_path / "broken.nii").write_bytes(b"not a header")
    assert declared_shape(str(tmp_path / "broken.nii")) is None
    big = Volume(np.zeros((40, 30, 50), np.float32), (1.0, 1.0, 1.0))
    for budget in (8, 1000, 20000, 60000):
        assert budget_shape(big.shape, budget) == fit_to_budget(big, budget).shape
        assert np.prod(budget_shape(big.shape, budget)) <= budget
