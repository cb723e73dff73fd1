"""Compressed DICOM written by writers independent of Volumina's decoders: SimpleITK's GDCM
(JPEG lossless SV1, JPEG 2000 lossless: GDCM's own IJG-derived and OpenJPEG codecs),
pyjpegls (CharLS: JPEG-LS lossless and near-lossless) through pydicom, and Pillow
(libjpeg-turbo: JPEG baseline 8-bit) encapsulated by pydicom."""
import copy
import io
import os

import numpy as np
import pydicom
import SimpleITK as sitk
from PIL import Image
from pydicom.data import get_testdata_file
from pydicom.encaps import encapsulate
from pydicom.uid import JPEGBaseline8Bit, JPEGLossless, JPEGLSLossless, JPEGLSNearLossless, generate_uid

from .lossless_jpeg import encode as lossless_jpeg

GDCM_COMPRESSORS = {"jpeg-lossless-sv1": "JPEG", "jpeg2000-lossless": "JPEG2000"}


def write_series_gdcm(folder, volume, compressor="jpeg-lossless-sv1"):
    """The Volume ``volume`` (int16 data, its geometry) as one GDCM-compressed file per slice;
    returns the files."""
    os.makedirs(folder, exist_ok=True)
    data = np.asarray(volume.data, np.int16)
    m = volume.index_to_world()
    series, study, frame = generate_uid(), generate_uid(), generate_uid()
    col, row = volume.direction[:, 1], volume.direction[:, 2]       # y (between rows) and x (between columns)
    files = []
    for z in range(data.shape[0]):
        img = sitk.GetImageFromArray(data[z])
        img.SetSpacing((float(volume.spacing[2]), float(volume.spacing[1])))
        pos = (m @ np.array([z, 0, 0, 1.0]))[:3]
        for tag, value in (("0008|0060", "CT"), ("0020|000e", series), ("0020|000d", study), ("0020|0052", frame),
                           ("0020|0013", str(z + 1)), ("0020|0032", "\\".join(f"{v:.6f}" for v in pos)),
                           ("0020|0037", "\\".join(f"{v:.8f}" for v in (*row, *col))),
                           ("0028|0030", f"{volume.spacing[1]:.6f}\\{volume.spacing[2]:.6f}"),
                           ("0028|1052", "0"), ("0028|1053", "1"), ("0028|1054", "HU"),
                           ("0018|0050", f"{volume.spacing[0]:.6f}"),
                           ("0008|103e", "GDCM compressed")):
            img.SetMetaData(tag, value)
        w = sitk.ImageFileWriter()
        w.SetImageIO("GDCMImageIO")
        w.KeepOriginalImageUIDOn()
        w.SetFileName(os.path.join(folder, f"slice{z:03d}.dcm"))
        w.UseCompressionOn()
        w.SetCompressor(GDCM_COMPRESSORS[compressor])
        w.Execute(img)
        files.append(w.GetFileName())
    return files


def write_series_compressed(volume, folder):
    """The test of an installed extension: a JPEG lossless SV1 series."""
    return write_series_gdcm(str(folder), volume, "jpeg-lossless-sv1")


def _template(rows, cols, bits, signed):
    ds = pydicom.dcmread(get_testdata_file("CT_small.dcm"))
    ds = copy.deepcopy(ds)
    ds.Rows, ds.Columns = rows, cols
    ds.BitsAllocated = 16 if bits > 8 else 8
    ds.BitsStored, ds.HighBit, ds.PixelRepresentation = bits, bits - 1, int(signed)
    ds.SamplesPerPixel, ds.PhotometricInterpretation = 1, "MONOCHROME2"
    ds.RescaleSlope, ds.RescaleIntercept = 1, 0
    ds.SeriesInstanceUID = generate_uid()
    ds.PixelSpacing = [0.5, 0.75]
    ds.ImageOrientationPatient = [1, 0, 0, 0, 1, 0]
    return ds


def write_series_pydicom(folder, stack, codec, near=0):
    """A stack (z, y, x; uint8 or uint16) as one file per slice 2 mm apart, compressed with
    ``codec``: 'jpeg-ls' (CharLS, ``near`` > 0 near-lossless), 'jpeg-baseline' (Pillow,
    8-bit, quality 95) or 'jpeg-lossless-p14' (process 14 with predictor 7: helpers/
    lossless_jpeg.py). Returns the truth: the stack itself."""
    os.makedirs(folder, exist_ok=True)
    bits = 8 if stack.dtype == np.uint8 else 16
    series = generate_uid()
    for z, arr in enumerate(stack):
        ds = _template(arr.shape[0], arr.shape[1], bits, False)
        ds.ImagePositionPatient = [-10.0, 5.0, 2.0 * z]
        ds.InstanceNumber = z + 1
        ds.SOPInstanceUID = generate_uid()
        ds.SeriesInstanceUID = series
        if codec == "jpeg-ls":
            ds.PixelData = arr.tobytes()
            ds.file_meta.TransferSyntaxUID = pydicom.uid.ExplicitVRLittleEndian
            ds.compress(JPEGLSNearLossless if near else JPEGLSLossless, arr, encoding_plugin="pyjpegls",
                        **({"jls_error": near} if near else {}))
        elif codec == "jpeg-lossless-p14":
            ds.PixelData = encapsulate([lossless_jpeg(arr, predictor=7, precision=bits)])
            ds.file_meta.TransferSyntaxUID = JPEGLossless
            ds["PixelData"].VR = "OB"
            ds["PixelData"].is_undefined_length = True
        elif codec == "jpeg-baseline":
            buf = io.BytesIO()
            Image.fromarray(arr).save(buf, format="JPEG", quality=95)
            ds.PixelData = encapsulate([buf.getvalue()])
            ds.file_meta.TransferSyntaxUID = JPEGBaseline8Bit
            ds["PixelData"].VR = "OB"
            ds["PixelData"].is_undefined_length = True
            ds.LossyImageCompression = "01"
        else:
            raise ValueError(codec)
        ds.save_as(os.path.join(folder, f"s{z:03d}.dcm"), enforce_file_format=True)
    return stack
