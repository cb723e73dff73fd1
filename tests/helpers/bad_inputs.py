"""A corpus of bad inputs a user (or an attacker) can hand Volumina's command line, built by
code in a temporary folder: small files whose headers lie, bombs, damaged archives,
impossible geometry and out-of-range options. Each case names the words its one-line
error must contain."""
from __future__ import annotations

import gzip
import io
import json
import os
import pathlib
import plistlib
import stat
import tarfile
import zipfile
from dataclasses import dataclass, field

import nibabel as nib
import numpy as np

from .dicom_factory import write_series

SMALL = ["--engine", "volumina-ref", "--size", "16"]


@dataclass
class Case:
    name: str
    args: list
    expect: str                      # a phrase its one error line (or, for exit 0, stdout) must hold
    env: dict = field(default_factory=dict)
    exit: int = 2                    # 0: valid, though odd, input that must say what it found
    writes: str | None = None        # a file that must then exist, whole (an output path as typed)


def nifti_header(shape, dtype=np.int16) -> bytes:
    """The 352 bytes of a NIfTI-1 single file declaring ``shape`` of ``dtype``."""
    header = nib.Nifti1Header()
    header.set_data_dtype(dtype)
    header.set_data_shape(shape)
    header.set_zooms((1.0,) * len(shape))
    header["vox_offset"] = 352
    return header.binaryblock + b"\x00" * 4


def gzip_zeros(path, header: bytes, nbytes: int, chunk=1 << 24):
    """A gzip of ``header`` followed by ``nbytes`` zeros, streamed (a bomb: ~1000:1)."""
    zeros = bytes(chunk)
    with gzip.open(path, "wb", compresslevel=1) as f:
        f.write(header)
        while nbytes > 0:
            f.write(zeros[:min(chunk, nbytes)])
            nbytes -= chunk


def npy_header(shape, dtype="<i2") -> bytes:
    text = repr({"descr": dtype, "fortran_order": False, "shape": tuple(shape)}).encode()
    text += b" " * (63 - (len(text) + 10) % 64) + b"\n"
    return b"\x93NUMPY\x01\x00" + len(text).to_bytes(2, "little") + text


def inv3(path, main: dict, members: dict):
    with tarfile.open(path, "w:gz") as tar:
        for name, data in {"main.plist": plistlib.dumps(main), **members}.items():
            info = tarfile.TarInfo(name)
            info.size = len(data)
            tar.addfile(info, io.BytesIO(data))


def inv3_bomb(path, shape, nbytes=None):
    """An InVesalius project whose matrix.dat is ``shape`` int16 zeros (or its first
    ``nbytes``), streamed."""
    nbytes = int(np.prod(shape)) * 2 if nbytes is None else nbytes   # (the member holds nbytes)
    main = {"matrix": {"shape": list(shape), "dtype": "int16", "filename": "matrix.dat"},
            "spacing": [1.0, 1.0, 1.0], "masks": {}}
    plist = plistlib.dumps(main)
    with tarfile.open(path, "w:gz", compresslevel=1) as tar:
        info = tarfile.TarInfo("main.plist")
        info.size = len(plist)
        tar.addfile(info, io.BytesIO(plist))
        info = tarfile.TarInfo("matrix.dat")
        info.size = nbytes
        tar.addfile(info, _Zeros(nbytes))


class _Zeros(io.RawIOBase):
    def __init__(self, n):
        self.left = n

    def readable(self):
        return True

    def readinto(self, b):
        n = min(len(b), self.left)
        b[:n] = bytes(n)
        self.left -= n
        return n


