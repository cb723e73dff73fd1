"""Every format a user brings, each file written here from known truth by a writer
independent of Volumina's reader (said per test), read back with its shape, spacing,
origin, direction and the world position of a marker voxel exact to 1e-3 mm, its values
exact (lossless) or within the codec's bound (lossy); and real DICOM test files of each
transfer syntax pydicom ships."""
import os
import shutil
import struct
import subprocess
import sys

import nibabel as nib
import numpy as np
import pydicom
import pytest
import SimpleITK as sitk
import tifffile
import zarr
from helpers.compressed_dicom import write_series_gdcm, write_series_pydicom
from helpers.paths import ROOT
from PIL import Image
from pydicom.data import get_testdata_file

from volumina.core.errors import ParameterError, VolumeReadError
from volumina.core.io import read_volume
from volumina.core.io.dicom import decoded_pixels
from volumina.core.io.read import FORMATS, declared_shape, study_format
from volumina.core.io.stacks import natural_key
from volumina.core.volume import Volume, display_magnification, true_length

TOL_MM = 1e-3


def world(vol, z, y, x):
    return (vol.index_to_world() @ np.array([z, y, x, 1.0]))[:3]


def rotation(seed):
    """A proper rotation whose third column (z) is the cross product of the first two, as
    a slice stack's normal is: readers keep the slice order of such a stack."""
    q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    return q if np.linalg.det(q) > 0 else -q


MARK = (2, 7, 5)


def marker_study(shape=(6, 10, 12), dtype=np.int16, seed=0):
    """Noise with one marker voxel (at MARK, or the last slice of a thinner stack) of a
    value no other voxel has."""
    top = 200 if np.dtype(dtype).itemsize == 1 else 1000
    data = np.random.default_rng(seed).integers(0, top, shape).astype(dtype)
    data[min(MARK[0], shape[0] - 1), MARK[1], MARK[2]] = 250 if top == 200 else 3000
    return data


def assert_marker(vol, truth_world):
    z, y, x = np.argwhere(vol.data == vol.data.max())[0]
    assert np.allclose(world(vol, z, y, x), truth_world, atol=TOL_MM)


# ----------------------------------------------------------------------------- DICOM

def oblique_volume():
    data = marker_study((7, 12, 10))
    direction = rotation(3)
    direction = direction[:, [2, 1, 0]] * [1, 1, 1]     # columns (z, y, x): z = x cross y
    if np.linalg.det(np.column_stack([direction[:, 2], direction[:, 1], direction[:, 0]])) < 0:
        direction[:, 0] *= -1
    return Volume(data=data, spacing=(2.5, 0.7, 0.9), origin=np.array([12.0, -40.0, 7.5]), direction=direction)


@pytest.mark.parametrize("codec", ["jpeg-lossless-sv1", "jpeg2000-lossless"])
def test_gdcm_compressed_series_reads_exactly(tmp_path, codec):
    """Writer: SimpleITK's GDCM (its own JPEG lossless and OpenJPEG codecs)."""
    truth = oblique_volume()
    write_series_gdcm(str(tmp_path), truth, codec)
    ts = pydicom.dcmread(os.path.join(tmp_path, "slice000.dcm")).file_meta.TransferSyntaxUID
    assert ts.is_compressed and ts in (pydicom.uid.JPEGLosslessSV1, pydicom.uid.JPEG2000Lossless)
    vol = read_volume(str(tmp_path))
    assert vol.shape == truth.shape and np.array_equal(vol.data, truth.data)
    assert np.allclose(vol.index_to_world(), truth.index_to_world(), atol=TOL_MM)
    assert vol.modality == "CT" and vol.unit == "HU"
    assert_marker(vol, world(truth, 2, 7, 5))


