"""The cache never answers with another study: its source identity is the study an import
actually reads (the file given, its series, the segmentation given), never the folder they
lie in. Two series of one folder, two files of one series, two multi-frame files and two
segmentations side by side are each read as themselves, cold and warm."""
import numpy as np
import pydicom
from helpers.dicom_factory import write_multiframe, write_series
from helpers.segmentations import write_binary_seg

from volumina.services.ingest import ImportOptions, import_study, source_key
from volumina.services.study import Study


def _imported(bl, path, **options):
    obj, summary = import_study(bl.context, str(path), ImportOptions(**options))
    study = Study(obj)
    return study, summary


def _values(study):
    """The study's voxels as read back from its grid (value = stored - minimum)."""
    return study.time_series().data


def test_two_series_of_one_folder_are_each_read_as_themselves_cold_and_warm(scene, bl, tmp_path):
    folder = tmp_path / "mixed"
    rng = np.random.default_rng(1)
    a = write_series(folder, [(0, 0, z) for z in range(4)], names=[f"a{k}.dcm" for k in range(4)],
                     pixels=rng.integers(0, 500, (4, 16, 12)), rng=rng)
    b = write_series(folder, [(0, 0, 2.0 * z) for z in range(6)], names=[f"b{k}.dcm" for k in range(6)],
                     pixels=rng.integers(1000, 1500, (6, 16, 12)), rng=rng)
    for _ in range(2):                       # cold, then warm: each file's own series both times
        for first, stack in ((folder / "a0.dcm", a), (folder / "b3.dcm", b)):
            study, summary = _imported(bl, first)
            data = _values(study)
            assert data.shape == stack.shape, summary
            assert np.allclose(data - data.min(), stack - stack.min()), summary
    # two files of one series given alone: the same study, each time
    s1, _ = _imported(bl, folder / "b0.dcm")
    s2, summary = _imported(bl, folder / "b5.dcm")
    assert np.allclose(_values(s1), _values(s2)) and _values(s2).shape == b.shape, summary


def test_two_multiframe_files_of_one_folder_never_answer_for_each_other(scene, bl, tmp_path):
    folder = tmp_path / "frames"
    first = write_multiframe(folder / "one.dcm", np.arange(3 * 16 * 12).reshape(3, 16, 12) % 300)
    second = write_multiframe(folder / "two.dcm", 2000 - np.arange(5 * 16 * 12).reshape(5, 16, 12) % 700)
    for _ in range(2):
        for path, stack in ((folder / "one.dcm", first), (folder / "two.dcm", second)):
            study, summary = _imported(bl, path)
            data = _values(study)
            assert data.shape == stack.shape, summary
            assert np.allclose(data - data.min(), stack - stack.min()), summary


def test_two_dicom_segs_side_by_side_are_each_their_own_structures(scene, bl, tmp_path):
    write_series(tmp_path / "ct", [(0, 0, z) for z in range(4)])
    sources = sorted((tmp_path / "ct").iterdir())
    labels = tmp_path / "labels"
    labels.mkdir()
    one, two = np.zeros((4, 16, 12, 1), bool), np.zeros((4, 16, 12, 1), bool)
    one[1:3, 2:6, 2:6] = True
    two[0:4, 8:14, 5:11] = True
    write_binary_seg(labels / "one.dcm", sources, one, ["liver"])
    write_binary_seg(labels / "two.dcm", sources, two, ["spleen"])
    for _ in range(2):
        for path, mask, name in ((labels / "one.dcm", one, "liver"), (labels / "two.dcm", two, "spleen")):
            study, summary = _imported(bl, tmp_path / "ct", label_map=str(path))
            atlas = study.time_series().atlas
            assert atlas is not None, summary
            assert [e.name for e in atlas.table.values()] == [name], summary
            assert np.array_equal(atlas.ids > 0, mask[..., 0]), summary


def test_a_dicom_file_given_alone_is_named_in_its_source(tmp_path):
    """The identity hashes the file given (a DICOM file reads its own series)."""
    write_series(tmp_path, [(0, 0, 0), (0, 0, 1)], names=["x.dcm", "y.dcm"])
    keys = {source_key(str(tmp_path / n), ImportOptions()) for n in ("x.dcm", "y.dcm")}
    assert len(keys) == 2 and None not in keys
    uids = {pydicom.dcmread(tmp_path / n).SeriesInstanceUID for n in ("x.dcm", "y.dcm")}
    assert len(uids) == 1
