"""Segmentation label maps (NIfTI, NRRD, 3D Slicer .seg.nrrd, NumPy...) attached to a study
as a label atlas (core/labels.py): any number of labels up to 65535, with the names and
colors of the table that came with it (core/io/label_tables.py)."""
from __future__ import annotations

import nrrd
import numpy as np

from ..errors import ParameterError, VolumeReadError
from ..labels import MAX_LABEL, LabelAtlas, LabelEntry
from ..volume import Volume
from .label_tables import seg_nrrd_table, table_for
from .read import read_volume

MAX_IMAGE_LIKE = 4096      # more distinct values than this in a float map: an image, not a segmentation


def attach_label_map(volume: Volume, path: str, names_path: str | None = None) -> list[str]:
    """Read the label map at ``path`` (integers, 0 = background) on the study's grid and set
    ``volume.atlas``; names and colors from ``names_path`` or the tables beside it (or, for a
    .seg.nrrd, its own header). Returns the table files read."""
    labels = read_volume(path)
    if labels.is_time_series and not path.lower().endswith(".seg.nrrd"):
        raise VolumeReadError(f"label map '{path}' has {labels.data.shape[0]} frames; give one 3D map")
    if labels.shape != volume.shape:
        raise VolumeReadError(
            f"label map '{path}' has shape {labels.shape[::-1]} (x, y, z) but the study has "
            f"{volume.shape[::-1]}; use the segmentation made on this study")
    if not np.allclose(labels.index_to_world(), volume.index_to_world(), atol=1e-3):
        raise VolumeReadError(f"label map '{path}' is placed differently from the study "
                              "(origin, spacing or orientation); it belongs to another scan")
    if path.lower().endswith(".seg.nrrd"):
        ids, table = _seg_nrrd(path, labels)
        files = [path]
    else:
        ids = _label_numbers(path, labels.data)
        table, files = table_for(path, names_path)
    try:
        volume.atlas = LabelAtlas(ids, table)
    except ParameterError as err:
        raise VolumeReadError(f"label map '{path}': {err}") from err
    return files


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
    segments = seg_nrrd_table(header)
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
