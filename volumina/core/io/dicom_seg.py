"""DICOM Segmentation objects (SEG: BINARY, FRACTIONAL and LABELMAP) put on the study they
were made on, with their segments' names and colors.

Each frame is placed by its own geometry (its PlanePositionSequence, the orientation and
pixel spacing of its functional groups) wherever it falls in the study's grid
(placement.PlaneWriter), so a segmentation of a subset of slices, several segments per
position, or frames in any order all land where they belong. BINARY frames hold one
segment each (SegmentIdentificationSequence); FRACTIONAL frames count a pixel as in when
its value is at least half MaximumFractionalValue; LABELMAP frames hold segment numbers.
Names come from SegmentLabel, colors from RecommendedDisplayCIELabValue (DICOM-scaled
CIELAB, D65, decoded with colour-science to linear RGB).
"""
from __future__ import annotations

import numpy as np

from ..colour_science import colour
from ..errors import VolumeReadError
from ..labels import LabelEntry
from ..lazy import lazy_module
from ..volume import Volume
from .dicom_frames import unit_axes
from .dicom_pixels import decode_failure, field_of, frame_count
from .header_values import number as header_number
from .header_values import numbers as header_numbers
from .placement import PlaneWriter

pydicom = lazy_module("pydicom")

MAX_PIXEL_MM = 1000.0        # a segmentation pixel wider than a metre is a damaged header

SEG_SOP_CLASSES = ("1.2.840.10008.5.1.4.1.1.66.4", "1.2.840.10008.5.1.4.1.1.66.7")   # SEG, Label Map SEG


def is_dicom_seg(ds) -> bool:
    """Whether a dataset (header enough) is a DICOM Segmentation."""
    return str(ds.get("SOPClassUID", "")) in SEG_SOP_CLASSES or str(ds.get("Modality", "")) == "SEG"


def dicom_lab_to_linear_rgb(lab16) -> tuple:
    """RecommendedDisplayCIELabValue (three 0-65535 numbers: L* 0-100, a* and b* -128 to 127)
    as linear RGB 0-1 (sRGB primaries, D65), as DCMTK and highdicom scale it."""
    v = np.asarray([float(x) for x in lab16], float)
    lab = np.array([v[0] * 100.0 / 65535.0, v[1] * 255.0 / 65535.0 - 128.0, v[2] * 255.0 / 65535.0 - 128.0])
    d65 = colour.CCS_ILLUMINANTS["CIE 1931 2 Degree Standard Observer"]["D65"]
    xyz = colour.Lab_to_XYZ(lab, d65)
    rgb = colour.XYZ_to_RGB(xyz, "sRGB", illuminant=d65, apply_cctf_encoding=False)
    return tuple(float(c) for c in np.clip(rgb, 0.0, 1.0))


def _item(frame, shared, seq):
    for group in (frame, shared):
        items = group.get(seq) if group is not None else None
        if items:
            return items[0]
    return None


