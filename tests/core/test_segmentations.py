"""Segmentations with their names and colors, placed on the study they were made on by
their own geometry: DICOM-SEG (highdicom writes them, BINARY, FRACTIONAL and LABELMAP, on an
oblique series), RTSTRUCT (written here with pydicom from known contours, a hole among them;
and pydicom's real rtstruct.dcm), TotalSegmentator's mask folder and multilabel NIfTI
(nibabel, its header extension as TotalSegmentator writes it), and class maps."""
import os

import highdicom as hd
import nibabel as nib
import numpy as np
import pydicom
import pytest
from helpers.dicom_factory import write_series
from pydicom.data import get_testdata_file
from pydicom.dataset import Dataset, FileMetaDataset
from pydicom.sequence import Sequence
from pydicom.sr.codedict import codes
from pydicom.uid import ExplicitVRLittleEndian, generate_uid

from volumina.core.errors import VolumeReadError
from volumina.core.io import attach_label_map, read_volume, write_nifti
from volumina.core.io.dicom_seg import dicom_lab_to_linear_rgb
from volumina.core.io.label_tables import read_label_table, srgb_to_linear
from volumina.core.io.rtstruct import fill_even_odd
from volumina.core.labels import LabelAtlas
from volumina.core.volume import Volume


def oblique_series(folder, n=8):
    """An oblique series (16 x 12 pixels of 0.8 x 0.6 mm, 2.5 mm apart along its normal)
    whose slices the reader keeps in file order; returns its source datasets."""
    th = np.deg2rad(20)
    row = np.array([np.cos(th), np.sin(th), 0.0])
    col = np.array([-np.sin(th) * 0.9, np.cos(th) * 0.9, 0.43589])
    col /= np.linalg.norm(col)
    col -= row * np.dot(row, col)
    col /= np.linalg.norm(col)
    normal = np.cross(row, col)
    write_series(str(folder), [np.array([10.0, -5.0, 3.0]) + k * 2.5 * normal for k in range(n)],
                 iop=(*row, *col))
    return [pydicom.dcmread(os.path.join(folder, f)) for f in sorted(os.listdir(folder))]


def two_segments(n=8):
    mask = np.zeros((n, 16, 12, 2), bool)
    mask[2:5, 3:9, 2:6, 0] = True          # liver
    mask[4:7, 8:14, 5:10, 1] = True        # spleen, touching the liver at one voxel
    return mask


RED_LAB = (53.2408, 80.0925, 67.2032)     # sRGB red (255, 0, 0) in CIELAB, D65


def segment_descriptions():
    out = []
    for i, (name, lab, kind) in enumerate([("liver", RED_LAB, codes.SCT.Liver),
                                           ("spleen", (60.0, -30.0, 10.0), codes.SCT.Spleen)]):
        out.append(hd.seg.SegmentDescription(
            segment_number=i + 1, segment_label=name, segmented_property_category=codes.SCT.Organ,
            segmented_property_type=kind, algorithm_type=hd.seg.SegmentAlgorithmTypeValues.MANUAL,
            display_color=hd.color.CIELabColor(*lab)))
    return out


@pytest.mark.parametrize("kind", ["BINARY", "FRACTIONAL", "LABELMAP"])
def test_dicom_seg_with_two_segments_on_an_oblique_series(tmp_path, kind):
    src = oblique_series(tmp_path / "ct")
    mask = two_segments()
    if kind == "LABELMAP":
        pixels = (mask[..., 0] * 1 + mask[..., 1] * 2 * ~mask[..., 0]).astype(np.uint8)
    else:
        pixels = mask.astype(np.uint8)
    seg = hd.seg.Segmentation(
        source_images=src, pixel_array=pixels, segmentation_type=getattr(hd.seg.SegmentationTypeValues, kind),
        segment_descriptions=segment_descriptions(), series_instance_uid=hd.UID(), series_number=2,
        sop_instance_uid=hd.UID(), instance_number=1, manufacturer="test", manufacturer_model_name="test",
        software_versions="1", device_serial_number="1", omit_empty_frames=True)
    seg.save_as(str(tmp_path / "seg.dcm"))
    vol = read_volume(str(tmp_path / "ct"))
    attach_label_map(vol, str(tmp_path / "seg.dcm"))
    truth = np.zeros(vol.shape, np.uint16)
    truth[mask[..., 0]] = 1
    truth[mask[..., 1] & (truth == 0 if kind == "LABELMAP" else True)] = 2   # BINARY: the later segment wins
    assert np.array_equal(vol.atlas.ids, truth)
    assert [e.name for e in vol.atlas.table.values()] == ["liver", "spleen"]
    assert np.allclose(vol.atlas.table[1].color, (1.0, 0.0, 0.0), atol=2e-3)
    assert vol.label_mask("spleen").sum() == (truth == 2).sum()
    if kind != "LABELMAP":
        assert any("more than one segment" in n for n in vol.meta["notes"])


