"""The second bad-input corpus: header fields that hold no usable value (NaN, infinity,
text, too few numbers, zero where a length belongs), headers that lie about layout, bounded
work (a million frames), npz members checked whatever their names, label tables, cardiac
files, and output paths Blender would rewrite. Each case is a command line and the phrase
its one error line (or, for valid input, its output) must hold; tests/helpers/bad_inputs.py
holds the first corpus and the Case type."""
from __future__ import annotations

import json
import os
import shutil
import zipfile

import nibabel as nib
import numpy as np
import pydicom
from pydicom.data import get_testdata_file

from .bad_inputs import SMALL, Case, npy_header
from .dicom_factory import write_series

SUNNYBROOK = os.path.join(os.path.dirname(__file__), "..", "..", "..", "shared", "data", "sunnybrook", "SC-HF-I-2")


def patch_bytes(path, old: bytes, new: bytes) -> None:
    """Replace a placeholder in a file by bytes of the same length (values no DICOM writer
    lets through: 'NaN', 'abc', a two-number position)."""
    data = open(path, "rb").read()
    assert len(old) == len(new) and data.count(old) >= 1, (path, old)
    open(path, "wb").write(data.replace(old, new))


def dicom_with(folder, n=3, **placeholders):
    """A 3-slice series whose first file's fields hold placeholders, then patched: each
    keyword names a field, its value (placeholder, raw bytes)."""
    write_series(folder, [(0, 0, 2.0 * k) for k in range(n)])
    first = os.path.join(folder, "img000.dcm")
    ds = pydicom.dcmread(first)
    for field, (placeholder, _) in placeholders.items():
        setattr(ds, field, placeholder)
    ds.save_as(first, enforce_file_format=False)
    for _, (placeholder, raw) in placeholders.items():
        text = placeholder if isinstance(placeholder, str) else "\\".join(placeholder)
        patch_bytes(first, text.encode(), raw)


def nifti_bytes(shape, dtype=np.int16, **fields) -> bytes:
    """A NIfTI-1 single file of zeros (a ramp for its first voxels) with header fields set."""
    header = nib.Nifti1Header()
    header.set_data_dtype(dtype)
    header.set_data_shape(shape)
    header.set_zooms((1.0,) * len(shape))
    header.set_sform(np.eye(4), code=1)
    header["vox_offset"] = 352
    for k, v in fields.items():
        header[k] = v
    data = np.zeros(shape, dtype)
    data.flat[:min(data.size, 100)] = np.arange(min(data.size, 100))
    return header.binaryblock + b"\x00" * 4 + data.tobytes(order="F")


def nrrd_text(fields: dict, data: bytes = b"") -> bytes:
    lines = ["NRRD0004"] + [f"{k}: {v}" for k, v in fields.items()]
    return ("\n".join(lines) + "\n\n").encode() + data


def contour_doc() -> dict:
    """A valid two-slice, two-phase Volumina contour file (circles)."""
    t = np.linspace(0, 2 * np.pi, 24, endpoint=False)

    def ring(r):
        return np.stack([r * np.cos(t), r * np.sin(t)], 1).round(3).tolist()
    slices = [{"endo": ring(20), "epi": ring(28)}, {"endo": ring(15), "epi": ring(23)}]
    es = [{"endo": ring(14), "epi": ring(25)}, {"endo": ring(10), "epi": ring(21)}]
    return {"format": "volumina-cardiac", "version": 1, "name": "rings", "times_ms": [0.0, 300.0],
            "planes": [[[0, 0, -10.0 * s], [1, 0, 0], [0, 1, 0]] for s in range(2)],
            "levels": [{"phases": [{"slices": slices}, {"slices": es}]}]}


