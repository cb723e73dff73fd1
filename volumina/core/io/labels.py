"""Segmentations attached to a study as a label atlas (core/labels.py): any number of
structures up to 65535, with their names and colors, each placed on the study by its own
geometry.

What a segmentation may be (``SEGMENTATION_FORMATS``):
- a label map (NIfTI, NRRD, MetaImage, NumPy...: integers, 0 = background), on the study's
  grid or on another one (then each study voxel takes its nearest label), its names and
  colors from a table beside it or given (core/io/label_tables.py), or from its own NIfTI
  header extension (TotalSegmentator's multilabel output);
- a 3D Slicer ``.seg.nrrd`` (names and colors in its header);
- a DICOM-SEG (core/io/dicom_seg.py) or an RTSTRUCT (core/io/rtstruct.py);
- a folder of one mask per structure (TotalSegmentator's; core/io/mask_folder.py).
What placing it had to decide (overlaps, slices left out, another grid) goes to the study's
notes.
"""
from __future__ import annotations

import os

import numpy as np

from ..errors import ParameterError, VolumeReadError, missing_file
from ..labels import MAX_LABEL, LabelAtlas, LabelEntry
from ..lazy import lazy_module
from ..vocabulary import Term, Vocabulary
from ..volume import Volume
from .dicom import has_dicom_preamble
from .dicom_seg import is_dicom_seg, read_dicom_seg
from .label_tables import nifti_extension_table, seg_nrrd_table, table_for
from .mask_folder import read_mask_folder
from .placement import resample_labels
from .quiet import quiet_libraries
from .read import read_volume
from .rtstruct import is_rtstruct, read_rtstruct

nibabel = lazy_module("nibabel")
nrrd = lazy_module("nrrd")
pydicom = lazy_module("pydicom")

MAX_IMAGE_LIKE = 4096      # more distinct values than this in a float map: an image, not a segmentation

SEGMENTATION_FORMATS = Vocabulary("segmentation format", [
    Term("label-map", "Label map", "Integer labels in any study format (NIfTI, NRRD, MetaImage, NumPy...); names "
         "and colors from a table beside it, --label-names, or its NIfTI header extension"),
    Term("seg-nrrd", "3D Slicer segmentation", ".seg.nrrd with its segments' names, colors and layers"),
    Term("dicom-seg", "DICOM-SEG", "BINARY, FRACTIONAL or LABELMAP; names from SegmentLabel, colors from "
         "RecommendedDisplayCIELabValue"),
    Term("rtstruct", "RTSTRUCT", "RT Structure Set: closed planar contours filled slice by slice (even-odd), ROI "
         "names and colors"),
    Term("mask-folder", "Mask folder", "A folder of one mask per structure (TotalSegmentator's segmentations/), "
         "named by its files"),
])


def segmentation_format(path: str) -> str:
    """Which kind of segmentation ``path`` is (a name in SEGMENTATION_FORMATS)."""
    if os.path.isdir(path):
        return "mask-folder"
    low = path.lower()
    if low.endswith(".seg.nrrd"):
        return "seg-nrrd"
    if low.endswith((".dcm", ".ima")) or has_dicom_preamble(path):
        try:
            ds = pydicom.dcmread(path, stop_before_pixels=True, force=True)
        except (pydicom.errors.InvalidDicomError, OSError, EOFError, ValueError) as err:
            raise VolumeReadError(f"'{path}' is not a readable DICOM file: {err}") from err
        if is_dicom_seg(ds):
            return "dicom-seg"
        if is_rtstruct(ds):
            return "rtstruct"
        raise VolumeReadError(f"'{path}' is a DICOM {ds.get('Modality', '')} image, not a segmentation; give a "
                              "DICOM-SEG or RTSTRUCT file (or a label map)")
    return "label-map"


def attach_label_map(volume: Volume, path: str, names_path: str | None = None) -> list[str]:
    """Read the segmentation at ``path`` onto the study (see _attach_label_map), the
    readers' libraries quiet (core/io/quiet.py)."""
    with quiet_libraries():
        return _attach_label_map(volume, path, names_path)


