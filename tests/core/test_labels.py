"""Label atlases: bit planes that interpolate to a real label, tables in the formats atlases
come with, any number of labels, structures by name or number."""
import nrrd
import numpy as np
import pytest

from volumina.core.errors import ParameterError, VolumeReadError
from volumina.core.io import attach_label_map, write_nifti
from volumina.core.io.label_tables import read_label_table, srgb_to_linear, tables_beside
from volumina.core.labels import LabelAtlas
from volumina.core.volume import Volume


def test_bit_planes_interpolated_between_two_labels_give_one_of_them():
    """Trilinear weights over 8 voxels holding labels a and b (any mix): every plane
    thresholded at 0.5 gives a where a's weight is over 0.5, else b, never a third number."""
    rng = np.random.default_rng(0)
    for _ in range(500):
        a, b = (int(v) for v in rng.choice(65535, 2, replace=False) + 1)
        which = rng.random(8) < 0.5
        ids = np.where(which, a, b).astype(np.uint16).reshape(2, 2, 2)
        w = rng.random(3)
        weights = np.einsum("i,j,k->ijk", [1 - w[0], w[0]], [1 - w[1], w[1]], [1 - w[2], w[2]])
        atlas = LabelAtlas(ids, {})
        planes = [np.array([[[np.sum(p * weights)]]]) for p in atlas.planes()]
        got = int(LabelAtlas.from_planes(planes, atlas.table).ids[0, 0, 0]) if np.unique(ids).size == 2 else None
        wa = weights[ids == a].sum()
        if got is not None and abs(wa - 0.5) > 1e-9:
            assert got == (a if wa > 0.5 else b)


def test_planes_round_trip_and_their_count():
    ids = np.arange(117, dtype=np.uint16).reshape(1, 9, 13)
    atlas = LabelAtlas(ids, {37: ("Hippocampus_L", None)})
    assert atlas.bits == 7 and len(atlas.planes()) == 7
    assert np.array_equal(LabelAtlas.from_planes(atlas.planes(), atlas.table).ids, ids)
    assert atlas.number("Hippocampus_L") == 37 and atlas.number("38") == 38 and atlas.number("label 40") == 40
    with pytest.raises(ParameterError, match="no structure 'Amygdala'.*116 structures"):
        atlas.number("Amygdala")
    lut = atlas.color_table()
    assert lut.shape == (117, 4) and lut[0, 3] == 0 and np.all(lut[1:, 3] == 1)
    assert len({tuple(np.round(c, 3)) for c in lut[1:, :3]}) == 116          # distinct default colors


def test_mricron_names_and_binary_lut(tmp_path):
    (tmp_path / "aal.nii.txt").write_text("1 Precentral_L 2001\n2 Precentral_R 2002\n37 Hippocampus_L 4101\n")
    t = read_label_table(str(tmp_path / "aal.nii.txt"))
    assert t[37].name == "Hippocampus_L" and t[1].color is None and 0 not in t
    rgb = np.zeros((3, 256), np.uint8)
    rgb[:, 37] = (255, 128, 0)
    (tmp_path / "aal.lut").write_bytes(rgb.tobytes())
    lut = read_label_table(str(tmp_path / "aal.lut"))
    assert lut[37].color == pytest.approx(srgb_to_linear((1.0, 128 / 255, 0.0)))


def test_freesurfer_slicer_and_itksnap_tables(tmp_path):
    fs = tmp_path / "FreeSurferColorLUT.txt"
    fs.write_text("#No. Label Name:                R   G   B   A\n0   Unknown  0 0 0 0\n"
                  "17  Left-Hippocampus   220 216  20   0\n53  Right-Hippocampus  220 216  20   0\n")
    t = read_label_table(str(fs))
    assert t[17].name == "Left-Hippocampus" and t[17].color == pytest.approx(srgb_to_linear((220 / 255, 216 / 255,
                                                                                                20 / 255)))
    ctbl = tmp_path / "brain.ctbl"
    ctbl.write_text("# Color table file brain.ctbl\n# 3 values\n0 background 0 0 0 0\n1 liver 221 130 101 255\n"
                    "2 spleen 157 108 162 255\n")
    assert read_label_table(str(ctbl))[2].name == "spleen"
    snap = tmp_path / "labels.txt"
    snap.write_text('################################################\n# ITK-SnAP Label Description File\n'
                    '#    IDX   -R-  -G-  -B-  -A--  VIS MSH  LABEL\n'
                    '    0     0    0    0        0  0  0    "Clear Label"\n'
                    '    1   255    0    0        1  1  1    "Left ventricle"\n'
                    '    2     0  255    0        1  1  1    "Myocardium"\n')
    t = read_label_table(str(snap))
    assert t[1].name == "Left ventricle" and t[2].color == pytest.approx((0.0, 1.0, 0.0))
    bad = tmp_path / "bad.txt"
    bad.write_text("1 one\nseven eight nine\n")
    with pytest.raises(VolumeReadError, match="line 2"):
        read_label_table(str(bad))


