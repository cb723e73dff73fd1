"""Every reader of FORMATS on a small file of its own format whose header declares twice
what this computer's memory holds for reading: refused in one VolumeReadError naming the
file, before the declared data is allocated (peak traced allocations under 0.3 GB). A
format without a header-lie writer here fails the test, so a new reader needs one."""
import math
import os
import shutil
import struct
import tracemalloc

import nibabel as nib
import numpy as np
import pytest
import tifffile
import zarr
from helpers.bad_inputs import inv3_bomb, nifti_header, npy_header
from helpers.bad_inputs_round3 import png_with as _png
from helpers.dicom_factory import write_series

from volumina.core.errors import VolumeReadError
from volumina.core.io.limits import memory_limit
from volumina.core.io.read import FORMATS, read_volume

NIBABEL_DATA = os.path.join(os.path.dirname(nib.__file__), "tests", "data")
BOUND = 0.3 * 2 ** 30


def side() -> int:
    """A cube side whose voxels are twice what memory_limit allows."""
    return int(math.ceil((2 * memory_limit()) ** (1 / 3)))


def lie_dicom(tmp, n):
    write_series(tmp / "series", [(0, 0, z) for z in range(2)])
    for f in (tmp / "series").iterdir():
        raw = f.read_bytes()
        tags = (b"\x28\x00\x10\x00US\x02\x00\x10\x00", b"\x28\x00\x11\x00US\x02\x00\x0c\x00")   # Rows 16, Columns 12
        for tag in tags:
            assert tag in raw
            raw = raw.replace(tag, tag[:8] + struct.pack("<H", 65000))
        f.write_bytes(raw)
    return tmp / "series" / "img000.dcm"


def lie_nifti(tmp, n):
    (tmp / "lie.nii").write_bytes(nifti_header((n, n, n)) + b"\0" * 64)
    return tmp / "lie.nii"


def lie_analyze(tmp, n):
    h = nib.AnalyzeHeader()
    h.set_data_shape((n, n, n))
    h.set_data_dtype(np.int16)
    (tmp / "lie.hdr").write_bytes(h.binaryblock)
    (tmp / "lie.img").write_bytes(b"\0" * 64)
    return tmp / "lie.hdr"


def lie_mgh(tmp, n):
    img = nib.MGHImage(np.zeros((2, 2, 2), np.float32), np.eye(4))
    img.to_filename(str(tmp / "small.mgh"))
    raw = bytearray((tmp / "small.mgh").read_bytes())
    struct.pack_into(">3i", raw, 4, n, n, n)                  # width, height, depth after the version
    (tmp / "lie.mgh").write_bytes(bytes(raw))
    return tmp / "lie.mgh"


def lie_minc(tmp, n):
    raw = bytearray(open(os.path.join(NIBABEL_DATA, "tiny.mnc"), "rb").read())
    for name in (b"xspace", b"yspace", b"zspace"):               # netCDF dimension list: name, padding, length
        at = raw.index(name) + 8
        struct.pack_into(">i", raw, at, n)
    (tmp / "lie.mnc").write_bytes(bytes(raw))
    return tmp / "lie.mnc"


def lie_parrec(tmp, n):
    text = open(os.path.join(NIBABEL_DATA, "phantom_EPI_asc_CLEAR_2_1.PAR"), encoding="latin-1").read()
    text = text.replace("   64   64  ", f" {n:5d}{n:5d}  ")
    (tmp / "lie.PAR").write_text(text, encoding="latin-1")
    shutil.copy(os.path.join(NIBABEL_DATA, "phantom_EPI_asc_CLEAR_2_1.REC"), tmp / "lie.REC")
    return tmp / "lie.PAR"


def lie_afni(tmp, n):
    text = open(os.path.join(NIBABEL_DATA, "scaled+tlrc.HEAD"), encoding="latin-1").read()
    head, _, rest = text.partition("name = DATASET_DIMENSIONS")
    count_line, values, tail = rest.split("\n", 2)[0], rest.split("\n", 2)[1], rest.split("\n", 2)[2]
    values = f" {n} {n} {n} 0 0"
    (tmp / "lie+tlrc.HEAD").write_text(head + "name = DATASET_DIMENSIONS" + count_line + "\n" + values + "\n" + tail,
                                       encoding="latin-1")
    (tmp / "lie+tlrc.BRIK").write_bytes(b"\0" * 64)
    return tmp / "lie+tlrc.HEAD"