def test_jpeg_ls_lossless_and_near_lossless_within_their_bound(tmp_path):
    """Writer: pyjpegls (CharLS) through pydicom; near-lossless errs by at most NEAR."""
    stack = np.random.default_rng(1).integers(0, 4000, (4, 20, 24)).astype(np.uint16)
    write_series_pydicom(str(tmp_path / "lossless"), stack, "jpeg-ls")
    assert np.array_equal(read_volume(str(tmp_path / "lossless")).data, stack)
    write_series_pydicom(str(tmp_path / "near"), stack, "jpeg-ls", near=3)
    err = np.abs(read_volume(str(tmp_path / "near")).data.astype(int) - stack)
    assert err.max() <= 3 and err.max() > 0            # lossy, within NEAR


def test_jpeg_lossless_process_14_with_another_predictor(tmp_path):
    """Writer: a process-14 encoder written from T.81 in the tests (predictor 7), no library
    writing that transfer syntax (1.2.840.10008.1.2.4.57)."""
    stack = np.random.default_rng(7).integers(0, 60000, (3, 20, 24)).astype(np.uint16)
    write_series_pydicom(str(tmp_path), stack, "jpeg-lossless-p14")
    assert pydicom.dcmread(str(tmp_path / "s000.dcm")).file_meta.TransferSyntaxUID == pydicom.uid.JPEGLossless
    assert np.array_equal(read_volume(str(tmp_path)).data, stack)


def test_jpeg_baseline_within_the_codecs_error(tmp_path):
    """Writer: Pillow (libjpeg-turbo) at quality 95, encapsulated by pydicom: a smooth image
    comes back within a few grey levels."""
    yy, xx = np.mgrid[0:32, 0:40]
    stack = np.stack([(120 + 100 * np.sin(xx / 5 + z) * np.cos(yy / 7)).astype(np.uint8) for z in range(3)])
    write_series_pydicom(str(tmp_path), stack, "jpeg-baseline")
    assert pydicom.dcmread(str(tmp_path / "s000.dcm")).file_meta.TransferSyntaxUID == pydicom.uid.JPEGBaseline8Bit
    vol = read_volume(str(tmp_path))
    err = np.abs(vol.data.astype(int) - stack)
    assert err.mean() < 1.0 and err.max() <= 6
    assert np.allclose(vol.spacing, (2.0, 0.5, 0.75))


@pytest.mark.parametrize("name", ["MR_small_jp2klossless.dcm", "MR_small_jpeg_ls_lossless.dcm", "MR_small_RLE.dcm"])
def test_real_lossless_files_equal_their_uncompressed_original(tmp_path, name):
    """pydicom's MR_small in other transfer syntaxes (each alone in a folder: pydicom's
    test files share one series UID)."""
    for folder, file in (("ref", "MR_small.dcm"), ("it", name)):
        (tmp_path / folder).mkdir()
        shutil.copy(get_testdata_file(file), tmp_path / folder / file)
    ref = read_volume(str(tmp_path / "ref"))
    vol = read_volume(str(tmp_path / "it"))
    assert np.array_equal(vol.data, ref.data)
    assert np.allclose(vol.index_to_world(), ref.index_to_world(), atol=TOL_MM)


@pytest.mark.parametrize("name", ["JPGExtended.dcm", "JPEG2000.dcm", "693_J2KI.dcm", "JPEGLSNearLossless_16.dcm"])
def test_real_lossy_files_decode_as_gdcm_decodes_them(name):
    """JPEG extended 12-bit, JPEG 2000 lossy, JPEG-LS near-lossless: pydicom's test files,
    against GDCM's own decoding (through SimpleITK, which applies the rescale): within one
    grey level (decoders round their inverse transforms differently)."""
    path = get_testdata_file(name)
    ds = pydicom.dcmread(path)
    assert ds.file_meta.TransferSyntaxUID.is_compressed
    pixels = decoded_pixels(ds, []).astype(np.float64)
    gdcm = sitk.GetArrayFromImage(sitk.ReadImage(path)).astype(np.float64).reshape(pixels.shape)
    slope, inter = float(ds.get("RescaleSlope", 1) or 1), float(ds.get("RescaleIntercept", 0) or 0)
    assert np.abs(pixels * slope + inter - gdcm).max() <= 1.0


