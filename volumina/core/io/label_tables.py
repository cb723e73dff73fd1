"""Names and colors of an atlas's labels, from the files atlases come with.

Formats read (colors in files are display sRGB; they are decoded to linear RGB here):

- mricron / MRIcroGL names, ``atlas.nii.txt`` or ``atlas.txt``: one label per line,
  ``index name [code]`` (AAL: ``37 Hippocampus_L 4101``).
- mricron ``.lut``: 768 bytes, the red, green and blue of indices 0-255 (colors only).
- FreeSurfer ``*LUT.txt`` and 3D Slicer ``.ctbl``: ``index name R G B [A]``, 0-255,
  ``#`` comments (FreeSurferColorLUT.txt: ``17 Left-Hippocampus 220 216 20 0``).
- ITK-SNAP label descriptions: ``IDX R G B A VIS MSH "name"`` (alpha 0-1, quoted name).
- 3D Slicer ``.seg.nrrd``: the header's ``SegmentN_Name``, ``SegmentN_Color`` (0-1) and
  ``SegmentN_LabelValue`` (read with the map itself by core/io/labels.py).

A line that fits none of these is an error naming the file and line, not a silent skip.
"""
from __future__ import annotations

import math
import os
import shlex

import numpy as np

from ..colour_science import colour
from ..errors import VolumeReadError
from ..labels import LabelEntry

LUT_BYTES = 768
SIDE_BY_SIDE = (".nii.txt", ".txt", ".lut", ".ctbl", "_LUT.txt", "LUT.txt", ".label", ".labels.txt")


def srgb_to_linear(rgb) -> tuple:
    """Display sRGB (0-1) -> linear RGB, as colour-science decodes it."""
    return tuple(float(c) for c in colour.cctf_decoding(np.clip(np.asarray(rgb, float), 0, 1), "sRGB"))


def _number(token: str) -> float | None:
    try:
        value = float(token)
    except ValueError:
        return None
    return value if math.isfinite(value) else None


def read_label_table(path: str) -> dict:
    """{number: LabelEntry} from a names/colors file in any format above."""
    try:
        with open(path, "rb") as f:
            raw = f.read(1 << 22)
    except OSError as err:
        raise VolumeReadError(f"cannot read the label table '{path}': {err.strerror}") from err
    if len(raw) == LUT_BYTES and b"\n" not in raw[:64].strip(b" \t0123456789.-"):
        rgb = np.frombuffer(raw, np.uint8).reshape(3, 256).T / 255.0
        return {i: LabelEntry(f"label {i}", srgb_to_linear(rgb[i])) for i in range(1, 256)}
    text = raw.decode("utf-8", "replace")
    table = {}
    for number, line in enumerate(text.splitlines(), 1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        try:
            tokens = shlex.split(line, comments=True)
        except ValueError as err:
            raise VolumeReadError(f"{os.path.basename(path)} line {number}: {err}") from err
        if not tokens:
            continue
        index = _number(tokens[0])
        if index is None or index != int(index) or index < 0:
            if number == 1 or not table:
                continue     # a header row ("index name ...")
            raise VolumeReadError(f"{os.path.basename(path)} line {number}: '{line}' does not start with a "
                                  "label number")
        index = int(index)
        values = [_number(t) for t in tokens[1:]]
        if len(tokens) >= 8 and all(v is not None for v in values[:6]):
            # ITK-SNAP: IDX R G B A VIS MSH "name"
            name, color = " ".join(tokens[7:]), np.array(values[:3]) / 255.0
        elif len(tokens) >= 5 and values[0] is None and all(v is not None for v in values[1:4]):
            # FreeSurfer / Slicer ctbl: index name R G B [A]
            name, color = tokens[1], np.array(values[1:4]) / 255.0
        elif len(tokens) >= 2 and values[0] is None:
            # mricron names: index name [code]
            name, color = tokens[1], None
        else:
            raise VolumeReadError(f"{os.path.basename(path)} line {number}: '{line}' is not 'number name', "
                                  "'number name R G B' or ITK-SNAP's 'number R G B A VIS MSH \"name\"'")
        if index == 0:
            continue          # the background ("Unknown", "Clear Label")
        table[index] = LabelEntry(name, None if color is None else srgb_to_linear(color))
    if not table:
        raise VolumeReadError(f"'{path}' holds no label names; expected lines like '17 Left-Hippocampus'")
    return table


def _stem(path: str) -> str:
    name = os.path.basename(path)
    for ext in (".seg.nrrd", ".nii.gz", ".nii", ".nrrd", ".nhdr", ".mha", ".npy", ".npz"):
        if name.endswith(ext):
            return name[: -len(ext)]
    return os.path.splitext(name)[0]


def tables_beside(path: str) -> list[str]:
    """Table files next to the label map ``path`` with its name: atlas.nii.txt, atlas.txt,
    atlas.lut, atlas.ctbl, atlas_LUT.txt..., in that order."""
    folder, stem = os.path.dirname(os.path.abspath(path)), _stem(path)
    seen = []
    for cand in [os.path.abspath(path) + ".txt"] + [os.path.join(folder, stem + s) for s in SIDE_BY_SIDE]:
        if os.path.isfile(cand) and cand not in seen and cand != os.path.abspath(path):
            seen.append(cand)
    return seen


def table_for(path: str, names_path: str | None = None) -> tuple[dict, list[str]]:
    """The label table for the map at ``path``: ``names_path`` when given, else every table
    beside it (names and colors merged). Returns (table, the files read)."""
    files = [names_path] if names_path else tables_beside(path)
    table = {}
    for f in files:               # names from one file, colors from another (mricron's .txt and .lut)
        for n, e in read_label_table(f).items():
            old = table.get(n)
            if old is None:
                table[n] = e
                continue
            name = e.name if old.name.startswith("label ") else old.name
            table[n] = LabelEntry(name, old.color if old.color is not None else e.color)
    return table, files


def seg_nrrd_table(header: dict) -> dict:
    """{(layer, label value): LabelEntry} from a 3D Slicer .seg.nrrd header."""
    out = {}
    i = 0
    while f"Segment{i}_Name" in header or f"Segment{i}_LabelValue" in header:
        name = str(header.get(f"Segment{i}_Name", f"Segment_{i + 1}"))
        value = int(float(header.get(f"Segment{i}_LabelValue", i + 1)))
        layer = int(float(header.get(f"Segment{i}_Layer", 0)))
        color = header.get(f"Segment{i}_Color")
        rgb = None
        if color is not None:
            parts = [_number(t) for t in str(color).split()]
            if len(parts) >= 3 and all(p is not None for p in parts[:3]):
                rgb = srgb_to_linear(parts[:3])
        out[(layer, value)] = LabelEntry(name, rgb)
        i += 1
    return out
