"""The patient without the scanner's table: a CT's body is the largest connected part of
what is denser than air; the table, the head rest and the cushions are other parts, apart
from it across air. What lies outside the body (grown by a margin, so the skin's blurred
edge stays whole) becomes air, so every engine, look and preset shows the patient alone.

Connectivity is found on a coarse copy (blocks of about COARSE_MM, a block dense when any of
its voxels is), which is fast in NumPy and closes the skin's pores; labels spread to the
smallest neighbour with pointer jumping (a label is a voxel's index, so following it jumps
along chains) until nothing changes."""
from __future__ import annotations

import numpy as np

AIR_HU = -500.0          # denser than this is body or table (fat -100, foam cushions -900 .. -700)
COARSE_MM = 3.0          # the blocks connectivity is judged on
MARGIN_BLOCKS = 1        # the body grown by this many blocks before it cuts (the skin's blur)
MIN_DROPPED = 0.002      # a part this small a fraction of the study is noise, not a table: left as it is


def block_max(mask: np.ndarray, factor: tuple) -> np.ndarray:
    """``mask`` (bool) reduced by ``factor`` per axis: a block is True when any voxel is."""
    pads = [(0, (-n) % f) for n, f in zip(mask.shape, factor)]
    m = np.pad(mask, pads)
    s = m.shape
    return m.reshape(s[0] // factor[0], factor[0], s[1] // factor[1], factor[1], s[2] // factor[2],
                     factor[2]).any(axis=(1, 3, 5))


def components(mask: np.ndarray) -> np.ndarray:
    """(same shape) int64 labels of the 6-connected parts of ``mask`` (-1 outside it): each
    part labelled by the smallest flat index among its voxels."""
    n = mask.size
    label = np.where(mask.ravel(), np.arange(n), n).reshape(mask.shape)
    big = n
    while True:
        low = label.copy()
        for axis in range(3):
            for shift in (1, -1):
                rolled = np.roll(label, shift, axis=axis)
                edge = [slice(None)] * 3
                edge[axis] = 0 if shift == 1 else -1           # no wrapping round the study's edge
                rolled[tuple(edge)] = big
                np.minimum(low, rolled, out=low)
        low = np.where(mask, low, big)
        flat = low.ravel()
        inside = flat < big
        flat[inside] = flat[flat[inside]]                      # pointer jumping: a label's own label
        if np.array_equal(low, label):
            return np.where(mask, label, -1)
        label = low


def body_mask(values: np.ndarray, spacing, air: float = AIR_HU) -> tuple[np.ndarray | None, dict]:
    """(mask, facts) of a CT's body: its largest part denser than ``air`` (HU), on blocks of
    about COARSE_MM, grown by MARGIN_BLOCKS; None when there is nothing to drop (one part,
    or the others too small to be a table). facts: voxels dropped, parts dropped."""
    data = np.asarray(values)
    dense = data > air
    factor = tuple(max(1, int(round(COARSE_MM / float(s)))) for s in spacing)
    coarse = block_max(dense, factor)
    labels = components(coarse)
    ids, counts = np.unique(labels[labels >= 0], return_counts=True)
    if len(ids) < 2:
        return None, {"dropped_voxels": 0, "parts": 0}
    keep = labels == ids[np.argmax(counts)]
    others = int(counts.sum() - counts.max())
    if others < MIN_DROPPED * coarse.size:
        return None, {"dropped_voxels": 0, "parts": 0}
    for _ in range(MARGIN_BLOCKS):
        grown = keep.copy()
        for axis in range(3):
            grown |= np.roll(keep, 1, axis=axis) | np.roll(keep, -1, axis=axis)
        keep = grown
    full = keep
    for axis, f in enumerate(factor):
        full = np.repeat(full, f, axis=axis)
    full = full[:data.shape[0], :data.shape[1], :data.shape[2]]
    dropped = int(np.count_nonzero(dense & ~full))
    return full, {"dropped_voxels": dropped, "parts": int(len(ids) - 1)}


def is_ct(volume) -> bool:
    """Whether a study's values are CT numbers (its modality, or Hounsfield units)."""
    return str(volume.modality).upper() == "CT" or str(volume.unit).upper() == "HU"


def without_table(volume):
    """``volume`` with what lies outside its body (body_mask, of its first frame for every
    frame) set to its air (its lowest value), and a note saying so; the volume itself when
    it is not a CT or has nothing apart from its body."""
    if not is_ct(volume):
        return volume
    first = volume.frame(0)
    mask, facts = body_mask(first, volume.spacing)
    if mask is None:
        return volume
    data = np.array(volume.data, copy=True)
    air = data.min()
    if data.ndim == 4:
        data[:, ~mask] = air
    else:
        data[~mask] = air
    volume.data = data
    volume.meta.setdefault("notes", []).append(
        f"the scanner's table and head rest are left out: {facts['parts']} part(s) apart from the body "
        f"({facts['dropped_voxels']:,} voxels denser than air) are air now; keep them with --keep-table "
        "(Keep table on import)")
    volume.meta["table_removed"] = facts
    return volume