def test_real_color_jpeg_is_read_as_luma_with_a_note():
    ds = pydicom.dcmread(get_testdata_file("SC_rgb_jpeg_dcmtk.dcm"))
    notes = []
    luma = decoded_pixels(ds, notes)
    rgb = ds.pixel_array.astype(np.float64)
    assert luma.shape == rgb.shape[:2]
    assert np.abs(luma - (rgb @ [0.2126, 0.7152, 0.0722])).max() <= 0.5
    assert notes and "luma" in notes[0]


def test_a_missing_decoder_is_one_line_naming_the_transfer_syntax(tmp_path):
    """In a Python whose pylibjpeg and pyjpegls cannot be imported (as in a Blender that took
    another platform's zip), a JPEG lossless series (which Pillow cannot decode) is refused
    in one line that names its transfer syntax and what to install."""
    write_series_gdcm(str(tmp_path), oblique_volume(), "jpeg-lossless-sv1")
    code = (
        "import sys, importlib.abc\n"
        "class Block(importlib.abc.MetaPathFinder):\n"
        "    def find_spec(self, name, path, target=None):\n"
        "        if name.split('.')[0] in ('libjpeg', 'openjpeg', 'pylibjpeg', 'jpeg_ls', 'pyjpegls'):\n"
        "            raise ImportError(name)\n"
        "sys.meta_path.insert(0, Block())\n"
        "from volumina.core.io.dicom import read_dicom\n"
        "from volumina.core.errors import VolumeReadError\n"
        "try:\n"
        f"    read_dicom({str(tmp_path)!r})\n"
        "except VolumeReadError as err:\n"
        "    print(err)\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=120)
    lines = done.stdout.strip().splitlines()
    assert len(lines) == 1, done.stdout + done.stderr
    assert "JPEG Lossless" in lines[0] and "1.2.840.10008.1.2.4.70" in lines[0]
    assert "no decoder" in lines[0] and "zip built for your platform" in lines[0]


# ----------------------------------------------------------------------------- image stacks

def test_a_tiff_folder_reads_in_natural_order_with_its_resolution(tmp_path):
    """Writer: Pillow's libtiff; slices named slice_2 ... slice_10 (natural order, not
    text order), pixel size from the resolution tags (in cm), slice distance assumed."""
    data = marker_study((9, 10, 12), np.uint16)
    for z in range(9):
        Image.fromarray(data[z]).save(tmp_path / f"slice_{z + 2}.tif", resolution_unit=3,
                                      x_resolution=200.0, y_resolution=200.0)     # 200 px/cm: 0.05 mm pixels
    assert sorted(os.listdir(tmp_path), key=natural_key)[:3] == ["slice_2.tif", "slice_3.tif", "slice_4.tif"]
    vol = read_volume(str(tmp_path))
    assert study_format(str(tmp_path)) == "image-stack"
    assert np.array_equal(vol.data, data)
    assert np.allclose(vol.spacing, (0.05, 0.05, 0.05), atol=1e-6)
    assert any("taken equal to the pixel width" in n for n in vol.meta["notes"])
    assert_marker(vol, (5 * 0.05, 7 * 0.05, 2 * 0.05))


@pytest.mark.parametrize("kind", ["png", "bmp", "jpg"])
def test_png_bmp_and_jpeg_folders(tmp_path, kind):
    """Writer: SimpleITK (ITK's PNG 16-bit, BMP and JPEG writers)."""
    data = marker_study((5, 10, 12), np.uint16 if kind == "png" else np.uint8)
    if kind != "png":
        yy, xx = np.mgrid[0:10, 0:12]
        data = np.stack([(100 + 60 * np.sin(xx / 3 + z) * np.cos(yy / 4)).astype(np.uint8) for z in range(5)])
    for z in range(5):
        sitk.WriteImage(sitk.GetImageFromArray(data[z]), str(tmp_path / f"img{z + 1:02d}.{kind}"))
    vol = read_volume(str(tmp_path))
    if kind == "jpg":
        assert np.abs(vol.data.astype(int) - data).mean() < 4
    else:
        assert np.array_equal(vol.data, data) and vol.data.dtype == data.dtype
    assert np.allclose(vol.spacing, 1.0, atol=1e-5)
    if kind == "bmp":       # ITK writes the pixel size into a BMP (pixels per metre): it is read
        assert any("from the images' resolution" in n for n in vol.meta["notes"])
    else:
        assert any("1 mm voxels are assumed" in n for n in vol.meta["notes"])
    # one slice chosen stands for its folder, as one DICOM file does for its series
    one = read_volume(str(tmp_path / f"img03.{kind}"))
    assert one.shape == vol.shape and "one slice of a stack" in one.meta["notes"][0]


def test_spacing_given_replaces_the_files_and_is_refused_where_a_file_has_geometry(tmp_path):
    data = marker_study((4, 10, 12), np.uint16)
    for z in range(4):
        Image.fromarray(data[z]).save(tmp_path / f"s{z}.png")
    vol = read_volume(str(tmp_path), spacing=(2.0, 0.3, 0.4))
    assert vol.spacing == (2.0, 0.3, 0.4)
    nii = tmp_path / "n.nii.gz"
    nib.save(nib.Nifti1Image(data.T, np.eye(4)), str(nii))
    with pytest.raises(ParameterError, match="--spacing is for image stacks"):
        read_volume(str(nii), spacing=(1.0, 1.0, 1.0))


def test_multipage_rgb_and_lzw_tiffs(tmp_path):
    """Writers: tifffile (multi-page, RGB pages) and Pillow's libtiff (LZW, which tifffile
    decodes only with imagecodecs: Pillow decodes it here)."""
    data = marker_study((6, 10, 12), np.uint16)
    tifffile.imwrite(tmp_path / "multi.tif", data)
    assert np.array_equal(read_volume(str(tmp_path / "multi.tif")).data, data)
    rgb = np.random.default_rng(2).integers(0, 255, (3, 8, 9, 3)).astype(np.uint8)
    tifffile.imwrite(tmp_path / "rgb.tif", rgb, photometric="rgb")
    vol = read_volume(str(tmp_path / "rgb.tif"))
    assert np.abs(vol.data - rgb @ [0.2126, 0.7152, 0.0722]).max() <= 0.5
    assert vol.true_color and any("own colors" in n for n in vol.meta["notes"])
    assert all(np.array_equal(vol.channels[k].data, rgb[..., k]) for k in range(3))
    frames = [Image.fromarray(d) for d in data]
    for compression, code in (("tiff_lzw", 5), ("packbits", 32773), ("tiff_adobe_deflate", 8)):
        path = tmp_path / f"{compression}.tif"
        frames[0].save(path, save_all=True, append_images=frames[1:], compression=compression)
        assert tifffile.TiffFile(path).pages[0].compression == code
        assert np.array_equal(read_volume(str(path)).data, data), compression


def test_a_tiff_compression_nothing_decodes_is_one_clear_line(tmp_path):
    data = marker_study((2, 10, 12), np.uint16)
    tifffile.imwrite(tmp_path / "z.tif", data, compression="lzma")     # tifffile reads LZMA itself
    assert np.array_equal(read_volume(str(tmp_path / "z.tif")).data, data)
    raw = bytearray((tmp_path / "z.tif").read_bytes())                  # now claim a codec nobody has
    with tifffile.TiffFile(tmp_path / "z.tif") as tif:
        offsets = [tif.pages[k].tags["Compression"].valueoffset for k in range(2)]
    for off in offsets:
        raw[off:off + 2] = struct.pack("<H", 50001)                      # WebP
    (tmp_path / "w.tif").write_bytes(bytes(raw))
    with pytest.raises(VolumeReadError, match="compressed as") as err:
        read_volume(str(tmp_path / "w.tif"))
    assert "\n" not in str(err.value)


def test_ome_tiff_physical_sizes_in_micrometres(tmp_path):
    """Writer: tifffile pages with an OME-XML description written here (not tifffile's OME
    writer): PhysicalSize in µm for x and y, nm for z."""
    data = marker_study((5, 10, 12), np.uint16)
    xml = ('<?xml version="1.0" encoding="UTF-8"?><OME xmlns="http://www.openmicroscopy.org/Schemas/OME/2016-06">'
           '<Image ID="Image:0"><Pixels ID="Pixels:0" DimensionOrder="XYZCT" Type="uint16" SizeX="12" SizeY="10" '
           'SizeZ="5" SizeC="1" SizeT="1" PhysicalSizeX="0.65" PhysicalSizeY="0.65" PhysicalSizeXUnit="µm" '
           'PhysicalSizeYUnit="µm" PhysicalSizeZ="2000" PhysicalSizeZUnit="nm"><Channel ID="Channel:0:0" '
           'SamplesPerPixel="1"/><TiffData IFD="0" PlaneCount="5"/></Pixels></Image></OME>')
    with tifffile.TiffWriter(tmp_path / "cells.ome.tif") as w:
        for z in range(5):
            w.write(data[z], description=xml.encode() if z == 0 else None, metadata=None, contiguous=False)
    vol = read_volume(str(tmp_path / "cells.ome.tif"))
    assert np.array_equal(vol.data, data)
    assert np.allclose(vol.spacing, (2e-3, 0.65e-3, 0.65e-3), rtol=1e-9)
    assert vol.name == "cells"
    assert_marker(vol, (5 * 0.65e-3, 7 * 0.65e-3, 2 * 2e-3))


def test_imagej_hyperstack_spacing_time_and_channels(tmp_path):
    """Writer: tifffile's ImageJ writer (TZCYX, 4 px per µm, 1.5 µm slices, 0.5 s frames)."""
    data = np.random.default_rng(4).integers(0, 4000, (3, 5, 2, 10, 12)).astype(np.uint16)
    tifffile.imwrite(tmp_path / "hyper.tif", data, imagej=True, resolution=(4.0, 4.0),
                     metadata={"spacing": 1.5, "unit": "micron", "axes": "TZCYX", "finterval": 0.5})
    vol = read_volume(str(tmp_path / "hyper.tif"))
    assert vol.data.shape == (3, 5, 10, 12) and np.array_equal(vol.data, data[:, :, 0])
    assert np.allclose(vol.spacing, (1.5e-3, 0.25e-3, 0.25e-3))
    assert np.allclose(vol.times, [0, 500, 1000])
    assert any("2 channels" in n for n in vol.meta["notes"]) and len(vol.channels) == 2
    assert np.array_equal(vol.channels[1].data, data[:, :, 1])


def test_slices_of_different_sizes_and_empty_folders_are_refused(tmp_path):
    Image.fromarray(np.zeros((10, 12), np.uint8)).save(tmp_path / "a1.png")
    Image.fromarray(np.zeros((10, 13), np.uint8)).save(tmp_path / "a2.png")
    with pytest.raises(VolumeReadError, match="slices of one size"):
        read_volume(str(tmp_path))
    empty = tmp_path / "notes"
    empty.mkdir()
    (empty / "README.txt").write_text("x")
    (empty / "scan.json").write_text("{}")
    with pytest.raises(VolumeReadError, match=r"it holds 1 \.(txt|json), 1 \.(txt|json) files"):
        read_volume(str(empty))
    masks = tmp_path / "segmentations"
    masks.mkdir()
    nib.save(nib.Nifti1Image(np.zeros((4, 4, 4), np.uint8), np.eye(4)), str(masks / "liver.nii.gz"))
    with pytest.raises(VolumeReadError, match="--labels"):
        read_volume(str(masks))


# ----------------------------------------------------------------------------- MetaImage, Analyze

def test_oblique_metaimage_in_one_file_and_with_compressed_raw(tmp_path):
    """Writer: SimpleITK (ITK's MetaImage writer), oblique, then compressed to .zraw."""
    data = marker_study()
    img = sitk.GetImageFromArray(data)
    rot = rotation(5)
    img.SetDirection(rot.ravel().tolist())
    img.SetSpacing((0.5, 0.7, 2.0))
    img.SetOrigin((10.0, -20.0, 5.0))
    sitk.WriteImage(img, str(tmp_path / "o.mha"))
    sitk.WriteImage(img, str(tmp_path / "o.mhd"), useCompression=True)
    assert (tmp_path / "o.zraw").exists()
    for name in ("o.mha", "o.mhd"):
        vol = read_volume(str(tmp_path / name))
        assert study_format(str(tmp_path / name)) == "metaimage"
        assert np.array_equal(vol.data, data) and np.allclose(vol.spacing, (2.0, 0.7, 0.5))
        assert_marker(vol, img.TransformIndexToPhysicalPoint((5, 7, 2)))
        assert declared_shape(str(tmp_path / name)) == data.shape


def test_metaimage_list_big_endian_and_orientation_letters(tmp_path):
    """Written here by hand: a LIST of two slice files, big-endian, no TransformMatrix but
    AnatomicalOrientation LPS (x from the left: -x; y from posterior: -y; z from superior)."""
    data = marker_study((2, 10, 12))
    for z in range(2):
        (tmp_path / f"s{z}.raw").write_bytes(data[z].astype(">i2").tobytes())
    (tmp_path / "l.mhd").write_text("ObjectType = Image\nNDims = 3\nDimSize = 12 10 2\nElementType = MET_SHORT\n"
                                    "ElementSpacing = 0.5 0.5 3\nOffset = 1 2 3\nAnatomicalOrientation = LPS\n"
                                    "BinaryDataByteOrderMSB = True\nElementDataFile = LIST\ns0.raw\ns1.raw\n")
    vol = read_volume(str(tmp_path / "l.mhd"))
    assert np.array_equal(vol.data, data)
    assert np.allclose(vol.direction, [[0, 0, -1], [0, -1, 0], [-1, 0, 0]])
    assert np.allclose(world(vol, 1, 2, 3), (1 - 3 * 0.5, 2 - 2 * 0.5, 3 - 3.0))
    (tmp_path / "short.mhd").write_text("ObjectType = Image\nNDims = 3\nDimSize = 12 10 2\nElementType = MET_SHORT\n"
                                        "ElementDataFile = s0.raw\n")
    with pytest.raises(VolumeReadError, match="truncated"):
        read_volume(str(tmp_path / "short.mhd"))


def test_analyze_reads_as_nibabel_places_it(tmp_path):
    """Writer: nibabel's AnalyzeImage (.hdr + .img); Analyze has no orientation, so the
    world position is nibabel's convention, said in a note."""
    data = marker_study().T.copy()          # i, j, k
    nib.save(nib.AnalyzeImage(data, np.diag([2.0, 3.0, 4.0, 1.0])), str(tmp_path / "a.hdr"))
    vol = read_volume(str(tmp_path / "a.img"))
    assert study_format(str(tmp_path / "a.hdr")) == "analyze" and vol.meta["source"] == "analyze"
    back = nib.load(str(tmp_path / "a.hdr"))
    ras = nib.affines.apply_affine(back.affine, (5, 7, 2))
    assert_marker(vol, np.diag([-1, -1, 1]) @ ras)
    assert any("Analyze" in n for n in vol.meta["notes"])


def test_nifti_spatial_units_are_taken_to_mm(tmp_path):
    img = nib.Nifti1Image(marker_study().T.copy(), np.diag([0.5, 0.5, 2.0, 1.0]))
    img.header.set_xyzt_units("micron")
    nib.save(img, str(tmp_path / "um.nii"))
    vol = read_volume(str(tmp_path / "um.nii"))
    assert np.allclose(vol.spacing, (2e-3, 0.5e-3, 0.5e-3))


# ----------------------------------------------------------------------------- MRC, OME-Zarr

def write_mrc_by_hand(path, data, voxel, origin=(0, 0, 0), axes=(1, 2, 3), start=(0, 0, 0)):
    """The MRC2014 header written here from the standard (independent of mrcfile):
    ``data`` stored as (sections, rows, columns) float32."""
    ns, nr, nc = data.shape
    h = bytearray(1024)
    struct.pack_into("<3i", h, 0, nc, nr, ns)
    struct.pack_into("<i", h, 12, 2)                              # mode 2: float32
    struct.pack_into("<3i", h, 16, *start)                        # NCSTART, NRSTART, NSSTART
    size = {axes[0]: nc, axes[1]: nr, axes[2]: ns}
    struct.pack_into("<3i", h, 28, size[1], size[2], size[3])     # MX, MY, MZ (sampling along x, y, z)
    struct.pack_into("<3f", h, 40, *(v * size[i + 1] for i, v in enumerate(voxel)))   # cell, Å
    struct.pack_into("<3f", h, 52, 90, 90, 90)
    struct.pack_into("<3i", h, 64, *axes)                         # MAPC, MAPR, MAPS
    struct.pack_into("<3f", h, 76, float(data.min()), float(data.max()), float(data.mean()))
    struct.pack_into("<i", h, 88, 1)                              # ISPG 1: a volume
    struct.pack_into("<3f", h, 196, *origin)
    h[208:212] = b"MAP "
    h[212:216] = bytes([0x44, 0x44, 0, 0])                        # little-endian machine stamp
    struct.pack_into("<i", h, 220, 0)
    with open(path, "wb") as f:
        f.write(bytes(h))
        f.write(np.ascontiguousarray(data, "<f4").tobytes())


def test_mrc_map_voxel_size_origin_and_axis_order(tmp_path):
    data = np.random.default_rng(6).normal(size=(6, 10, 12)).astype(np.float32)
    data[2, 7, 5] = 50.0
    write_mrc_by_hand(tmp_path / "emd.map", data, voxel=(1.06, 1.1, 1.2), origin=(10.0, 20.0, 30.0))
    vol = read_volume(str(tmp_path / "emd.map"))
    assert study_format(str(tmp_path / "emd.map")) == "mrc" and vol.modality == "EM"
    assert np.array_equal(vol.data, data)
    assert np.allclose(vol.spacing, (1.2e-7, 1.1e-7, 1.06e-7))
    assert_marker(vol, np.array([10.0 + 5 * 1.06, 20.0 + 7 * 1.1, 30.0 + 2 * 1.2]) * 1e-7)
    # the same map stored with sections along x (MAPC 3, MAPR 2, MAPS 1) and placed by its starts
    write_mrc_by_hand(tmp_path / "p.mrc", np.ascontiguousarray(data.transpose(2, 1, 0)), voxel=(1.06, 1.1, 1.2),
                      axes=(3, 2, 1), start=(4, 0, -2))      # columns (z) from 4, sections (x) from -2
    vol = read_volume(str(tmp_path / "p.mrc"))
    assert np.array_equal(vol.data, data)
    assert_marker(vol, np.array([(-2 + 5) * 1.06, 7 * 1.1, (4 + 2) * 1.2]) * 1e-7)


def test_a_nanometre_map_is_shown_enlarged_and_its_lengths_stay_true():
    vol = Volume(np.zeros((64, 64, 64), np.float32), spacing=(1.06e-7,) * 3)
    factor = display_magnification(vol)
    assert factor == 1e7 and 50 <= 64 * 1.06e-7 * factor < 500
    assert display_magnification(Volume(np.zeros((4, 4, 4)), spacing=(1.0, 1.0, 1.0))) == 1.0
    assert true_length(64 * 1.06e-7) == "6.78 nm" and true_length(0.05) == "50 µm" and true_length(30) == "30 mm"


def write_ome_zarr(path, levels, scale0, translation, unit="micrometer", version=2):
    """An OME-NGFF 0.4 multiscale image written here: each level a zarr array (zarr's
    writer), the metadata by hand."""
    root = zarr.open_group(str(path), mode="w", zarr_format=version)
    datasets = []
    for k, level in enumerate(levels):
        root.create_array(str(k), data=level, chunks=(4, 8, 8))
        f = 2 ** k
        datasets.append({"path": str(k), "coordinateTransformations": [
            {"type": "scale", "scale": [s * f for s in scale0]},
            {"type": "translation", "translation": list(translation)}]})
    ms = [{"version": "0.4", "name": "organoid", "datasets": datasets,
           "axes": [{"name": a, "type": "space", "unit": unit} for a in "zyx"]}]
    root.attrs["multiscales"] = ms
    return root


def test_ome_zarr_reads_the_level_that_fits_the_budget(tmp_path):
    full = marker_study((16, 32, 32), np.uint16)
    half = full[::2, ::2, ::2].copy()
    write_ome_zarr(tmp_path / "img.zarr", [full, half], (2.0, 0.5, 0.5), (100.0, 10.0, 20.0))
    vol = read_volume(str(tmp_path / "img.zarr"))                      # 16384 voxels: within the budget
    assert study_format(str(tmp_path / "img.zarr")) == "ome-zarr" and vol.name == "organoid"
    assert np.array_equal(vol.data, full) and np.allclose(vol.spacing, (2e-3, 0.5e-3, 0.5e-3))
    assert_marker(vol, np.array([20.0 + 5 * 0.5, 10.0 + 7 * 0.5, 100.0 + 2 * 2.0]) * 1e-3)
    small = read_volume(str(tmp_path / "img.zarr"), max_voxels=4096)     # level 1 fits, level 0 does not
    assert np.array_equal(small.data, half) and np.allclose(small.spacing, (4e-3, 1e-3, 1e-3))
    assert any("level '1' of 2" in n for n in small.meta["notes"])
    assert declared_shape(str(tmp_path / "img.zarr"), 4096) == half.shape


def test_ome_zarr_version_3_and_plain_arrays(tmp_path):
    data = marker_study((8, 16, 16), np.uint16)
    root = write_ome_zarr(tmp_path / "v3.zarr", [data], (1.0, 1.0, 1.0), (0, 0, 0), unit="millimeter", version=3)
    root.attrs["ome"] = {"version": "0.5", "multiscales": root.attrs["multiscales"]}
    del root.attrs["multiscales"]
    vol = read_volume(str(tmp_path / "v3.zarr"))
    assert np.array_equal(vol.data, data) and vol.spacing == (1.0, 1.0, 1.0)
    zarr.save_array(str(tmp_path / "plain.zarr"), data, zarr_format=2)
    plain = read_volume(str(tmp_path / "plain.zarr"))
    assert np.array_equal(plain.data, data) and any("no geometry" in n for n in plain.meta["notes"])


def test_the_formats_table_of_the_readme_is_the_vocabulary():
    """The README's formats table has one row per format Volumina reads, by its label."""
    with open(os.path.join(ROOT, "README.md"), encoding="utf-8") as f:
        readme = f.read()
    table = readme[readme.index("| Format |"):]
    rows = [line for line in table.splitlines() if line.startswith("|")][2:]
    labels = [r.split("|")[1].strip() for r in rows]
    assert labels[:len(FORMATS)] == [t.label for t in FORMATS.values()]


def test_an_mrc_image_whose_z_cell_is_0_keeps_its_x_and_y_voxel_sizes(tmp_path):
    data = np.random.default_rng(7).normal(size=(1, 9, 11)).astype(np.float32)
    write_mrc_by_hand(tmp_path / "img.mrc", data, voxel=(0.85, 0.67, 1.0))
    raw = bytearray((tmp_path / "img.mrc").read_bytes())
    struct.pack_into("<f", raw, 48, 0.0)                            # the z cell: 0
    (tmp_path / "img.mrc").write_bytes(bytes(raw))
    vol = read_volume(str(tmp_path / "img.mrc"))
    assert vol.shape == (1, 9, 11) and np.array_equal(vol.data, data)
    assert np.allclose(vol.spacing, (0.76e-7, 0.67e-7, 0.85e-7))
    assert any("along z" in n for n in vol.meta["notes"])
