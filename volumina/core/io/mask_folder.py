"""A folder of one binary mask per structure (TotalSegmentator's ``segmentations/``:
``liver.nii.gz``, ``spleen.nii.gz``, ...) made into one label map named from the files.

Structures are numbered 1, 2, ... in natural order of their file names (or by a class map
beside them, ``classes.json`` / ``.csv``, when the folder has one), masks that mark no voxel
(TotalSegmentator writes every class it knows) are left out, and a voxel two masks mark goes
to the smaller structure (a vessel inside an organ stays visible), said in a note. Masks are
read one at a time and kept as packed bits of their bounding box, so memory stays near one
mask and the map.
"""
from __future__ import annotations

import os

import numpy as np

from ..errors import VolumeReadError
from ..labels import MAX_LABEL, LabelEntry
from ..volume import Volume
from .label_tables import read_label_table
from .placement import resample_labels
from .stacks import natural_key

MASK_SUFFIXES = (".nii.gz", ".nii", ".nrrd", ".mha")
CLASS_MAPS = ("classes.json", "classes.csv", "labels.json", "labels.csv", "class_map.json")


def mask_files(folder: str) -> list[str]:
    """The mask files directly in ``folder``, in natural order."""
    try:
        names = os.listdir(folder)
    except OSError as err:
        raise VolumeReadError(f"cannot list the folder '{folder}': {err.strerror}") from err
    return [os.path.join(folder, n) for n in sorted(names, key=natural_key)
            if n.lower().endswith(MASK_SUFFIXES) and not n.startswith(".")
            and os.path.isfile(os.path.join(folder, n))]


def _stem(path: str) -> str:
    name = os.path.basename(path)
    for ext in MASK_SUFFIXES:
        if name.lower().endswith(ext):
            return name[:-len(ext)]
    return name


MAX_PARTS = 16         # labels one mask file may hold and be split into structures


def _mask_parts(path: str, read, notes: list):
    """(index-to-world matrix, [(structure name, bool mask)]) of one mask file: one
    structure, or, for a file holding labels 1..n (n <= MAX_PARTS), one per label, named
    'name 1', 'name 2'... with a note; its reading notes (NaN voxels) named with it."""
    mask = read(path)
    name = _stem(path)
    if mask.is_time_series:
        raise VolumeReadError(f"mask '{os.path.basename(path)}' has {mask.data.shape[0]} frames; a mask is 3D")
    for note in mask.meta.get("notes", []):
        if "NaN" in note:
            notes.append(f"mask '{os.path.basename(path)}': {note}")
    values = mask.data
    if values.dtype.kind == "f" and not np.all((values == 0) | (values == 1)):
        return mask.index_to_world(), [(name, values >= 0.5)]
    labels = [int(v) for v in np.unique(values) if v != 0]
    if len(labels) <= 1:
        return mask.index_to_world(), [(name, values != 0)]
    if len(labels) > MAX_PARTS:
        raise VolumeReadError(f"mask '{path}' holds {len(labels)} labels: a label map, not one structure's mask; "
                              "give it as the segmentation itself (--labels)")
    notes.append(f"mask '{os.path.basename(path)}' holds {len(labels)} labels ({', '.join(map(str, labels))}): "
                 f"read as {len(labels)} structures, '{name} {labels[0]}' to '{name} {labels[-1]}'")
    return mask.index_to_world(), [(f"{name} {v}", values == v) for v in labels]


def read_mask_folder(folder: str, volume: Volume, read) -> tuple[np.ndarray, dict, list[str]]:
    """(label numbers on the study's grid, {number: LabelEntry}, notes) from the masks in
    ``folder``; ``read(path) -> Volume`` reads one mask file (core/io/read.read_volume)."""
    files = mask_files(folder)
    if not files:
        raise VolumeReadError(f"'{folder}' holds no mask files ({', '.join(MASK_SUFFIXES)}); give a folder of "
                              "one mask per structure (TotalSegmentator's segmentations/)")
    if len(files) > MAX_LABEL:
        raise VolumeReadError(f"'{folder}' holds {len(files)} masks, more than {MAX_LABEL} labels")
    notes: list[str] = []
    numbers = {_stem(f): k for k, f in enumerate(files, 1)}
    class_map = next((os.path.join(folder, c) for c in CLASS_MAPS if os.path.isfile(os.path.join(folder, c))), None)
    if class_map:
        by_name = {e.name: n for n, e in read_label_table(class_map, notes).items()}
        missing = [s for s in numbers if s not in by_name]
        if missing:
            raise VolumeReadError(f"'{class_map}' does not number the mask(s) {', '.join(missing[:5])}; give every "
                                  "mask of the folder a number, or remove the class map")
        numbers = {s: by_name[s] for s in numbers}
    twins = {}
    for f in files:
        twins.setdefault(_stem(f), []).append(os.path.basename(f))
    for stem, names in twins.items():
        if len(names) > 1:
            notes.append(f"{len(names)} files are masks of '{stem}' ({', '.join(names)}): their voxels are merged "
                         "into that one structure")
    kept = []        # (voxel count, number, name, (z0, y0, x0), box shape, packed bits)
    empty, extra = 0, max(numbers.values(), default=0)
    for f in files:
        world, parts = _mask_parts(f, read, notes)
        for name, on in parts:
            ids, note = resample_labels(on.astype(np.uint16), world, volume, f"mask '{os.path.basename(f)}'")
            regrid = "the masks are on another grid than the study's: each study voxel takes the nearest mask voxel"
            if note and regrid not in notes:
                notes.append(regrid)
            on = ids != 0
            count = int(np.count_nonzero(on))
            if count == 0:
                empty += 1
                continue
            if name not in numbers:
                extra += 1
                numbers[name] = extra
            box = tuple(slice(int(a.min()), int(a.max()) + 1) for a in np.nonzero(on))
            crop = on[box]
            kept.append((count, numbers[name], name, tuple(b.start for b in box), crop.shape,
                         np.packbits(crop, axis=None)))
    if not kept:
        raise VolumeReadError(f"every mask in '{folder}' is empty; the segmentation marks nothing")
    out = np.zeros(volume.shape, np.uint16)
    claimed = np.zeros(volume.shape, bool)
    overlap = 0
    for _count, number, _name, start, shape, bits in sorted(kept, key=lambda k: -k[0]):   # largest first
        crop = np.unpackbits(bits, count=int(np.prod(shape))).reshape(shape).astype(bool)
        box = tuple(slice(s, s + n) for s, n in zip(start, shape))
        overlap += int(np.count_nonzero(claimed[box] & crop))
        out[box][crop] = number
        claimed[box] |= crop
    if empty:
        notes.append(f"{empty} of the {len(files)} masks mark no voxel and are left out")
    if overlap:
        notes.append(f"{overlap} voxels are marked by more than one mask; each goes to the smallest of its "
                     "structures")
    table = {number: LabelEntry(name) for _, number, name, *_ in kept}
    return out, table, notes