def test_dicom_lab_scaling_and_a_segmentation_of_another_scan(tmp_path):
    white = dicom_lab_to_linear_rgb((65535, 32896, 32896))        # L 100, a 0, b 0
    assert np.allclose(white, 1.0, atol=2e-3)
    src = oblique_series(tmp_path / "ct")
    seg = hd.seg.Segmentation(
        source_images=src, pixel_array=two_segments().astype(np.uint8),
        segmentation_type=hd.seg.SegmentationTypeValues.BINARY, segment_descriptions=segment_descriptions(),
        series_instance_uid=hd.UID(), series_number=2, sop_instance_uid=hd.UID(), instance_number=1,
        manufacturer="t", manufacturer_model_name="t", software_versions="1", device_serial_number="1")
    seg.save_as(str(tmp_path / "seg.dcm"))
    far = Volume(np.zeros((4, 8, 8), np.int16), spacing=(1.0, 1.0, 1.0), origin=np.array([500.0, 500.0, 500.0]))
    with pytest.raises(VolumeReadError, match="outside the study"):
        attach_label_map(far, str(tmp_path / "seg.dcm"))


def test_even_odd_fill_of_a_square_with_a_hole_and_an_island():
    outer = [(1.5, 1.5), (1.5, 11.5), (11.5, 11.5), (11.5, 1.5)]      # 10 x 10 pixels
    hole = [(3.5, 3.5), (3.5, 9.5), (9.5, 9.5), (9.5, 3.5)]           # 6 x 6
    island = [(5.5, 5.5), (5.5, 7.5), (7.5, 7.5), (7.5, 5.5)]         # 2 x 2
    inside = fill_even_odd([outer, hole[::-1], island], (14, 14))
    assert inside.sum() == 100 - 36 + 4
    assert inside[2, 2] and not inside[4, 4] and inside[6, 6] and not inside[12, 12]
    tri = fill_even_odd([[(0, 0), (0, 10), (10, 0)]], (12, 12))        # half a 10 x 10 square
    assert abs(int(tri.sum()) - 50) <= 10


def write_rtstruct(path, rois):
    """An RT Structure Set written here with pydicom: ``rois`` [(number, name, color,
    [contour point arrays (n, 3) in patient mm])]."""
    meta = FileMetaDataset()
    meta.MediaStorageSOPClassUID = "1.2.840.10008.5.1.4.1.1.481.3"
    meta.MediaStorageSOPInstanceUID = generate_uid()
    meta.TransferSyntaxUID = ExplicitVRLittleEndian
    ds = Dataset()
    ds.file_meta = meta
    ds.SOPClassUID, ds.SOPInstanceUID = meta.MediaStorageSOPClassUID, meta.MediaStorageSOPInstanceUID
    ds.Modality = "RTSTRUCT"
    ds.StructureSetROISequence = Sequence()
    ds.ROIContourSequence = Sequence()
    for number, name, color, contours in rois:
        r = Dataset()
        r.ROINumber, r.ROIName = number, name
        ds.StructureSetROISequence.append(r)
        c = Dataset()
        c.ReferencedROINumber = number
        c.ROIDisplayColor = list(color)
        c.ContourSequence = Sequence()
        for pts in contours:
            item = Dataset()
            item.ContourGeometricType = "CLOSED_PLANAR" if len(pts) > 1 else "POINT"
            item.NumberOfContourPoints = len(pts)
            item.ContourData = [float(v) for v in np.asarray(pts).ravel()]
            c.ContourSequence.append(item)
        ds.ROIContourSequence.append(c)
    ds.save_as(str(path), enforce_file_format=True)