def _attach_label_map(volume: Volume, path: str, names_path: str | None = None) -> list[str]:
    """Read the segmentation at ``path`` (any kind in SEGMENTATION_FORMATS) onto the study's
    grid and set ``volume.atlas``; names and colors from ``names_path``, else the
    segmentation's own, else the tables beside it. Returns the files its names came from
    (the tables read; the segmentation itself when it names its own); notes go to
    ``volume.meta['notes']``."""
    if not os.path.exists(path):
        raise missing_file(path, "the segmentation ")
    if volume.is_time_series:
        raise VolumeReadError("segmentations go with 3D studies; this study has frames (give one frame)")
    kind = segmentation_format(path)
    notes: list[str] = []
    files = [path]
    if kind == "dicom-seg":
        ids, table, notes = read_dicom_seg(path, volume)
    elif kind == "rtstruct":
        ids, table, notes = read_rtstruct(path, volume)
    elif kind == "mask-folder":
        ids, table, notes = read_mask_folder(path, volume, read_volume)
    elif kind == "seg-nrrd":
        labels = read_volume(path)
        ids, table = _seg_nrrd(path, labels)
        ids, note = resample_labels(ids, labels.index_to_world(), volume, f"the segmentation '{_name(path)}'")
        notes += [note] if note else []
    else:
        labels = read_volume(path)
        if labels.is_time_series:
            raise VolumeReadError(f"label map '{path}' has {labels.data.shape[0]} frames; give one 3D map")
        ids = _label_numbers(path, labels.data)
        ids, note = resample_labels(ids, labels.index_to_world(), volume, f"label map '{_name(path)}'")
        notes += [note] if note else []
        table = _nifti_table(path) if not names_path else {}
        if not table:
            table, files = table_for(path, names_path, notes)
    if names_path and kind != "label-map":
        named, _ = table_for(path, names_path, notes)
        table = {n: LabelEntry(named[n].name if n in named else e.name,
                               named[n].color if n in named and named[n].color is not None else e.color)
                 for n, e in table.items()}
        files.append(names_path)
    try:
        volume.atlas = LabelAtlas(ids, table)
    except ParameterError as err:
        raise VolumeReadError(f"segmentation '{path}': {err}") from err
    unnamed = [n for n, e in volume.atlas.table.items() if e.name == f"label {n}"]
    if unnamed and len(unnamed) == len(volume.atlas.table):
        notes.append(f"no names came with '{_name(path)}': its {len(unnamed)} labels are named by their numbers "
                     "(give --label-names with a table, a JSON or an id,name CSV)")
    volume.meta.setdefault("notes", []).extend(notes)
    return files


def _nifti_table(path: str) -> dict:
    if not path.lower().endswith((".nii", ".nii.gz")):
        return {}
    try:
        header = nibabel.load(path).header
    except (OSError, ValueError, nibabel.filebasedimages.ImageFileError):
        return {}      # (read_volume has read it already; a header nibabel now refuses holds no table)
    return nifti_extension_table(header, f"'{path}'")


def _name(path: str) -> str:
    return os.path.basename(os.path.normpath(path))


def _label_numbers(path: str, data: np.ndarray) -> np.ndarray:
    if data.dtype.kind == "f":
        if not np.all(np.isfinite(data)) or not np.array_equal(data, np.round(data)):
            raise VolumeReadError(f"label map '{path}' holds non-integer values; it is not a label map "
                                  "(is it an image?)")
    if data.dtype.kind not in "biuf":
        raise VolumeReadError(f"label map '{path}' holds {data.dtype} values, not label numbers")
    lo, hi = (float(data.min()), float(data.max())) if data.size else (0.0, 0.0)
    if lo < 0 or hi > MAX_LABEL:
        raise VolumeReadError(f"label map '{path}' has label numbers from {lo:g} to {hi:g}; label numbers "
                              f"go from 0 (background) to {MAX_LABEL}")
    if data.dtype.kind == "f" and len(np.unique(data[:: max(1, data.size // 1_000_000)])) > MAX_IMAGE_LIKE:
        raise VolumeReadError(f"label map '{path}' has more than {MAX_IMAGE_LIKE} distinct float values; "
                              "is it an image rather than a segmentation?")
    return data.astype(np.uint16)


def _seg_nrrd(path: str, labels: Volume):
    """A Slicer segmentation: one layer (3D) or several (4D, layers first); each segment's
    (layer, value) gets a number of its own, a later layer over an earlier one."""
    header = nrrd.read_header(path)
    segments = seg_nrrd_table(header, path)
    layers = labels.data if labels.is_time_series else labels.data[None]
    ids = np.zeros(labels.shape, np.uint16)
    table = {}
    numbers = {}
    for (layer, value), entry in sorted(segments.items()):
        single = len(layers) == 1 and all(k[0] == 0 for k in segments)
        n = value if single else len(numbers) + 1
        numbers[(layer, value)] = n
        table[n] = entry
        if layer >= len(layers):
            raise VolumeReadError(f"'{path}': segment '{entry.name}' is on layer {layer + 1} of {len(layers)}")
        ids[layers[layer] == value] = n
    if not segments:
        ids = _label_numbers(path, layers[0])
    return ids, {n: LabelEntry(e.name, e.color) for n, e in table.items()}
