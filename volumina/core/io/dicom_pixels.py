"""A DICOM object's pixels and what they mean: decoded whatever their transfer syntax
(pydicom's pixel-data plugins with pylibjpeg, libjpeg and openjpeg), color (RGB, YBR_*,
PALETTE COLOR) reduced to one value per pixel with a note, the rescale of monochrome
images (never of color ones: DICOM's Modality LUT is for monochrome pixels), their unit,
and what a file holds when it holds no image ("an RT Plan")."""
from __future__ import annotations

import warnings

import numpy as np

from ..errors import VolumeReadError
from ..lazy import lazy_module
from .header_values import FLOAT32_SAFE, number
from .units import luma

pydicom = lazy_module("pydicom")

# objects that carry no image a volume can be made of, by Modality (their SOP class names them)
NON_IMAGE_MODALITIES = ("RTPLAN", "RTRECORD", "SR", "PR", "KO", "REG", "DOC", "ECG", "HD", "AU", "PLAN",
                        "FID", "RWV", "RESP")


def field_of(ds, keyword: str, default=None):
    """A header field's value, its raw text when pydicom cannot convert it (header_values
    then says what is wrong with it), ``default`` when the field is missing or empty."""
    try:
        value = ds.get(keyword, default)
    except Exception:            # pydicom converts on access and raises many types for bad text
        raw = ds.get_item(keyword)
        value = getattr(raw, "value", default)
        value = value.decode("latin-1", "replace").strip("\0 ") if isinstance(value, bytes) else value
    if value is None or (isinstance(value, str) and not value.strip()):
        return default
    return value


def where_of(ds) -> str:
    """The file a dataset came from, for messages."""
    return getattr(ds, "filename", None) or "the DICOM file"


def frame_count(ds) -> int:
    """NumberOfFrames, checked: a whole number of 1 or more (1 when absent)."""
    return int(number(field_of(ds, "NumberOfFrames", 1), "NumberOfFrames", where_of(ds), whole=True, positive=True))


def kind_of(ds) -> str:
    """What the object is, for people: its SOP class without 'Storage' ('RT Plan',
    'Basic Text SR'), else its Modality."""
    sop = ds.get("SOPClassUID")
    name = getattr(sop, "name", "") if sop is not None else ""
    if name and name != str(sop):
        return name.replace(" Storage", "").replace("Image", "image").strip()
    return str(ds.get("Modality", "") or "DICOM object that names no kind (no SOPClassUID or Modality)")


def holds_image(ds) -> bool:
    """Whether a header (read with or without its pixels) describes an image: its pixel
    module's size, and a modality that is no plan, report or waveform."""
    return "Rows" in ds and "Columns" in ds and str(ds.get("Modality", "")) not in NON_IMAGE_MODALITIES


def is_segmentation(ds) -> bool:
    """DICOM-SEG and RTSTRUCT: given with --labels, not as studies."""
    return str(ds.get("Modality", "")) in ("SEG", "RTSTRUCT")


def no_image(ds) -> str:
    """One line for a file that holds no image (an RT Plan, a structured report, a waveform)."""
    kind = kind_of(ds)
    article = "an" if kind[:1].upper() in "AEIOU" or kind.startswith(("RT", "SR", "X")) and kind[:1] != "D" else "a"
    return (f"'{where_of(ds)}' holds no image (it is {article} {kind}); give a DICOM image series, or the file of "
            "one of its images")


def is_color(ds) -> bool:
    """Color pixels: several samples (RGB, YBR_*) or a palette."""
    return int(ds.get("SamplesPerPixel", 1) or 1) > 1 or str(ds.get("PhotometricInterpretation", "")).startswith(
        "PALETTE")


def decoded_pixels(ds, notes: list, expected=None, keep_color: bool = False) -> np.ndarray:
    """The pixels of ``ds`` (frames first when several), decoded whatever their transfer
    syntax; color samples reduced to their luma (a note says so). A compressed file without
    a decoder here, a stream that fails to decode, ends early (check_code_streams) or decodes
    to another number of pixels than ``expected`` (the shape its header declares), is one
    line naming the file. The decoders' warnings never reach the terminal."""
    check_code_streams(ds)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            pix = ds.pixel_array
        except Exception as err:  # pydicom raises many types for bad or undecodable pixel data
            raise VolumeReadError(decode_failure(ds, err)) from err
    photometric = str(ds.get("PhotometricInterpretation", ""))
    if photometric.startswith("PALETTE"):
        try:
            pix = pydicom.pixels.apply_color_lut(pix, ds)
        except Exception as err:      # a damaged or missing palette
            raise VolumeReadError(f"'{where_of(ds)}' is PALETTE COLOR but its palette cannot be applied: "
                                  f"{' '.join(str(err).split())[:200]}") from err
    if is_color(ds) and pix.shape[-1] in (3, 4):
        if keep_color:
            note = (f"the images are color ({photometric or 'RGB'}): shown in their own colors, without the "
                    "rescale of monochrome images")
            pix = pix[..., :3]
        else:
            note = (f"the images are color ({photometric or 'RGB'}); each pixel is read as its luma "
                    "(0.2126 R + 0.7152 G + 0.0722 B of the RGB values), without the rescale of monochrome images")
            pix = luma(pix)
        if note not in notes:
            notes.append(note)
    count = pix.size // (3 if keep_color and is_color(ds) and pix.shape[-1] == 3 else 1)
    if expected is not None and count != int(np.prod(expected)):
        raise VolumeReadError(decode_failure(ds, RuntimeError(
            f"it decodes to {count} pixels where its header declares {int(np.prod(expected))}")))
    return pix