def test_rtstruct_with_a_hole_filled_slice_by_slice(tmp_path):
    vol = Volume(np.zeros((5, 20, 20), np.int16), spacing=(3.0, 0.5, 0.5), origin=np.array([-5.0, -5.0, 10.0]))

    def square(x0, x1, z):      # a square in patient mm on the slice at z
        return np.array([[x0, x0, z], [x1, x0, z], [x1, x1, z], [x0, x1, z]])
    # pixel centres at -5 + 0.5 k: a square from -3.25 to 1.75 mm covers centres -3.0 ... 1.5 (10 of them)
    body = [square(-3.25, 1.75, 10.0 + 3.0 * k) for k in (1, 2, 3)]
    hole = [square(-2.25, 0.75, 10.0 + 3.0 * k) for k in (1, 2, 3)]      # 6 x 6 inside
    write_rtstruct(tmp_path / "rs.dcm", [(1, "Body", (220, 160, 120), body + hole),
                                         (2, "Marker", (255, 0, 0), [np.array([[0.0, 0.0, 16.0]])])])
    attach_label_map(vol, str(tmp_path / "rs.dcm"))
    ids = vol.atlas.ids
    assert [int((ids[k] == 1).sum()) for k in range(5)] == [0, 64, 64, 64, 0]
    assert ids[2, 4, 4] == 1 and ids[2, 8, 8] == 0 and ids[2, 3, 3] == 0     # the ring, the hole, outside
    assert vol.atlas.table[1].name == "Body"
    assert np.allclose(vol.atlas.table[1].color, srgb_to_linear(np.array([220, 160, 120]) / 255))
    assert any("not closed planar" in n for n in vol.meta["notes"])


def test_pydicoms_real_rtstruct(tmp_path):
    """rtstruct.dcm (no file meta header): its 'patient' ROI, three 400 x 300 mm-ish closed
    contours, fills its polygons' area on a 10 mm grid; its two isocentre points are left
    out with a note."""
    path = get_testdata_file("rtstruct.dcm")
    ds = pydicom.dcmread(path, force=True)
    vol = Volume(np.zeros((3, 45, 45), np.int16), spacing=(10.0, 10.0, 10.0), origin=np.array([-220.0, -220.0, -200.0]))
    attach_label_map(vol, path)
    names = {int(r.ROINumber): str(r.ROIName) for r in ds.StructureSetROISequence}
    assert vol.atlas.table[1].name == names[1] == "patient"
    for contour in ds.ROIContourSequence[0].ContourSequence:
        pts = np.asarray([float(v) for v in contour.ContourData]).reshape(-1, 3)
        x, y = pts[:, 0], pts[:, 1]
        area = 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
        z = int(round((pts[0, 2] + 200.0) / 10.0))
        assert abs(int((vol.atlas.ids[z] == 1).sum()) * 100.0 - area) <= 0.1 * area
    assert any("not closed planar" in n for n in vol.meta["notes"])


def masks_study():
    vol = Volume(np.zeros((10, 12, 14), np.int16), spacing=(2.0, 1.0, 1.0), origin=np.array([5.0, -3.0, 1.0]))
    liver = np.zeros(vol.shape, np.uint8)
    liver[2:8, 2:10, 2:12] = 1
    vein = np.zeros(vol.shape, np.uint8)
    vein[4:6, 5:7, :] = 1                       # runs through the liver and out of it
    return vol, liver, vein


def test_totalsegmentator_mask_folder_with_an_overlap(tmp_path):
    vol, liver, vein = masks_study()
    folder = tmp_path / "segmentations"
    folder.mkdir()
    for name, mask in (("liver", liver), ("portal_vein_and_splenic_vein", vein),
                       ("kidney_left", np.zeros_like(liver))):
        write_nifti(Volume(mask, vol.spacing, vol.origin, vol.direction), str(folder / f"{name}.nii.gz"))
    attach_label_map(vol, str(folder))
    names = {e.name: n for n, e in vol.atlas.table.items()}
    assert set(names) == {"liver", "portal_vein_and_splenic_vein"}          # the empty kidney is left out
    assert np.array_equal(vol.label_mask("portal_vein_and_splenic_vein"), vein)  # the smaller one keeps the overlap
    assert np.array_equal(vol.label_mask("liver"), liver & (1 - vein))
    notes = " ".join(vol.meta["notes"])
    assert "1 of the 3 masks mark no voxel" in notes and "smallest of its structures" in notes