def atlas_on(vol, n_labels):
    """Labels 1..n_labels as slabs across x of ``vol`` (each a few voxels wide)."""
    seg = np.zeros(vol.shape, np.int16)
    edges = np.linspace(0, vol.shape[2], n_labels + 1).astype(int)
    for i in range(n_labels):
        seg[2:-2, 2:-2, edges[i]:edges[i + 1]] = i + 1
    return seg


def test_a_116_label_atlas_with_its_names_file_beside_it(tmp_path):
    vol = Volume(np.zeros((8, 10, 232), np.float32), spacing=(1, 1, 1))
    seg = atlas_on(vol, 116)
    write_nifti(Volume(seg, spacing=vol.spacing), str(tmp_path / "aal.nii.gz"))
    (tmp_path / "aal.nii.txt").write_text("".join(f"{i} Region_{i} {1000 + i}\n" for i in range(1, 117)))
    assert tables_beside(str(tmp_path / "aal.nii.gz")) == [str(tmp_path / "aal.nii.txt")]
    files = attach_label_map(vol, str(tmp_path / "aal.nii.gz"))
    assert files == [str(tmp_path / "aal.nii.txt")]
    assert len(vol.atlas.table) == 116 and vol.atlas.bits == 7
    assert np.array_equal(vol.label_mask("Region_37"), (seg == 37).astype(np.uint8))
    assert np.array_equal(vol.label_mask("37"), vol.label_mask("label 37"))


def test_slicer_seg_nrrd_names_and_colors(tmp_path):
    seg = np.zeros((6, 7, 8), np.uint8)
    seg[1:3, 1:3, 1:3], seg[3:5, 3:6, 3:7] = 1, 2
    header = {"space": "left-posterior-superior", "space directions": np.eye(3), "space origin": np.zeros(3),
              "Segment0_Name": "liver", "Segment0_Color": "0.8 0.4 0.3", "Segment0_LabelValue": "1",
              "Segment0_Layer": "0", "Segment1_Name": "kidney left", "Segment1_Color": "0.2 0.6 0.9",
              "Segment1_LabelValue": "2", "Segment1_Layer": "0"}
    path = str(tmp_path / "ct.seg.nrrd")
    nrrd.write(path, seg, header, index_order="C")
    vol = Volume(np.zeros((6, 7, 8), np.float32))
    attach_label_map(vol, path)
    assert vol.atlas.table[2].name == "kidney left"
    assert vol.atlas.table[1].color == pytest.approx(srgb_to_linear((0.8, 0.4, 0.3)))
    assert vol.label_mask("kidney left").sum() == 24


def test_label_maps_that_are_not_label_maps(tmp_path):
    vol = Volume(np.zeros((4, 5, 6), np.float32))
    write_nifti(Volume(np.full((4, 5, 6), 70000.0, np.float32)), str(tmp_path / "big.nii.gz"))
    with pytest.raises(VolumeReadError, match="0 \\(background\\) to 65535"):
        attach_label_map(vol, str(tmp_path / "big.nii.gz"))
    write_nifti(Volume(np.random.default_rng(0).random((4, 5, 6)).astype(np.float32)), str(tmp_path / "img.nii.gz"))
    with pytest.raises(VolumeReadError, match="non-integer"):
        attach_label_map(vol, str(tmp_path / "img.nii.gz"))