def build(tmp) -> list[Case]:
    """Every case, its files written under ``tmp`` (a pathlib.Path)."""
    cases = []

    def add(name, args, expect, exit=2, writes=None, **env):
        cases.append(Case(name, [str(a) for a in args], expect, env, exit, None if writes is None else str(writes)))

    def render(*args):
        return ["render", *SMALL, *args, "--out", tmp / "out.png"]

    # DICOM: each numeric field as a value, named with its file
    dicom_with(tmp / "nan_slope", RescaleSlope=("7.777777", b"NaN     "))
    add("dicom-nan-rescale-slope", render("--input", tmp / "nan_slope"), "RescaleSlope")
    dicom_with(tmp / "inf_slope", RescaleSlope=("7.777777", b"inf     "))
    add("dicom-inf-rescale-slope", render("--input", tmp / "inf_slope"), "RescaleSlope")
    dicom_with(tmp / "nan_intercept", RescaleIntercept=("-1024.25", b"nan     "))
    add("dicom-nan-rescale-intercept", render("--input", tmp / "nan_intercept"), "RescaleIntercept")
    dicom_with(tmp / "two_position", ImagePositionPatient=(["1.5", "2.5", "3.5"], b"1.5\\2.5    "))
    add("dicom-two-number-position", render("--input", tmp / "two_position"), "ImagePositionPatient")
    dicom_with(tmp / "nan_position", ImagePositionPatient=(["1.5", "2.5", "3.5"], b"1.5\\nan\\3.5"))
    add("dicom-nan-position", render("--input", tmp / "nan_position"), "ImagePositionPatient")
    dicom_with(tmp / "nan_orientation", ImageOrientationPatient=(["1", "0", "0", "0", "1", "0"], b"1\\0\\0\\0\\1\\N"))
    add("dicom-nan-orientation", render("--input", tmp / "nan_orientation"), "ImageOrientationPatient")
    dicom_with(tmp / "zero_spacing", PixelSpacing=(["0.8", "0.6"], b"0.0\\0.6"))
    add("dicom-zero-pixel-spacing", render("--input", tmp / "zero_spacing"), "PixelSpacing")
    write_series(tmp / "cine_text_time", [(0, 0, 0)] * 3 + [(0, 0, 2)] * 3, trigger_times=[0, 40, 80] * 2)
    first = pydicom.dcmread(tmp / "cine_text_time" / "img000.dcm")
    first.TriggerTime = "12345"
    first.save_as(tmp / "cine_text_time" / "img000.dcm", enforce_file_format=False)
    patch_bytes(tmp / "cine_text_time" / "img000.dcm", b"12345 ", b"abc   ")
    add("dicom-text-trigger-time", render("--input", tmp / "cine_text_time"), "TriggerTime")
    write_series(tmp / "no_spacing", [(0, 0, 2.0 * k) for k in range(3)])
    for f in os.listdir(tmp / "no_spacing"):
        ds = pydicom.dcmread(tmp / "no_spacing" / f)
        del ds.PixelSpacing
        ds.save_as(tmp / "no_spacing" / f, enforce_file_format=False)
    add("dicom-without-pixel-spacing", render("--input", tmp / "no_spacing"), "1 mm pixels are assumed", exit=0)
    ds = pydicom.dcmread(get_testdata_file("CT_small.dcm"))
    ds.NumberOfFrames = 2
    ds.PixelData = ds.PixelData * 2
    ds.save_as(tmp / "two_frames_one_position.dcm", enforce_file_format=False)
    add("dicom-multiframe-without-positions", render("--input", tmp / "two_frames_one_position.dcm"),
        "carry no positions of their own", exit=0)

    # NIfTI
    (tmp / "nan_inter.nii").write_bytes(nifti_bytes((8, 8, 8), scl_slope=2.0, scl_inter=np.nan))
    add("nifti-nan-scl-inter", render("--input", tmp / "nan_inter.nii"), "scl_inter")
    (tmp / "inf_slope.nii").write_bytes(nifti_bytes((8, 8, 8), scl_slope=np.inf, scl_inter=0.0))
    add("nifti-inf-scl-slope", render("--input", tmp / "inf_slope.nii"), "scl_slope")
    (tmp / "overflow_slope.nii").write_bytes(nifti_bytes((8, 8, 8), scl_slope=3e38, scl_inter=0.0))
    add("nifti-slope-overflows-float32", render("--input", tmp / "overflow_slope.nii"), "scl_slope")
    zero_col = np.eye(4)
    zero_col[:3, 1] = 0.0
    (tmp / "zero_sform.nii").write_bytes(nifti_bytes((8, 8, 8), srow_x=zero_col[0], srow_y=zero_col[1],
                                                     srow_z=zero_col[2], qform_code=0))
    add("nifti-zero-sform-column", render("--input", tmp / "zero_sform.nii"), "sform")
    (tmp / "nan_pixdim.nii").write_bytes(nifti_bytes((8, 8, 8), pixdim=[1, np.nan, 1, 1, 1, 1, 1, 1], sform_code=0))
    add("nifti-nan-pixdim", render("--input", tmp / "nan_pixdim.nii"), "pixdim")
    (tmp / "offset0.nii").write_bytes(nifti_bytes((8, 8, 8), vox_offset=0))
    add("nifti-vox-offset-zero", render("--input", tmp / "offset0.nii"), "vox_offset")
    (tmp / "trailing.nii").write_bytes(nifti_bytes((8, 8, 8, 1, 1)))
    add("nifti-5d-trailing-unit-dimensions", render("--input", tmp / "trailing.nii"), "(8, 8, 8) voxels", exit=0)
    header = nib.Nifti2Header()
    header.set_data_dtype(np.uint8)
    header.set_data_shape((2, 2, 2, 1_000_000))
    header["vox_offset"] = 544
    with open(tmp / "million.nii", "wb") as f:
        f.write(header.binaryblock + b"\x00" * 4 + bytes(8_000_000))
    add("nifti2-a-million-frames", render("--input", tmp / "million.nii"), "frames")
    (tmp / "given_spacing.nii").write_bytes(nifti_bytes((8, 8, 8)))
    add("nifti-spacing-option", render("--input", tmp / "given_spacing.nii", "--spacing", 2, 2, 2), "--spacing")

    # NRRD
    raw = np.arange(512, dtype=np.int16).tobytes()
    base = {"type": "short", "dimension": 3, "sizes": "8 8 8", "endian": "little", "encoding": "raw"}
    (tmp / "none_dirs.nrrd").write_bytes(nrrd_text({**base, "space": "left-posterior-superior",
                                                    "space directions": "none none none"}, raw))
    add("nrrd-all-none-directions", render("--input", tmp / "none_dirs.nrrd"), "space directions")
    (tmp / "zero_dir.nrrd").write_bytes(nrrd_text({**base, "space": "left-posterior-superior",
                                                   "space directions": "(0,0,0) (0,1,0) (0,0,1)"}, raw))
    add("nrrd-zero-space-direction", render("--input", tmp / "zero_dir.nrrd"), "space directions")
    (tmp / "short_kinds.nrrd").write_bytes(nrrd_text({**base, "kinds": "domain domain"}, raw))
    add("nrrd-short-kinds", render("--input", tmp / "short_kinds.nrrd"), "kinds")
    (tmp / "nan_spacings.nrrd").write_bytes(nrrd_text({**base, "spacings": "1 nan 1"}, raw))
    add("nrrd-nan-spacings", render("--input", tmp / "nan_spacings.nrrd"), "spacings")
    (tmp / "detached.nhdr").write_bytes(nrrd_text({**base, "data file": "missing.raw"}))
    add("nrrd-missing-data-file", render("--input", tmp / "detached.nhdr"), "missing.raw")
    seg = nrrd_text({"type": "unsigned char", "dimension": 3, "sizes": "8 8 8", "endian": "little",
                     "encoding": "raw", "Segment0_ID": "s0", "Segment0_Name": "liver",
                     "Segment0_LabelValue": "one", "Segment0_Layer": "0"}, bytes(512))
    (tmp / "label_one.seg.nrrd").write_bytes(seg)
    np.save(tmp / "small.npy", np.zeros((8, 8, 8), np.int16))
    add("seg-nrrd-text-label-value", render("--input", tmp / "small.npy", "--labels", tmp / "label_one.seg.nrrd"),
        "LabelValue")

    # npz: fields as values, members from their headers whatever their names
    np.savez(tmp / "dir_strings.npz", data=np.zeros((8, 8, 8), np.float32), direction=np.array(["a"] * 9))
    add("npz-direction-strings", render("--input", tmp / "dir_strings.npz"), "direction")
    np.savez(tmp / "nan_spacing.npz", data=np.zeros((8, 8, 8), np.float32), spacing=np.array([1.0, np.nan, 1.0]))
    add("npz-nan-spacing", render("--input", tmp / "nan_spacing.npz"), "spacing")
    with zipfile.ZipFile(tmp / "bomb_noext.npz", "w", zipfile.ZIP_DEFLATED, compresslevel=1) as z, \
            z.open("data", "w", force_zip64=True) as member:
        member.write(npy_header((1024, 1024, 1024)))
        zeros = bytes(1 << 24)
        for _ in range(4):
            member.write(zeros)
    add("npz-bomb-member-without-suffix", render("--input", tmp / "bomb_noext.npz"), "declares")
    good = tmp / "whole.npz"
    np.savez(good, data=np.arange(4096, dtype=np.float32).reshape(16, 16, 16))
    blob = bytearray(good.read_bytes())
    with zipfile.ZipFile(good) as z:
        info = z.getinfo("data.npy")
    start = info.header_offset + 30 + len(info.filename) + len(info.extra)
    del blob[start + 1000:start + 9000]          # the member's bytes cut short, its sizes unchanged
    (tmp / "cut_member.npz").write_bytes(bytes(blob))
    add("npz-truncated-member", render("--input", tmp / "cut_member.npz"), "damaged")

    # raw: the value type as given
    (tmp / "data.raw").write_bytes(bytes(8 * 8 * 8 * 2))
    add("raw-object-dtype", render("--input", tmp / "data.raw", "--raw-shape", 8, 8, 8, "--raw-dtype", "object"),
        "--raw-dtype")
    add("raw-text-dtype", render("--input", tmp / "data.raw", "--raw-shape", 8, 8, 8, "--raw-dtype", "<U2"),
        "--raw-dtype")
    ramp = (np.arange(512) % 100).astype(">i2").reshape(8, 8, 8)
    (tmp / "big_endian.raw").write_bytes(ramp.tobytes())
    add("raw-big-endian", render("--input", tmp / "big_endian.raw", "--raw-shape", 8, 8, 8, "--raw-dtype", ">i2"),
        "big-endian", exit=0)

    # transfer functions
    (tmp / "huge_tf.json").write_text(json.dumps({"type": "component", "field": "scalar", "tf": {
        "opacity_points": [[0, 0], [1e308, 1]], "color_stops": [[0, [1, 1, 1]], [1e308, [1, 0, 0]]]}}))
    add("tf-1e308", render("--sample", "phantom", "--phantom-size", 16, "--tf", tmp / "huge_tf.json"), "1e+308")

    # cardiac contour files
    def contours(name, change):
        doc = contour_doc()
        change(doc)
        path = tmp / f"{name}.json"
        path.write_text(json.dumps(doc))
        return ["cardiac-report", "--contours", path]
    add("contours-nan-plane-axes", contours("nan_axes", lambda d: d["planes"][0][1].__setitem__(0, float("nan"))),
        "planes")
    add("contours-nan-times", contours("nan_times", lambda d: d["times_ms"].__setitem__(1, float("nan"))),
        "times_ms")
    add("contours-negative-ed-phase", contours("neg_ed", lambda d: d.update(ed_phase=-1)), "ed_phase")
    add("contours-ed-phase-beyond", contours("far_ed", lambda d: d.update(ed_phase=3)), "ed_phase")
    add("contours-text-septum-angle", contours("text_septum", lambda d: d.update(septum_angle_deg="left")),
        "septum_angle_deg")
    add("contours-huge-coordinates", contours("huge", lambda d: d["levels"][0]["phases"][0]["slices"][0]["endo"]
                                              .__setitem__(0, [1e30, 0.0])), "1e+30")

    # Sunnybrook cases with damaged headers (a copy of a real case, one file changed)
    if os.path.isdir(SUNNYBROOK):
        def sunnybrook(name, change):
            case = tmp / name
            shutil.copytree(SUNNYBROOK, case)
            files = sorted(os.listdir(case / "dicom"), key=lambda f: int(f.split(".")[0]))
            change(case, files)
            return ["cardiac-report", "--sunnybrook", case]

        def header(case, f, **fields):
            ds = pydicom.dcmread(case / "dicom" / f)
            for k, v in fields.items():
                setattr(ds, k, v)
            ds.save_as(case / "dicom" / f, enforce_file_format=False)

        def two_numbers(case, files):
            header(case, files[0], ImagePositionPatient=["1.5", "2.5", "3.5"])
            patch_bytes(case / "dicom" / files[0], b"1.5\\2.5\\3.5", b"1.5\\2.5    ")
        add("sunnybrook-two-number-position", sunnybrook("sb_two", two_numbers), "ImagePositionPatient")
        add("sunnybrook-zero-pixel-spacing",
            sunnybrook("sb_zero", lambda c, fs: header(c, fs[0], PixelSpacing=[0.0, 1.0])), "PixelSpacing")
        add("sunnybrook-duplicate-instance-numbers",
            sunnybrook("sb_dup", lambda c, fs: header(c, fs[1], InstanceNumber=int(fs[0].split(".")[0]))),
            "InstanceNumber")

        def huge(case, files):
            f = sorted(os.listdir(case / "i-contours"))[0]
            (case / "i-contours" / f).write_text("1e30 1e30\n10 10\n20 10\n")
        add("sunnybrook-huge-contour-coordinates", sunnybrook("sb_huge", huge), "outside")

    # label tables
    np.save(tmp / "labels.npy", np.arange(512).reshape(8, 8, 8) % 3)
    (tmp / "dup.json").write_text(json.dumps({"1": "liver", "2": "liver"}))
    add("label-table-duplicate-name", render("--input", tmp / "small.npy", "--labels", tmp / "labels.npy",
                                             "--label-names", tmp / "dup.json"), "liver", exit=0)
    with open(tmp / "big_table.json", "w") as f:
        json.dump({str(k): "x" * 60 for k in range(80000)}, f)
    add("label-table-over-the-limit", render("--input", tmp / "small.npy", "--labels", tmp / "labels.npy",
                                             "--label-names", tmp / "big_table.json"), "MiB")

    # output paths as typed: Blender's templates and relative prefix are not applied to them
    phantom = ["render", "--engine", "cycles", "--size", 16, "--samples", 1, "--sample", "phantom",
               "--phantom-size", 16]             # (Blender writes Cycles' images: its path rules apply)
    (tmp / "br{x}ce").mkdir()
    add("out-braces-in-folder", [*phantom, "--out", tmp / "br{x}ce" / "a.png"], "br{x}ce", exit=0,
        writes=tmp / "br{x}ce" / "a.png")
    (tmp / "d").mkdir()
    add("out-double-slash", [*phantom, "--out", f"{tmp}/d//b.png"], "b.png", exit=0, writes=tmp / "d" / "b.png")
    add("out-hash-in-name", [*phantom, "--out", tmp / "frame_##.png"], "frame_##.png", exit=0,
        writes=tmp / "frame_##.png")
    (tmp / "tUnsaved").mkdir()
    add("out-folder-named-like-a-template", [*phantom, "--out", tmp / "tUnsaved" / "x.png"], "x.png", exit=0,
        writes=tmp / "tUnsaved" / "x.png")
    add("out-name-over-255", [*phantom, "--out", tmp / ("n" * 300 + ".png")], "255")
    add("out-path-over-4096", [*phantom, "--out", "/" + "/".join(["p" * 200] * 22) + "/a.png"], "4096")
    return cases

