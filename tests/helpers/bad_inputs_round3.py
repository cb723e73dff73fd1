"""The third bad-input corpus: what was added since the second (TIFF/OME-TIFF/PNG stacks,
MetaImage, MRC, OME-Zarr, DICOM-SEG, RTSTRUCT, mask folders, multi-frame DICOM, cardiac
contour files, the video command), as a hostile user would bring it: headers that lie about
frames, sizes and channels, damaged code streams, segmentations that disagree with
themselves, contours far too large or complex, PNG frames whose headers lie. Each case is a
command line and the phrase its one error line (or, for valid input, its output) must hold
(the Case type of tests/helpers/bad_inputs.py)."""
from __future__ import annotations

import gzip
import json
import os
import struct
import zlib

import nibabel as nib
import numpy as np
import pydicom
import tifffile
import zarr
from pydicom.data import get_testdata_file
from pydicom.dataset import Dataset
from pydicom.encaps import encapsulate, generate_frames

from .bad_inputs import SMALL, Case
from .bad_values import contour_doc
from .dicom_factory import write_multiframe, write_series
from .segmentations import write_binary_seg


def _mha(path, header: dict, data: bytes = b"", final_newline=True):
    lines = [f"{k} = {v}" for k, v in {"ObjectType": "Image", **header, "ElementDataFile": "LOCAL"}.items()]
    text = "\n".join(lines) + ("\n" if final_newline else "")
    path.write_bytes(text.encode() + data)


def png_with(path, width, height, idat: bytes | None = None):
    """A PNG whose IHDR says ``width`` x ``height`` (8-bit gray) and whose IDAT holds
    ``idat`` (default: a valid deflate of that many zero rows, when small)."""
    def chunk(kind, body):
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body) & 0xFFFFFFFF)
    if idat is None:
        idat = zlib.compress(b"".join(b"\0" + bytes(width) for _ in range(height)))
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", idat) + chunk(b"IEND", b""))


def _zarr_image(path, data, scale=(1.0, 1.0, 1.0), axes="zyx", levels=None, datasets=None):
    root = zarr.open_group(str(path), mode="w", zarr_format=2)
    arrays = levels if levels is not None else [data]
    for k, level in enumerate(arrays):
        root.create_array(str(k), data=level, chunks=level.shape)
    root.attrs["multiscales"] = [{"version": "0.4", "axes": [{"name": a, "type": "time" if a == "t" else "space"}
                                                             for a in axes],
                                  "datasets": datasets or [{"path": str(k), "coordinateTransformations": [
                                      {"type": "scale", "scale": [s * 2 ** k for s in scale]}]}
                                      for k in range(len(arrays))]}]
    return root


def _write_rtstruct(path, ct_files, contours, roi_number="1"):
    """An RTSTRUCT on the CT ``ct_files`` with one ROI whose contours are ``contours`` (lists
    of (x, y, z) patient mm); ``roi_number`` written as given (text too)."""
    ct = pydicom.dcmread(str(ct_files[0]))
    ds = pydicom.dcmread(get_testdata_file("rtstruct.dcm"), force=True)
    ds.file_meta = Dataset()
    ds.file_meta.TransferSyntaxUID = pydicom.uid.ExplicitVRLittleEndian
    ds.file_meta.MediaStorageSOPClassUID = ds.SOPClassUID
    ds.file_meta.MediaStorageSOPInstanceUID = ds.SOPInstanceUID
    ds.FrameOfReferenceUID = ct.FrameOfReferenceUID if "FrameOfReferenceUID" in ct else pydicom.uid.generate_uid()
    roi = Dataset()
    roi.ROINumber, roi.ROIName = 1, "liver"
    roi.ReferencedFrameOfReferenceUID = ds.FrameOfReferenceUID
    ds.StructureSetROISequence = [roi]
    items = []
    for pts in contours:
        c = Dataset()
        c.ContourGeometricType = "CLOSED_PLANAR"
        c.NumberOfContourPoints = len(pts)
        c.ContourData = [float(v) for p in pts for v in p]
        items.append(c)
    rc = Dataset()
    rc.ReferencedROINumber = 1
    rc.ROIDisplayColor = [255, 0, 0]
    rc.ContourSequence = items
    ds.ROIContourSequence = [rc]
    ds.save_as(str(path), enforce_file_format=False)
    if roi_number != "1":
        data = open(path, "rb").read()
        tag = b"\x06\x30\x84\x00IS\x02\x001 "           # (3006,0084) ReferencedROINumber IS "1 "
        assert tag in data, "the ReferencedROINumber element was not found to patch"
        open(path, "wb").write(data.replace(tag, b"\x06\x30\x84\x00IS\x02\x00" + roi_number.encode()[:2].ljust(2)))