def lie_nrrd(tmp, n):
    (tmp / "lie.nrrd").write_bytes(f"NRRD0004\ntype: short\ndimension: 3\nsizes: {n} {n} {n}\nendian: little\n"
                                   "encoding: raw\n\n".encode() + b"\0" * 64)
    return tmp / "lie.nrrd"


def lie_metaimage(tmp, n):
    (tmp / "lie.mha").write_bytes(f"ObjectType = Image\nNDims = 3\nDimSize = {n} {n} {n}\nElementType = MET_SHORT\n"
                                  "ElementDataFile = LOCAL\n".encode() + b"\0" * 64)
    return tmp / "lie.mha"


def lie_mrc(tmp, n):
    head = bytearray(1024)
    struct.pack_into("<3i", head, 0, n, n, n)
    struct.pack_into("<i", head, 12, 2)
    struct.pack_into("<3i", head, 28, n, n, n)
    struct.pack_into("<3f", head, 40, float(n), float(n), float(n))
    struct.pack_into("<3i", head, 64, 1, 2, 3)
    head[208:212] = b"MAP "
    head[212:216] = bytes([0x44, 0x44, 0, 0])
    (tmp / "lie.mrc").write_bytes(bytes(head) + b"\0" * 64)
    return tmp / "lie.mrc"


def lie_ome_zarr(tmp, n):
    root = zarr.open_group(str(tmp / "lie.zarr"), mode="w", zarr_format=2)
    root.create_array("0", shape=(n, n, n), chunks=(64, 64, 64), dtype="uint16")      # no chunk written
    root.attrs["multiscales"] = [{"version": "0.4", "axes": [{"name": a, "type": "space"} for a in "zyx"],
                                  "datasets": [{"path": "0", "coordinateTransformations": [
                                      {"type": "scale", "scale": [1.0, 1.0, 1.0]}]}]}]
    return tmp / "lie.zarr"


def lie_tiff(tmp, n):
    tifffile.imwrite(tmp / "small.tif", np.zeros((16, 16), np.uint16), photometric="minisblack")
    raw = bytearray((tmp / "small.tif").read_bytes())
    tif = tifffile.TiffFile(tmp / "small.tif")
    for code in (256, 257):                                      # ImageWidth, ImageLength
        tag = tif.pages[0].tags[code]
        fmt = "<H" if tag.dtype == 3 else "<I"
        struct.pack_into(fmt, raw, tag.valueoffset, 65000)
    tif.close()
    (tmp / "lie.tif").write_bytes(bytes(raw))
    return tmp / "lie.tif"


def lie_image_stack(tmp, n):
    (tmp / "pngs").mkdir()
    for k in range(2):
        _png(tmp / "pngs" / f"s{k}.png", 65000, 65000, b"")
    return tmp / "pngs"


def lie_inv3(tmp, n):
    inv3_bomb(tmp / "lie.inv3", (n, n, n), nbytes=64)
    return tmp / "lie.inv3"


def lie_numpy(tmp, n):
    (tmp / "lie.npy").write_bytes(npy_header((n, n, n)) + b"\0" * 64)
    return tmp / "lie.npy"


LIARS = {"dicom": lie_dicom, "nifti": lie_nifti, "analyze": lie_analyze, "mgh": lie_mgh, "minc": lie_minc,
         "parrec": lie_parrec, "afni": lie_afni, "nrrd": lie_nrrd, "metaimage": lie_metaimage, "mrc": lie_mrc,
         "ome-zarr": lie_ome_zarr, "tiff": lie_tiff, "image-stack": lie_image_stack, "inv3": lie_inv3,
         "numpy": lie_numpy, "raw": None}


@pytest.mark.parametrize("fmt", list(FORMATS))
def test_a_header_declaring_more_than_memory_is_refused_from_the_header(tmp_path, fmt):
    assert fmt in LIARS, f"no header-lie writer for the format '{fmt}': add one to LIARS"
    n = side()
    if fmt == "raw":
        (tmp_path / "lie.raw").write_bytes(b"\0" * 64)
        path, kwargs = tmp_path / "lie.raw", {"raw_shape": (n, n, n), "raw_dtype": "int16", "spacing": (1, 1, 1)}
    else:
        path, kwargs = LIARS[fmt](tmp_path, n), {}
    tracemalloc.start()
    try:
        with pytest.raises(VolumeReadError) as err:
            read_volume(str(path), **kwargs)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert os.path.basename(str(path)) in str(err.value) or str(tmp_path) in str(err.value), str(err.value)
    assert peak < BOUND, f"{fmt}: {peak / 2**20:.0f} MiB allocated before the refusal"