def test_totalsegmentator_multilabel_nifti_names_from_its_header(tmp_path):
    """The header extension as TotalSegmentator writes it (a CaretExtension XML label table,
    extension code 0), written here with nibabel."""
    vol, liver, vein = masks_study()
    ids = (liver * 5).astype(np.uint8)
    ids[vein == 1] = 7
    path = tmp_path / "total.nii.gz"
    write_nifti(Volume(ids, vol.spacing, vol.origin, vol.direction), str(path))
    img = nib.load(str(path))
    xml = ('<?xml version="1.0" encoding="UTF-8"?> <CaretExtension>  <Date><![CDATA[2013-07-14T05:45:09]]></Date>'
           '   <VolumeInformation Index="0">   <LabelTable>\n'
           '<Label Key="5" Red="1.0" Green="0.0" Blue="0.0" Alpha="1"><![CDATA[liver]]></Label>\n'
           '<Label Key="7" Red="0.0" Green="0.0" Blue="1.0" Alpha="1"><![CDATA[portal_vein_and_splenic_vein]]>'
           '</Label>\n  </LabelTable>  <StudyMetaDataLinkSet>  </StudyMetaDataLinkSet>  <VolumeType>'
           '<![CDATA[Label]]></VolumeType>   </VolumeInformation></CaretExtension>\n')
    img.header.extensions.append(nib.nifti1.Nifti1Extension(0, xml.encode("utf-8")))
    nib.save(img, str(path))
    files = attach_label_map(vol, str(path))
    assert files == [str(path)]
    assert vol.atlas.table[5].name == "liver" and np.allclose(vol.atlas.table[7].color, (0, 0, 1))
    assert vol.label_mask("portal_vein_and_splenic_vein").sum() == (ids == 7).sum()


def test_class_maps_as_json_and_csv_and_duplicate_names(tmp_path):
    (tmp_path / "a.json").write_text('{"1": "spleen", "2": "kidney_right", "0": "background"}')
    assert {n: e.name for n, e in read_label_table(str(tmp_path / "a.json")).items()} == {1: "spleen",
                                                                                          2: "kidney_right"}
    (tmp_path / "dataset.json").write_text('{"name": "x", "labels": {"background": 0, "liver": 1, "tumor": 2}}')
    assert [e.name for e in read_label_table(str(tmp_path / "dataset.json")).values()] == ["liver", "tumor"]
    (tmp_path / "b.csv").write_text("id,name,r,g,b\n1,aorta,255,0,0\n3,heart,0,255,0\n")
    table = read_label_table(str(tmp_path / "b.csv"))
    assert table[3].name == "heart" and np.allclose(table[1].color, (1, 0, 0))
    (tmp_path / "d.txt").write_text("1 Left\n2 Left\n")
    notes = []
    table = read_label_table(str(tmp_path / "d.txt"), notes)
    assert [e.name for e in table.values()] == ["Left", "Left (2)"] and "one name to two labels" in notes[0]
    (tmp_path / "n.json").write_text('{"1": "a", "1.0": "b"}')
    with pytest.raises(VolumeReadError, match="named twice"):
        read_label_table(str(tmp_path / "n.json"))
    (tmp_path / "big.txt").write_bytes(b"1 a\n" * (1 << 21))
    with pytest.raises(VolumeReadError, match="MiB, more than Volumina reads"):
        read_label_table(str(tmp_path / "big.txt"))


def test_a_class_map_beside_a_label_map_names_it(tmp_path):
    vol, liver, vein = masks_study()
    ids = np.where(vein == 1, 2, liver).astype(np.uint8)
    write_nifti(Volume(ids, vol.spacing, vol.origin, vol.direction), str(tmp_path / "seg.nii.gz"))
    (tmp_path / "seg.csv").write_text("id,name\n1,liver\n2,vessel\n3,tumor\n")
    attach_label_map(vol, str(tmp_path / "seg.nii.gz"))
    assert sorted(vol.label_names()) == ["liver", "vessel"]
    assert isinstance(vol.atlas, LabelAtlas)