def read_dicom_seg(path: str, volume: Volume) -> tuple[np.ndarray, dict, list[str]]:
    """(label numbers on the study's grid, {number: LabelEntry}, notes) of the SEG at ``path``:
    each segment's number is its SegmentNumber."""
    try:
        ds = pydicom.dcmread(path, force=True)
    except (pydicom.errors.InvalidDicomError, OSError, EOFError, ValueError) as err:
        raise VolumeReadError(f"'{path}' is not a readable DICOM file: {err}") from err
    kind = str(ds.get("SegmentationType", "BINARY")).upper()
    if kind not in ("BINARY", "FRACTIONAL", "LABELMAP"):
        raise VolumeReadError(f"'{path}': SegmentationType {kind} is not BINARY, FRACTIONAL or LABELMAP")
    table = {}
    for seg in ds.get("SegmentSequence", []):
        number = int(header_number(field_of(seg, "SegmentNumber"), "SegmentNumber (of a SegmentSequence item)",
                                   path, whole=True, lo=0, hi=65535))         # (a LABELMAP's 0: background)
        name = str(seg.get("SegmentLabel", "") or seg.get("SegmentDescription", "") or f"segment {number}")
        color = seg.get("RecommendedDisplayCIELabValue")
        table[number] = LabelEntry(name, dicom_lab_to_linear_rgb(color) if color is not None and len(color) == 3
                                   else None)
    if not table and kind != "LABELMAP":
        raise VolumeReadError(f"'{path}' is a DICOM-SEG without segments (no SegmentSequence)")
    n = frame_count(ds)
    try:
        pix = ds.pixel_array
    except Exception as err:  # pydicom raises many types for bad or undecodable pixel data
        raise VolumeReadError(decode_failure(ds, err)) from err
    pix = pix.reshape(n, int(ds.Rows), int(ds.Columns))
    shared = ds.get("SharedFunctionalGroupsSequence", [None])[0]
    frames = ds.get("PerFrameFunctionalGroupsSequence")
    if frames is None or len(frames) != n:
        raise VolumeReadError(f"'{path}': a segmentation needs the position of each of its {n} frames "
                              "(PerFrameFunctionalGroupsSequence)")
    threshold = 0.5 * float(ds.get("MaximumFractionalValue", 255) or 255) if kind == "FRACTIONAL" else 0.5
    writer = PlaneWriter(volume)
    for k, frame in enumerate(frames):
        pos = _item(frame, shared, "PlanePositionSequence")
        ori = _item(frame, shared, "PlaneOrientationSequence")
        meas = _item(frame, shared, "PixelMeasuresSequence")
        if pos is None or ori is None or meas is None or "PixelSpacing" not in meas:
            raise VolumeReadError(f"'{path}': frame {k + 1} has no plane position, orientation or pixel spacing")
        row, col = unit_axes(ori.ImageOrientationPatient, path)
        try:
            position = np.array([float(v) for v in pos.ImagePositionPatient], float)
        except (TypeError, ValueError) as err:
            raise VolumeReadError(f"'{path}': frame {k + 1}'s ImagePositionPatient is not three numbers") from err
        if position.shape != (3,) or not np.all(np.isfinite(position)):
            raise VolumeReadError(f"'{path}': frame {k + 1}'s ImagePositionPatient is not three finite numbers")
        spacing = tuple(float(v) for v in header_numbers(field_of(meas, "PixelSpacing"), f"frame {k + 1}'s "
                                                          "PixelSpacing", path, 2, positive=True, hi=MAX_PIXEL_MM))
        plane = pix[k]
        if kind == "LABELMAP":
            writer.write(plane > 0, plane.astype(np.uint16), position, row, col, spacing)
            continue
        ident = _item(frame, shared, "SegmentIdentificationSequence")   # (highdicom shares it for one segment)
        if ident is None:
            raise VolumeReadError(f"'{path}': frame {k + 1} does not say its segment (SegmentIdentificationSequence)")
        segment = int(header_number(field_of(ident, "ReferencedSegmentNumber"), f"frame {k + 1}'s "
                                    "ReferencedSegmentNumber", path, whole=True, lo=1, hi=65535))
        writer.write(plane >= threshold, segment, position, row, col, spacing)
    notes = writer.notes(f"the segmentation '{_name(path)}'")
    present = set(int(v) for v in np.unique(writer.ids) if v)
    undescribed = sorted(n for n in present if n not in table)
    if undescribed and kind != "LABELMAP":
        notes.append(f"frames of '{_name(path)}' point at segment(s) {', '.join(map(str, undescribed))}, which its "
                     "SegmentSequence does not describe: read as " + ", ".join(f"'segment {n}'" for n in undescribed))
    if undescribed:
        table = {**table, **{n: LabelEntry(f"segment {n}") for n in undescribed}}
    if kind == "LABELMAP":
        table = {n: table.get(n, LabelEntry(f"segment {n}")) for n in present}
    empty = [table[n].name for n in table if n not in present]
    if empty:
        notes.append(f"segment(s) {', '.join(empty)} cover no voxel of the study")
    referenced = [str(s.get("SeriesInstanceUID", "")) for s in ds.get("ReferencedSeriesSequence", [])]
    if referenced and volume.meta.get("series_uid") and volume.meta["series_uid"] not in referenced:
        notes.append("the segmentation was made on another series than the study's; it is placed by its positions")
    return writer.ids, {n: e for n, e in table.items() if n in present}, notes


def _name(path: str) -> str:
    return path.replace("\\", "/").rsplit("/", 1)[-1]