def build(tmp) -> list[Case]:
    """Every case, its files written under ``tmp`` (a pathlib.Path)."""
    cases = []

    def add(name, args, expect, exit=2, writes=None, **env):
        cases.append(Case(name, [str(a) for a in args], expect, env, exit, None if writes is None else str(writes)))

    def render(*args):
        return ["render", *SMALL, *args, "--out", tmp / "out.png"]

    # ---- frame counts and sizes declared in headers
    tifffile.imwrite(tmp / "hyper.tif", np.zeros((2000, 1, 4, 4), np.uint8), imagej=True,
                     metadata={"axes": "TZYX"})
    add("imagej-2000-frames", render("--input", tmp / "hyper.tif"), "1024")
    _mha(tmp / "frames.mha", {"NDims": 4, "DimSize": "2 2 2 100000", "ElementType": "MET_UCHAR"}, b"\0" * 800000)
    add("metaimage-100000-frames", render("--input", tmp / "frames.mha"), "1024")
    _mha(tmp / "half.mha", {"NDims": 3, "DimSize": "16.5 16 4", "ElementType": "MET_UCHAR"}, b"\0" * 1024)
    add("metaimage-fractional-dimsize", render("--input", tmp / "half.mha"), "DimSize")
    _mha(tmp / "three.mha", {"NDims": 3, "DimSize": "4 4 4", "ElementType": "MET_UCHAR",
                             "ElementNumberOfChannels": "three"}, b"\0" * 192)
    add("metaimage-text-channels", render("--input", tmp / "three.mha"), "ElementNumberOfChannels")
    _mha(tmp / "zero_spacing.mha", {"NDims": 3, "DimSize": "4 4 4", "ElementType": "MET_UCHAR",
                                    "ElementSpacing": "1 0 1"}, bytes(range(64)))
    add("metaimage-zero-spacing", render("--input", tmp / "zero_spacing.mha"), "ElementSpacing")
    _mha(tmp / "singular.mha", {"NDims": 3, "DimSize": "4 4 4", "ElementType": "MET_UCHAR",
                                "TransformMatrix": "1 0 0 1 0 0 0 0 1"}, bytes(range(64)))
    add("metaimage-singular-matrix", render("--input", tmp / "singular.mha"), "TransformMatrix")
    _mha(tmp / "no_newline.mha", {"NDims": 3, "DimSize": "4 4 4", "ElementType": "MET_UCHAR"}, b"", False)
    (tmp / "no_newline.mhd").write_text("ObjectType = Image\nNDims = 3\nDimSize = 4 4 4\nElementType = MET_UCHAR\n"
                                        "ElementDataFile = no_newline.raw")
    (tmp / "no_newline.raw").write_bytes(bytes(range(64)))
    add("metaimage-mhd-without-final-newline", render("--input", tmp / "no_newline.mhd"), "(4, 4, 4) voxels", exit=0)
    _mha(tmp / "huge_declared.mha", {"NDims": 3, "DimSize": "4000 4000 4000", "ElementType": "MET_SHORT"}, b"\0" * 64)
    add("metaimage-4000-cubed-with-a-large-budget",
        render("--input", tmp / "huge_declared.mha", "--max-voxels", 4000 ** 3), "declares")

    _zarr_image(tmp / "t5000.zarr", None, axes="tzyx", levels=[np.zeros((5000, 2, 4, 4), np.uint8)],
                scale=(1.0, 1.0, 1.0, 1.0))
    add("ome-zarr-5000-frames", render("--input", tmp / "t5000.zarr"), "first is read", exit=0)
    fine = np.arange(8 * 16 * 16, dtype=np.uint16).reshape(8, 16, 16)
    coarse = fine[::2, ::2, ::2].copy()
    _zarr_image(tmp / "coarse_first.zarr", None, levels=[coarse, fine],
                datasets=[{"path": "0", "coordinateTransformations": [{"type": "scale", "scale": [2.0, 2.0, 2.0]}]},
                          {"path": "1", "coordinateTransformations": [{"type": "scale", "scale": [1.0, 1.0, 1.0]}]}])
    add("ome-zarr-coarsest-level-first", render("--input", tmp / "coarse_first.zarr"), "(16, 16, 8) voxels", exit=0)
    root = _zarr_image(tmp / "missing_level.zarr", fine)
    ms = root.attrs["multiscales"]
    ms[0]["datasets"][0]["path"] = "nowhere"
    root.attrs["multiscales"] = ms
    add("ome-zarr-missing-level-path", render("--input", tmp / "missing_level.zarr"), "nowhere")
    root = _zarr_image(tmp / "text_scale.zarr", fine)
    ms = root.attrs["multiscales"]
    ms[0]["datasets"][0]["coordinateTransformations"][0]["scale"] = ["one", 1, 1]
    root.attrs["multiscales"] = ms
    add("ome-zarr-text-scale", render("--input", tmp / "text_scale.zarr"), "scale")
    _zarr_image(tmp / "codec.zarr", fine)
    meta = json.loads((tmp / "codec.zarr" / "0" / ".zarray").read_text())
    meta["compressor"] = {"id": "no-such-codec"}
    (tmp / "codec.zarr" / "0" / ".zarray").write_text(json.dumps(meta))
    add("ome-zarr-unknown-codec", render("--input", tmp / "codec.zarr"), "codec")
    _zarr_image(tmp / "zattrs.zarr", fine)
    (tmp / "zattrs.zarr" / ".zattrs").write_text("{not json")
    add("ome-zarr-broken-zattrs", render("--input", tmp / "zattrs.zarr"), ".zattrs")

    # ---- TIFF and image slices
    tifffile.imwrite(tmp / "deflate.tif", np.arange(4 * 32 * 32, dtype=np.uint8).reshape(4, 32, 32),
                     compression="zlib", photometric="minisblack")
    raw = bytearray((tmp / "deflate.tif").read_bytes())
    page = tifffile.TiffFile(tmp / "deflate.tif").pages[1]
    offset = page.dataoffsets[0]
    raw[offset:offset + page.databytecounts[0]] = b"\xff" * page.databytecounts[0]
    (tmp / "deflate.tif").write_bytes(bytes(raw))
    add("tiff-deflate-page-that-fails-to-inflate", render("--input", tmp / "deflate.tif"),
        "deflate.tif': its data is damaged")
    (tmp / "folder_of_tiffs").mkdir()
    for k in range(3):
        tifffile.imwrite(tmp / "folder_of_tiffs" / f"other_{k}.tif", np.zeros((8, 8), np.uint8))
    tifffile.imwrite(tmp / "folder_of_tiffs" / "stack.tif", np.zeros((6, 32, 32), np.uint8), photometric="minisblack")
    data = (tmp / "folder_of_tiffs" / "stack.tif").read_bytes()
    (tmp / "folder_of_tiffs" / "stack.tif").write_bytes(data[:len(data) // 3])
    add("tiff-truncated-beside-unrelated-tiffs", render("--input", tmp / "folder_of_tiffs" / "stack.tif"),
        "stack.tif' declares 6 images but holds 1")
    tifffile.imwrite(tmp / "bad_ome.ome.tif", np.zeros((3, 8, 8), np.uint8), description="<OME><broken",
                     photometric="minisblack", metadata=None)
    add("ome-tiff-broken-xml", render("--input", tmp / "bad_ome.ome.tif"), "(8, 8, 3)", exit=0)
    tifffile.imwrite(tmp / "offset.tif", np.zeros((3, 8, 8), np.uint8), photometric="minisblack")
    raw = bytearray((tmp / "offset.tif").read_bytes())
    struct.pack_into("<I", raw, 4, len(raw) + 4096)              # the first page's offset beyond the file
    (tmp / "offset.tif").write_bytes(bytes(raw))
    add("tiff-invalid-page-offset", render("--input", tmp / "offset.tif"), "offset.tif")
    tifffile.imwrite(tmp / "finterval.tif", np.zeros((3, 1, 8, 8), np.uint8), imagej=True,
                     metadata={"axes": "TZYX", "finterval": "soon"})
    add("imagej-text-finterval", render("--input", tmp / "finterval.tif"), "finterval")
    (tmp / "bomb_png").mkdir()
    png_with(tmp / "bomb_png" / "s1.png", 20000, 20000, zlib.compress(b"\0" * 1000))
    png_with(tmp / "bomb_png" / "s2.png", 20000, 20000, zlib.compress(b"\0" * 1000))
    add("png-slices-20000-square", render("--input", tmp / "bomb_png"), "20000 x 20000")

    # ---- MRC
    with open(tmp / "map.mrc", "wb") as f:
        head = bytearray(1024)
        struct.pack_into("<3i", head, 0, 16, 16, 16)
        struct.pack_into("<i", head, 12, 2)
        struct.pack_into("<3i", head, 28, 16, 16, 16)
        struct.pack_into("<3f", head, 40, 16.0, 16.0, 16.0)
        struct.pack_into("<3i", head, 64, 1, 2, 3)
        head[208:212] = b"MAP "
        head[212:216] = bytes([0x44, 0x44, 0, 0])
        f.write(bytes(head) + np.zeros(16 ** 3, "<f4").tobytes())
    with gzip.open(tmp / "cut.mrc.gz", "wb") as g:
        g.write((tmp / "map.mrc").read_bytes())
    data = (tmp / "cut.mrc.gz").read_bytes()
    (tmp / "cut.mrc.gz").write_bytes(data[:len(data) // 2])
    add("mrc-gz-truncated", render("--input", tmp / "cut.mrc.gz"), "cut.mrc.gz")
    raw = bytearray((tmp / "map.mrc").read_bytes())
    struct.pack_into("<3f", raw, 196, 1e38, 0.0, 0.0)
    (tmp / "far.mrc").write_bytes(bytes(raw))
    add("mrc-origin-1e38", render("--input", tmp / "far.mrc"), "origin")

    # ---- multi-frame DICOM
    write_multiframe(tmp / "mf" / "empty_position.dcm", np.zeros((3, 16, 12)))
    ds = pydicom.dcmread(tmp / "mf" / "empty_position.dcm")
    ds.PerFrameFunctionalGroupsSequence[1].PlanePositionSequence = []
    ds.save_as(tmp / "mf" / "empty_position.dcm", enforce_file_format=False)
    add("multiframe-empty-plane-position", render("--input", tmp / "mf" / "empty_position.dcm"),
        "PlanePositionSequence")
    write_multiframe(tmp / "abc.dcm", np.zeros((3, 16, 12)))
    raw = (tmp / "abc.dcm").read_bytes()
    tag = b"\x28\x00\x08\x00IS\x02\x003 "                      # (0028,0008) NumberOfFrames IS "3 "
    assert tag in raw
    (tmp / "abc.dcm").write_bytes(raw.replace(tag, b"\x28\x00\x08\x00IS\x04\x00abc "))
    add("multiframe-text-number-of-frames", render("--input", tmp / "abc.dcm"), "NumberOfFrames")
    for name in ("SC_rgb_jpeg_dcmtk.dcm", "MR_small_jpeg_ls_lossless.dcm", "SC_rgb_jpeg_gdcm.dcm"):
        src = pydicom.dcmread(get_testdata_file(name))
        frame = next(generate_frames(src.PixelData, number_of_frames=int(src.get("NumberOfFrames", 1) or 1)))
        src.PixelData = encapsulate([frame[:len(frame) // 2 // 2 * 2]])
        (tmp / "cut").mkdir(exist_ok=True)
        src.save_as(tmp / "cut" / name, enforce_file_format=False)
        add(f"dicom-truncated-{name.split('.')[0]}", render("--input", tmp / "cut" / name), "truncated")

    # ---- segmentations
    write_series(tmp / "ct", [(0, 0, z) for z in range(4)])
    sources = sorted((tmp / "ct").iterdir())
    mask = np.zeros((4, 16, 12, 1), bool)
    mask[1:3, 4:10, 3:9] = True
    write_binary_seg(tmp / "seg_good.dcm", sources, mask, ["liver"])
    seg = pydicom.dcmread(tmp / "seg_good.dcm")
    seg.SharedFunctionalGroupsSequence[0].SegmentIdentificationSequence[0].ReferencedSegmentNumber = 7
    seg.save_as(tmp / "seg_undescribed.dcm", enforce_file_format=False)
    add("seg-frames-of-an-undescribed-segment", render("--input", tmp / "ct", "--labels", tmp /
                                                        "seg_undescribed.dcm"), "segment 7", exit=0)
    seg = pydicom.dcmread(tmp / "seg_good.dcm")
    seg.SharedFunctionalGroupsSequence[0].PixelMeasuresSequence[0].PixelSpacing = [1e5, 1e5]
    seg.save_as(tmp / "seg_far.dcm", enforce_file_format=False)
    add("seg-pixel-spacing-1e5", render("--input", tmp / "ct", "--labels", tmp / "seg_far.dcm"), "PixelSpacing")
    seg = pydicom.dcmread(tmp / "seg_good.dcm")
    seg.SharedFunctionalGroupsSequence[0].PixelMeasuresSequence[0].PixelSpacing = ["1.0", "1.0"]
    seg.save_as(tmp / "seg_nan.dcm", enforce_file_format=False)
    raw = (tmp / "seg_nan.dcm").read_bytes()
    (tmp / "seg_nan.dcm").write_bytes(raw.replace(b"1.0\\1.0 ", b"NaN\\1.0 ", 1))
    add("seg-nan-pixel-spacing", render("--input", tmp / "ct", "--labels", tmp / "seg_nan.dcm"), "PixelSpacing")
    seg = pydicom.dcmread(tmp / "seg_good.dcm")
    del seg.SegmentSequence[0].SegmentNumber
    seg.save_as(tmp / "seg_no_number.dcm", enforce_file_format=False)
    add("seg-without-segment-number", render("--input", tmp / "ct", "--labels", tmp / "seg_no_number.dcm"),
        "SegmentNumber")
    seg = pydicom.dcmread(tmp / "seg_good.dcm")
    seg.NumberOfFrames = 0
    del seg.PerFrameFunctionalGroupsSequence
    seg.PixelData = b""
    seg.save_as(tmp / "seg_zero_frames.dcm", enforce_file_format=False)
    add("seg-with-0-frames", render("--input", tmp / "ct", "--labels", tmp / "seg_zero_frames.dcm"), "frames")

    (tmp / "masks").mkdir()
    vol = np.zeros((4, 16, 12), np.uint8)
    vol[1:3, 2:6, 2:6] = 1
    affine = np.diag([0.6, 0.8, 1.0, 1.0])
    nib.save(nib.Nifti1Image(np.transpose(vol, (2, 1, 0)), affine), str(tmp / "masks" / "liver.nii.gz"))
    vol2 = np.zeros_like(vol)
    vol2[1:3, 8:12, 6:10] = 1
    nib.save(nib.Nifti1Image(np.transpose(vol2, (2, 1, 0)), affine), str(tmp / "masks" / "liver.nii"))
    ct = np.zeros((4, 16, 12), np.int16)
    nib.save(nib.Nifti1Image(np.transpose(ct, (2, 1, 0)), affine), str(tmp / "ct.nii.gz"))
    add("mask-folder-two-masks-of-one-structure", render("--input", tmp / "ct.nii.gz", "--labels", tmp / "masks"),
        "liver", exit=0)
    (tmp / "masks3").mkdir()
    three = np.zeros_like(vol)
    three[1, 2:4, 2:4], three[2, 5:7, 5:7], three[3, 8:10, 8:10] = 1, 2, 3
    nib.save(nib.Nifti1Image(np.transpose(three, (2, 1, 0)), affine), str(tmp / "masks3" / "kidneys.nii.gz"))
    nib.save(nib.Nifti1Image(np.transpose(vol, (2, 1, 0)), affine), str(tmp / "masks3" / "spleen.nii.gz"))
    add("mask-file-holding-labels-1-to-3", render("--input", tmp / "ct.nii.gz", "--labels", tmp / "masks3"),
        "kidneys", exit=0)
    (tmp / "masks_nan").mkdir()
    nan = np.zeros((4, 16, 12), np.float32)
    nan[1, 2, 2] = np.nan
    nan[2, 3:6, 3:6] = 1.0
    nib.save(nib.Nifti1Image(np.transpose(nan, (2, 1, 0)), affine), str(tmp / "masks_nan" / "liver.nii.gz"))
    add("mask-with-nan", render("--input", tmp / "ct.nii.gz", "--labels", tmp / "masks_nan"), "NaN", exit=0)

    z0 = [float(pydicom.dcmread(f).ImagePositionPatient[2]) for f in sources]
    square = [[(1.0, 2.0, z0[1]), (5.0, 2.0, z0[1]), (5.0, 8.0, z0[1]), (1.0, 8.0, z0[1])]]
    _write_rtstruct(tmp / "rt_far.dcm", sources, [[*square[0][:3], (1e30, 8.0, z0[1])]])
    add("rtstruct-vertex-at-1e30", render("--input", tmp / "ct", "--labels", tmp / "rt_far.dcm"), "1e+30")
    _write_rtstruct(tmp / "rt_on.dcm", sources, square, roi_number="on")
    add("rtstruct-text-roi-number", render("--input", tmp / "ct", "--labels", tmp / "rt_on.dcm"),
        "ReferencedROINumber")
    _write_rtstruct(tmp / "rt_empty.dcm", sources, [])
    add("rtstruct-without-contours", render("--input", tmp / "ct", "--labels", tmp / "rt_empty.dcm"), "no contour")
    _write_rtstruct(tmp / "rt_open.dcm", sources, [square[0][:2]])
    add("rtstruct-contour-of-two-points", render("--input", tmp / "ct", "--labels", tmp / "rt_open.dcm"),
        "points")

    # ---- cardiac contour files
    doc = contour_doc()
    doc["planes"][0][1] = [1000.0, 0.0, 0.0]
    (tmp / "long_axis.json").write_text(json.dumps(doc))
    add("contours-plane-axis-1000-long", ["cardiac-report", "--contours", tmp / "long_axis.json"], "planes[0]")
    doc = contour_doc()
    doc["planes"][1][2] = [0.6, 0.8, 0.0]
    (tmp / "skew.json").write_text(json.dumps(doc))
    add("contours-plane-axes-not-orthogonal", ["cardiac-report", "--contours", tmp / "skew.json"], "planes[1]")
    t = np.linspace(0.15 * np.pi, 1.85 * np.pi, 100_000)
    c_shape = np.concatenate([np.stack([20 * np.cos(t), 20 * np.sin(t)], 1),
                              np.stack([12 * np.cos(t[::-1]), 12 * np.sin(t[::-1])], 1)])
    doc = contour_doc()
    doc["levels"][0]["phases"][0]["slices"][0]["endo"] = c_shape.round(4).tolist()
    (tmp / "c_shape.json").write_text(json.dumps(doc))
    add("contours-100000-point-c-shape", ["cardiac-report", "--contours", tmp / "c_shape.json"], "points")
    eight = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    doc = contour_doc()
    doc["levels"][0]["phases"][0]["slices"][0]["endo"] = np.stack(
        [10 * np.sin(eight), 10 * np.sin(eight) * np.cos(eight)], 1).round(4).tolist()
    (tmp / "eight.json").write_text(json.dumps(doc))
    add("contours-figure-eight", ["cardiac-report", "--contours", tmp / "eight.json"], "figure-eight")
    with open(tmp / "huge_shape.npz", "wb") as f:
        np.savez(f, shape=np.array([16, 1000, 1000]), planes=np.zeros((1000, 3, 3)), times_ms=np.zeros(1000),
                 name=np.array("x"))
    add("contours-npz-declaring-16-million", ["cardiac-report", "--contours", tmp / "huge_shape.npz"], "16")

    # ---- video frames whose headers lie
    def frames(name, *pngs):
        folder = tmp / name
        folder.mkdir()
        for k, (w, h, idat) in enumerate(pngs, 1):
            png_with(folder / f"frame_{k:04d}.png", w, h, idat)
        return ["video", "--frames", folder, "--out", tmp / f"{name}.mp4"]
    garbage = os.urandom(4096)
    add("video-png-garbage-idat-huge-header", frames("garbage", (4_000_000, 6_000_000, garbage),
                                                     (4_000_000, 6_000_000, garbage)), "4000000")
    add("video-60000-square-frames", frames("square", (60000, 60000, zlib.compress(b"\0" * 100)),
                                            (60000, 60000, zlib.compress(b"\0" * 100))), "60000")
    add("video-png-garbage-idat", frames("garbage_small", (64, 32, garbage), (64, 32, garbage)), "frame_0001.png")
    add("video-odd-size-frames", frames("odd", (65, 33, None), (65, 33, None)), "2 frames", exit=0,
        writes=tmp / "odd.mp4")

    # ---- a device given as a study
    if os.path.exists("/dev/zero"):
        add("dev-zero-as-input", render("--input", "/dev/zero"), "not a regular file")
        add("dev-zero-as-contours", ["cardiac-report", "--contours", "/dev/zero"], "not a regular file")
        add("dev-zero-as-frames", ["video", "--frames", "/dev/zero", "--out", tmp / "z.mp4"], "not a folder")
    add("labels-with-a-sample", ["render", *SMALL, "--sample", "phantom", "--phantom-size", 16, "--labels",
                                 tmp / "masks", "--out", tmp / "out.png"], "--labels goes with --input")
    return cases
