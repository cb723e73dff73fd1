"""Segmentation label maps (NIfTI, NRRD, NumPy...) attached to a study as masks."""
from __future__ import annotations

import numpy as np

from ..errors import VolumeReadError
from ..volume import Volume
from .read import read_volume

MAX_LABELS = 64


def attach_label_map(volume: Volume, path: str, names: dict | None = None) -> Volume:
    """Read a label map (integer values, 0 = background) on the study's grid and add one
    mask per label value to ``volume.labels`` ('label 1', ... or ``names[value]``)."""
    labels = read_volume(path)
    if labels.shape != volume.shape:
        raise VolumeReadError(
            f"label map '{path}' has shape {labels.shape[::-1]} (x, y, z) but the study has "
            f"{volume.shape[::-1]}; use the segmentation made on this study")
    if not np.allclose(labels.index_to_world(), volume.index_to_world(), atol=1e-3):
        raise VolumeReadError(f"label map '{path}' is placed differently from the study "
                              "(origin, spacing or orientation); it belongs to another scan")
    data = labels.frame(0)
    if data.dtype.kind == "f" and not np.array_equal(data, np.round(data)):
        raise VolumeReadError(f"label map '{path}' holds non-integer values; it is not a label map")
    values = [int(v) for v in np.unique(data) if v != 0]
    if len(values) > MAX_LABELS:
        raise VolumeReadError(f"label map '{path}' has {len(values)} labels (at most {MAX_LABELS}); "
                              "is it an image rather than a segmentation?")
    for v in values:
        volume.labels[(names or {}).get(v, f"label {v}")] = (data == v).astype(np.uint8)
    return volume
