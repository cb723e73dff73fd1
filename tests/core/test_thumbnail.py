"""Study thumbnails (core/thumbnail.py): a maximum-intensity projection in the anatomical
orientation of the view and the study's true proportions, whatever the grid's storage."""
import os

import numpy as np
import pytest
from helpers.paths import NO_SUNNYBROOK, SUNNYBROOK_CASES

from volumina.core.errors import ParameterError
from volumina.core.io import read_volume
from volumina.core.thumbnail import study_thumbnail
from volumina.core.volume import Volume


def marked(shape=(20, 30, 40), spacing=(1.0, 1.0, 1.0)):
    """A dim block with a bright voxel near the patient's left, superior, anterior corner
    (LPS: large x, large z, small y) of a grid stored in the default (z, y, x) order."""
    data = np.full(shape, 10.0, np.float32)
    data[shape[0] - 2, 1, shape[2] - 2] = 100.0
    return Volume(data=data, spacing=spacing)


def bright_spot(img):
    gray = img[..., 0]
    r, c = np.unravel_index(np.argmax(gray), gray.shape)
    return r / img.shape[0], c / img.shape[1]


def test_the_front_view_shows_the_patients_left_on_the_right_and_superior_up():
    img = study_thumbnail(marked(), 64, "front")
    assert img.shape == (64, 64, 4)
    r, c = bright_spot(img)
    assert r < 0.4 and c > 0.85               # top (superior), right (the patient's left)
    left = bright_spot(study_thumbnail(marked(), 64, "left"))
    assert left[0] < 0.4 and left[1] < 0.15   # seen from their left: anterior on the image's left
    top = bright_spot(study_thumbnail(marked(), 64, "top"))
    assert top[0] < 0.25 and top[1] < 0.15    # from above, anterior up: their left on the left


def test_the_footprint_has_the_studys_proportions_in_mm():
    # 20 slices of 2 mm by 40 columns of 1 mm: square; at 1 mm slices half as tall
    square = study_thumbnail(marked(spacing=(2.0, 1.0, 1.0)), 64, "front")[..., 3]
    flat = study_thumbnail(marked(spacing=(1.0, 1.0, 1.0)), 64, "front")[..., 3]
    assert square.all()
    rows = np.flatnonzero(flat.max(axis=1))
    assert len(rows) == 32 and flat[rows].all() and rows[0] == 16     # centred, transparent around


def test_the_same_study_stored_the_other_way_round_gives_the_same_thumbnail():
    v = marked()
    flipped = Volume(data=np.ascontiguousarray(v.data[:, :, ::-1]), spacing=v.spacing,
                     origin=v.origin + np.array([(v.shape[2] - 1) * v.spacing[2], 0.0, 0.0]),
                     direction=v.direction @ np.diag([1.0, 1.0, -1.0]))
    np.testing.assert_array_equal(study_thumbnail(flipped, 48), study_thumbnail(v, 48))


def test_gray_levels_follow_the_window_and_ignore_nan():
    v = marked()
    v.data[0, 0, 0] = np.nan
    img = study_thumbnail(v, 40, window=(10.0, 100.0))
    assert np.isfinite(img).all()
    assert img[..., 0].max() == 1.0 and np.isclose(np.median(img[img[..., 3] > 0, 0]), 0.0)
    with pytest.raises(ParameterError, match="at least 8"):
        study_thumbnail(v, 4)


def test_any_grid_however_oblique_gets_a_thumbnail():
    """A short-axis cardiac grid is turned about two axes: the thumbnail projects along the
    voxel axis matched closest to the view and never refuses (an import must not fail on it)."""
    a, b = np.radians(45.0), np.radians(50.0)
    rz = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1.0]])
    rx = np.array([[1.0, 0, 0], [0, np.cos(b), -np.sin(b)], [0, np.sin(b), np.cos(b)]])
    v = marked()
    turned = Volume(data=v.data, spacing=(8.0, 1.4, 1.4), direction=rz @ rx)
    for view in ("front", "left", "top"):
        img = study_thumbnail(turned, 48, view)
        assert img.shape == (48, 48, 4) and img[..., 3].any() and img[..., 0].max() == 1.0


def test_every_sunnybrook_cine_gets_a_thumbnail_that_shows_it():
    """Real oblique short-axis grids (SC-HF-I-4's was refused by a per-direction nearest-axis
    match, which would have failed its import; SC-HF-I-5's front view is a sliver of its
    slices' edges, so its thumbnail is seen from the left, where its slices show)."""
    folders = os.listdir(SUNNYBROOK_CASES) if os.path.isdir(SUNNYBROOK_CASES) else []
    cases = sorted(c for c in folders if os.path.isdir(os.path.join(SUNNYBROOK_CASES, c, "dicom")))
    if not cases:
        pytest.skip(NO_SUNNYBROOK)
    for case in cases:
        vol = read_volume(os.path.join(SUNNYBROOK_CASES, case, "dicom"))
        img = study_thumbnail(vol, 64)
        seen = img[..., 3] > 0
        assert seen.mean() > 0.3, case                          # the study fills the picture
        assert img[seen, 0].max() == 1.0 and img[seen, 0].std() > 0.1, case   # with contrast
