"""Absolute (HU) and relative values: presets fitted to an MR study's percentile window,
modality from NRRD and NIfTI headers."""
import json

import nibabel as nib
import nrrd
import numpy as np
import pytest

from volumina.core.io.nifti import read_nifti
from volumina.core.io.nrrd_io import read_nrrd
from volumina.core.transfer import NATIVE_RANGES, default_preset, preset
from volumina.core.value_scale import percentile_window, value_scale


def mr_like(rng, top=4000.0):
    """An MR-like head: dark background with noise, tissue around 0.35-0.8 of ``top``."""
    data = rng.normal(30.0, 10.0, (40, 64, 64)).clip(0)
    z, y, x = np.mgrid[:40, :64, :64]
    head = ((z - 20) / 18) ** 2 + ((y - 32) / 28) ** 2 + ((x - 32) / 26) ** 2 < 1
    brain = ((z - 20) / 14) ** 2 + ((y - 32) / 22) ** 2 + ((x - 32) / 20) ** 2 < 1
    data[head] = rng.normal(0.8 * top, 0.05 * top, head.sum())
    data[brain] = rng.normal(0.45 * top, 0.05 * top, brain.sum())
    return data.astype(np.float32)


def test_mr_values_0_to_4000_get_the_preset_on_their_own_window():
    data = mr_like(np.random.default_rng(1))
    scale = value_scale(data, "MR")
    assert not scale.absolute
    lo, hi = scale.window
    assert lo == pytest.approx(np.percentile(data, 0.5), rel=0.05, abs=1)
    assert hi == pytest.approx(np.percentile(data, 99.5), rel=0.01)
    tf = preset("mr-default", scale.window)
    raw = preset("mr-default")
    # every point moved linearly from 0..1024 onto the window; opacities and colors kept
    a, b = NATIVE_RANGES["mr-default"]
    for (x, o), (x0, o0) in zip(tf.opacity_points, raw.opacity_points):
        assert x == pytest.approx(lo + (x0 - a) / (b - a) * (hi - lo)) and o == o0
    # brain and scalp are seen (not blank, not everything at the top opacity: not washed)
    brain, scalp = np.median(data[data > 1200][data[data > 1200] < 2400]), np.median(data[data > 2800])
    assert 0.2 < tf.opacity(brain) < tf.opacity(scalp) <= 0.5
    # the absolute preset on the same data would be at its top opacity for all tissue (washed)
    assert raw.opacity(brain) == pytest.approx(raw.opacity(scalp), abs=0.02)


def test_ct_values_stay_absolute_and_an_unlabelled_ct_is_recognised():
    rng = np.random.default_rng(2)
    ct = np.full((20, 30, 30), -1024.0, np.float32)
    ct[5:15, 5:25, 5:25] = rng.normal(40, 20, (10, 20, 20))
    ct[8:12, 8:22, 8:22] = 900
    assert value_scale(ct, "CT").absolute
    guessed = value_scale(ct)
    assert guessed.absolute and guessed.modality == "CT" and "Hounsfield" in guessed.reason
    assert not value_scale(ct + 1024.0).absolute           # shifted: no longer HU
    assert default_preset(True) == "ct-bone" and default_preset(False) == "mr-default"
    assert preset("ct-bone", (0, 10)) == preset("ct-bone")  # absolute presets are never rescaled


def test_constant_study_window_is_not_empty():
    lo, hi = percentile_window(np.full((4, 4, 4), 7.0))
    assert hi > lo


def test_nrrd_header_modality_and_unit(tmp_path):
    data = np.zeros((4, 5, 6), np.int16)
    path = str(tmp_path / "mr.nrrd")
    nrrd.write(path, data, {"space": "LPS", "space directions": np.eye(3), "modality": "mr", "unit": "a.u."},
               index_order="C")
    v = read_nrrd(path)
    assert (v.modality, v.unit) == ("MR", "a.u.")
    nrrd.write(str(tmp_path / "itk.nrrd"), data, {"space": "LPS", "space directions": np.eye(3),
                                                   "0008|0060": "CT"}, index_order="C")
    assert read_nrrd(str(tmp_path / "itk.nrrd")).modality == "CT"


def test_nifti_modality_from_a_bids_sidecar_or_the_description(tmp_path):
    img = nib.Nifti1Image(np.zeros((6, 5, 4), np.float32), np.eye(4))
    nib.save(img, str(tmp_path / "sub-01_T1w.nii.gz"))
    assert read_nifti(str(tmp_path / "sub-01_T1w.nii.gz")).modality == ""
    (tmp_path / "sub-01_T1w.json").write_text(json.dumps({"Modality": "MR", "MagneticFieldStrength": 3}))
    assert read_nifti(str(tmp_path / "sub-01_T1w.nii.gz")).modality == "MR"
    img.header["descrip"] = b"converted CT scan"
    nib.save(img, str(tmp_path / "ct.nii"))
    assert read_nifti(str(tmp_path / "ct.nii")).modality == "CT"