def build(tmp) -> list[Case]:
    """Every case, its files written under ``tmp`` (a pathlib.Path)."""
    cases = []

    def add(name, args, expect, exit=2, **env):
        cases.append(Case(name, [str(a) for a in args], expect, env, exit))

    def render(*args):
        return ["render", *SMALL, *args, "--out", tmp / "out.png"]

    # geometry and headers trusted before checking
    write_series(tmp / "zero_iop", [(0, 0, k) for k in range(3)], iop=(0, 0, 0, 0, 0, 0))
    add("dicom-zero-orientation", render("--input", tmp / "zero_iop"), "orientation")
    write_series(tmp / "parallel_iop", [(0, 0, k) for k in range(3)], iop=(1, 0, 0, 1, 0, 0))
    add("dicom-parallel-orientation", render("--input", tmp / "parallel_iop"), "orientation")
    (tmp / "huge.nii").write_bytes(nifti_header((30000, 30000, 30000)) + bytes(1024))
    add("nifti-huge-header", render("--input", tmp / "huge.nii"), "declares")
    with gzip.open(tmp / "huge.nii.gz", "wb") as f:
        f.write(nifti_header((30000, 30000, 30000)) + bytes(1024))
    add("nifti-gz-huge-header", render("--input", tmp / "huge.nii.gz"), "declares")
    (tmp / "short.nii").write_bytes(nifti_header((64, 64, 64)) + bytes(1024))
    add("nifti-truncated", render("--input", tmp / "short.nii"), "truncated")
    (tmp / "huge.npy").write_bytes(npy_header((100000, 100000, 100000)) + bytes(1024))
    add("npy-huge-header", render("--input", tmp / "huge.npy"), "declares")
    (tmp / "data.raw").write_bytes(bytes(4096))
    add("raw-overflowing-shape", render("--input", tmp / "data.raw", "--raw-shape", 2 ** 32, 2 ** 32, 2 ** 32),
        "shape")
    add("raw-negative-shape", render("--input", tmp / "data.raw", "--raw-shape", -4, 32, 32), "out of range")
    add("raw-huge-dimension", render("--input", tmp / "data.raw", "--raw-shape", 3_000_000_000, 1, 1), "shape")
    add("raw-wrong-size", render("--input", tmp / "data.raw", "--raw-shape", 16, 16, 16), "bytes")
    inv3(tmp / "spacing2.inv3", {"matrix": {"shape": [4, 4, 4], "dtype": "int16", "filename": "matrix.dat"},
                                 "spacing": [1.0, 1.0], "masks": {}}, {"matrix.dat": bytes(128)})
    add("inv3-two-number-spacing", render("--input", tmp / "spacing2.inv3"), "spacing")
    np.save(tmp / "small.npy", np.zeros((8, 8, 8), np.int16))
    add("isotropic-explosion", render("--input", tmp / "small.npy", "--spacing", 1000, 0.001, 0.001,
                                      "--isotropic"), "longer one way")
    np.save(tmp / "nan.npy", np.full((4, 4, 4), np.nan, np.float32))
    add("nan-values", render("--input", tmp / "nan.npy"), "NaN")

    # memory: bombs refused (over the read limit) or read within it, never inflated whole
    gzip_zeros(tmp / "bomb.nii.gz", nifti_header((2048, 2048, 1024)), 1 << 26)   # declares 8 GiB
    add("nifti-gzip-bomb", render("--input", tmp / "bomb.nii.gz"), "declares")
    inv3_bomb(tmp / "bomb.inv3", (1024, 1024, 1024), 1 << 26)
    add("inv3-bomb", render("--input", tmp / "bomb.inv3"), "declares")
    with open(tmp / "bomb.npz", "wb") as f:
        _npz_bomb(f, (1024, 1024, 1024), 1 << 26)
    add("npz-bomb", render("--input", tmp / "bomb.npz"), "declares")

    # parsers
    (tmp / "nested.json").write_text("[" * 100000 + "]" * 100000)
    add("tf-deeply-nested", render("--sample", "phantom", "--phantom-size", 16, "--tf", tmp / "nested.json"),
        "nested")
    (tmp / "binary.json").write_bytes(bytes(range(256)) * 4)
    add("tf-binary", render("--sample", "phantom", "--phantom-size", 16, "--tf", tmp / "binary.json"), "JSON")
    (tmp / "wrong.json").write_text(json.dumps({"op": "nonsense"}))
    add("tf-unknown-node", render("--sample", "phantom", "--phantom-size", 16, "--tf", tmp / "wrong.json"),
        "wrong.json")
    good = gzip.compress(nifti_header((16, 16, 16)) + np.arange(4096, dtype=np.int16).tobytes())
    damaged = bytearray(good)
    for k in range(40, len(damaged) - 20, 97):
        damaged[k] ^= 0x5A
    (tmp / "damaged.nii.gz").write_bytes(bytes(damaged))
    add("nifti-gz-flipped-bytes", render("--input", tmp / "damaged.nii.gz"), "damaged")
    (tmp / "random.npy").write_bytes(np.random.default_rng(1).bytes(5000))
    add("npy-random-bytes", render("--input", tmp / "random.npy"), "not a NumPy")
    (tmp / "random.npz").write_bytes(np.random.default_rng(2).bytes(5000))
    add("npz-random-bytes", render("--input", tmp / "random.npz"), "not a NumPy")
    (tmp / "random.nrrd").write_bytes(b"NRRD0004\n" + np.random.default_rng(3).bytes(3000))
    add("nrrd-random-bytes", render("--input", tmp / "random.nrrd"), "nrrd")
    (tmp / "random.inv3").write_bytes(np.random.default_rng(4).bytes(3000))
    add("inv3-random-bytes", render("--input", tmp / "random.inv3"), "InVesalius")
    labels4d = tmp / "labels4d.nii"
    nib.save(nib.Nifti1Image(np.zeros((8, 8, 8, 3), np.int16), np.eye(4)), str(labels4d))
    add("label-map-4d", render("--input", tmp / "small.npy", "--labels", labels4d), "frames")

    # outputs
    locked = tmp / "locked"          # read-only (to anyone but root: then /sys, which refuses root too)
    locked.mkdir()
    os.chmod(locked, stat.S_IRUSR | stat.S_IXUSR)
    locked = locked if os.geteuid() != 0 else pathlib.Path("/sys")
    phantom = ["render", *SMALL, "--sample", "phantom", "--phantom-size", 16]
    add("out-read-only-folder", [*phantom, "--out", locked / "a.png"], "cannot write into")
    add("out-missing-folder-in-a-file", [*phantom, "--out", tmp / "small.npy" / "a.png"], "folder")
    (tmp / "already_a_dir.png").mkdir()
    add("out-is-a-directory", [*phantom, "--out", tmp / "already_a_dir.png"], "folder")
    add("out-unsupported-extension", [*phantom, "--out", tmp / "a.gif"], "extension")
    add("out-jpg-from-cycles", ["render", "--engine", "cycles", "--size", 16, "--sample", "phantom",
                                "--phantom-size", 16, "--out", tmp / "a.jpg"], "extension")

    # hangs: huge images are refused, not clamped
    for size in (100000, 0, -5, 7):
        add(f"size-{size}", ["render", "--engine", "cycles", "--size", size, "--out", tmp / "s.png"],
            "out of range")
    add("gpu-size-over-the-limit", ["render", "--engine", "volumina-gpu", "--size", 5000, "--out",
                                    tmp / "g.png"], "at most 4096")

    # silent or misleading answers
    add("spacing-zero", render("--input", tmp / "small.npy", "--spacing", 0, 1, 1), "out of range")
    add("spacing-negative", render("--input", tmp / "small.npy", "--spacing", -1, 1, 1), "out of range")
    add("spacing-nan", render("--input", tmp / "small.npy", "--spacing", "nan", 1, 1), "out of range")
    add("max-voxels-zero", render("--sample", "phantom", "--max-voxels", 0), "out of range")
    add("samples-negative", ["render", "--engine", "cycles", "--samples", -1, "--out", tmp / "c.png"],
        "out of range")
    add("samples-zero", ["render", "--engine", "cycles", "--samples", 0, "--out", tmp / "c.png"],
        "out of range (1 to 65536)")      # not silently the quality preset's count
    add("phantom-size-zero", render("--sample", "phantom", "--phantom-size", 0), "out of range")
    add("step-zero", render("--sample", "phantom", "--phantom-size", 16, "--step", 0), "out of range")
    (tmp / "a_folder").mkdir()
    add("mesh-is-a-folder", render("--sample", "phantom", "--phantom-size", 16, "--tf", _distance_tf(tmp),
                                   "--distance", "mesh", "--mesh", tmp / "a_folder"), "folder")
    add("missing-ct-head-sample", render("--sample", "ct-head"), "VOLUMINA_CT_HEAD",
        VOLUMINA_CT_HEAD=str(tmp / "no_such_head.nii.gz"))
    add("constant-volume", ["render", "--engine", "volumina-gpu", "--size", 16, "--input", tmp / "small.npy",
                            "--out", tmp / "k.png"], "every voxel is 0", exit=0)
    add("missing-input", render("--input", tmp / "none.nii"), "does not exist: check the path")
    add("unknown-extension", render("--input", tmp / "wrong.json"), "unknown file type")
    # the cache in a place nobody may write
    add("read-only-cache", render("--sample", "phantom", "--phantom-size", 16), "VOLUMINA_CACHE",
        VOLUMINA_CACHE=str(locked / "cache"))
    return cases


def _distance_tf(tmp):
    path = tmp / "distance.json"
    white = [1.0, 1.0, 1.0]
    path.write_text(json.dumps({"type": "component", "field": "distance",
                                "tf": {"opacity_points": [[0, 0], [10, 1]], "color_stops": [[0, white], [10, white]]}}))
    return path


def _npz_bomb(f, shape, nbytes=None):
    """An .npz whose one member declares ``shape`` int16 and holds ``nbytes`` zeros (all
    of them by default), deflated, streamed."""
    with zipfile.ZipFile(f, "w", zipfile.ZIP_DEFLATED, compresslevel=1) as z, \
            z.open("volume.npy", "w", force_zip64=True) as member:
        member.write(npy_header(shape))
        left = int(np.prod(shape)) * 2 if nbytes is None else nbytes
        zeros = bytes(1 << 24)
        while left > 0:
            member.write(zeros[:min(len(zeros), left)])
            left -= len(zeros)