# JPEG (ITU T.81), JPEG-LS (T.87), JPEG 2000 and HTJ2K code streams all end with the marker
# FF D9 (EOI / EOC); the JPEG and JPEG-LS decoders return a truncated stream's pixels as far
# as they got, silently, so its end is checked here.
_EOI = b"\xff\xd9"
_JPEG_FAMILY = "1.2.840.10008.1.2.4."


def check_code_streams(ds) -> None:
    """Every frame of an encapsulated JPEG-family file ends with its end marker (allowing a
    few bytes of padding), or one line says the file is truncated or damaged."""
    ts = str(getattr(getattr(ds, "file_meta", None), "TransferSyntaxUID", "") or "")
    if not ts.startswith(_JPEG_FAMILY) or "PixelData" not in ds:
        return
    try:
        frames = pydicom.encaps.generate_frames(ds.PixelData, number_of_frames=frame_count(ds))
        for k, frame in enumerate(frames):
            if _EOI not in frame[-16:]:
                raise VolumeReadError(decode_failure(ds, RuntimeError(
                    f"frame {k + 1}'s code stream stops before its end marker")))
    except VolumeReadError:
        raise
    except Exception as err:     # the encapsulation itself is broken (items, offsets)
        raise VolumeReadError(decode_failure(ds, err)) from err


def decode_failure(ds, err: BaseException) -> str:
    """One line for pixels that cannot be decoded: the transfer syntax, and whether a decoder
    is missing (what to install) or the data is damaged."""
    where = where_of(ds)
    ts = getattr(getattr(ds, "file_meta", None), "TransferSyntaxUID", None)
    name = f"{ts.name} ({ts})" if ts is not None and ts.name != str(ts) else f"transfer syntax {ts or 'unknown'}"
    try:
        available = ts is not None and pydicom.pixels.get_decoder(ts).is_available
    except (NotImplementedError, ValueError):          # a transfer syntax pydicom has no decoder for at all
        available = False
    if ts is not None and ts.is_compressed and not available:
        return (f"'{where}' is compressed as {name} and no decoder for it is installed here; install the Volumina "
                "zip built for your platform (it carries the pylibjpeg decoders), or convert the series to "
                "uncompressed DICOM first (e.g. gdcmconv --raw or dcmdjpeg)")
    first = " ".join(str(err).split())[:240]
    return f"cannot decode the pixels of '{where}' ({name}): the pixel data is damaged or truncated ({first})"


def rescale_of(ds, where: str | None = None) -> tuple[float, float]:
    """(RescaleSlope, RescaleIntercept), checked finite (a slope of 0 would erase the image);
    an RT Dose's DoseGridScaling is its slope. Color images are never rescaled."""
    where = where or where_of(ds)
    if is_color(ds):
        return 1.0, 0.0
    if str(ds.get("Modality", "")) == "RTDOSE" and field_of(ds, "DoseGridScaling") is not None:
        return number(field_of(ds, "DoseGridScaling"), "DoseGridScaling", where, positive=True,
                      hi=FLOAT32_SAFE), 0.0
    return (number(field_of(ds, "RescaleSlope", 1), "RescaleSlope", where, nonzero=True, lo=-FLOAT32_SAFE,
                   hi=FLOAT32_SAFE),
            number(field_of(ds, "RescaleIntercept", 0), "RescaleIntercept", where, lo=-FLOAT32_SAFE, hi=FLOAT32_SAFE))


def unit_of(ds) -> str:
    """The values' unit: HU for monochrome CT, Gy for an RT Dose in grays, else RescaleType."""
    if is_color(ds):
        return ""
    modality = str(ds.get("Modality", ""))
    if modality == "CT":
        return "HU"
    if modality == "RTDOSE":
        return "Gy" if str(ds.get("DoseUnits", "")).upper() == "GY" else ""
    return str(ds.get("RescaleType", "") or "")


def narrow(data: np.ndarray, float_needed: bool) -> np.ndarray:
    """Keep integer-valued data compact (int16 when it fits) instead of float32."""
    if float_needed:
        return data.astype(np.float32, copy=False)
    lo, hi = float(data.min()), float(data.max())
    if -32768 <= lo and hi <= 32767:
        return data.astype(np.int16)
    return data.astype(np.float32, copy=False)
