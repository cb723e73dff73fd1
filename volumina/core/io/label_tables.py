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
- Class maps as JSON (``{"1": "spleen", "2": "kidney_right"}``, TotalSegmentator's and
  nnU-Net's ``dataset.json`` ``labels``: ``{"spleen": 1}``) or CSV (``id,name`` rows, a
  header row allowed, optional ``R,G,B`` columns 0-255).
- A NIfTI header extension holding a label table as XML (``<Label Key="1" Red="1" ...>
  name</Label>``: TotalSegmentator's multilabel output, Connectome Workbench's CaretExtension).

A line that fits none of these is an error naming the file and line, not a silent skip.
"""
from __future__ import annotations

import csv
import io
import json
import math
import os
import shlex
import xml.etree.ElementTree as ET

import numpy as np

from ..colour_science import colour
from ..errors import VolumeReadError
from ..labels import LabelEntry
from .header_values import number as field_number
from .limits import MAX_FRAMES

LUT_BYTES = 768
# what a label map's table may be called beside it, after its name (atlas.nii.gz), its name
# without .gz (atlas.nii) or its stem (atlas), the way the atlases' distributions name them
TABLE_ENDINGS = (".txt", ".lut", ".ctbl", ".label", ".labels", ".json", ".csv", ".tsv")
STEM_ENDINGS = ("_LUT.txt", "LUT.txt", ".labels.txt", "_labels.txt", "_labels.json", "_labels.csv", "_labels.tsv",
                "_labels.lut", "_lut.txt")


def srgb_to_linear(rgb) -> tuple:
    """Display sRGB (0-1) -> linear RGB, as colour-science decodes it."""
    return tuple(float(c) for c in colour.cctf_decoding(np.clip(np.asarray(rgb, float), 0, 1), "sRGB"))


def _number(token: str) -> float | None:
    try:
        value = float(token)
    except ValueError:
        return None
    return value if math.isfinite(value) else None


TABLE_LIMIT = 1 << 22          # bytes: a label table larger than this is refused, not cut


def read_label_table(path: str, notes: list | None = None) -> dict:
    """{number: LabelEntry} from a names/colors file in any format above; a name given to
    two numbers keeps both (the second with its number after it), said in ``notes``."""
    try:
        size = os.path.getsize(path)
        if size > TABLE_LIMIT:
            raise VolumeReadError(f"the label table '{path}' is {size / 2**20:.1f} MiB, more than Volumina reads "
                                  f"({TABLE_LIMIT >> 20} MiB); is it a label table?")
        with open(path, "rb") as f:
            raw = f.read(TABLE_LIMIT)
    except OSError as err:
        raise VolumeReadError(f"cannot read the label table '{path}': {err.strerror}") from err
    low = path.lower()
    if low.endswith(".json"):
        return _json_table(raw, path, notes)
    if low.endswith(".csv"):
        return _csv_table(raw, path, notes)
    if len(raw) == LUT_BYTES and b"\n" not in raw[:64].strip(b" \t0123456789.-"):
        rgb = np.frombuffer(raw, np.uint8).reshape(3, 256).T / 255.0
        return {i: LabelEntry(f"label {i}", srgb_to_linear(rgb[i])) for i in range(1, 256)}
    text = raw.decode("utf-8", "replace")
    rows = []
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
            if number == 1 or not rows:
                continue     # a header row ("index name ...")
            raise VolumeReadError(f"{os.path.basename(path)} line {number}: '{line}' does not start with a "
                                  "label number")
        index = int(index)
        values = [_number(t) for t in tokens[1:]]
        if len(tokens) >= 8 and all(v is not None for v in values[:6]):
            # ITK-SNAP: IDX R G B A VIS MSH "name"
            name, color = " ".join(tokens[7:]), values[:3]
        elif len(tokens) >= 5 and values[0] is None and all(v is not None for v in values[1:4]):
            # FreeSurfer / Slicer ctbl: index name R G B [A]
            name, color = tokens[1], values[1:4]
        elif len(tokens) >= 2 and values[0] is None:
            # mricron names: index name [code]
            name, color = tokens[1], None
        else:
            raise VolumeReadError(f"{os.path.basename(path)} line {number}: '{line}' is not 'number name', "
                                  "'number name R G B' or ITK-SNAP's 'number R G B A VIS MSH \"name\"'")
        rows.append((index, name, color))     # (0, the background "Unknown" or "Clear Label", is left out)
    if not [r for r in rows if r[0]]:
        raise VolumeReadError(f"'{path}' holds no label names; expected lines like '17 Left-Hippocampus'")
    return _checked_table(rows, path, notes)


def _checked_table(pairs, path: str, notes: list | None = None) -> dict:
    """{number: LabelEntry} from (number, name, color 0-255 or None) rows: numbers 1-65535
    (0, the background, is left out), each number once; a name given twice is kept for
    both, the second as 'name (N)', said in ``notes``."""
    table, names, doubled = {}, {}, []
    for number, name, color in pairs:
        if number == 0:
            continue
        if not 1 <= number <= 65535:
            raise VolumeReadError(f"{os.path.basename(path)}: label number {number} is outside 0 to 65535")
        name = str(name).strip()
        if number in table:
            raise VolumeReadError(f"{os.path.basename(path)}: label {number} is named twice ('{table[number].name}' "
                                  f"and '{name}')")
        if name in names:
            doubled.append(f"'{name}' ({names[name]} and {number})")
            name = f"{name} ({number})"
        names[name] = number
        table[number] = LabelEntry(name, None if color is None else srgb_to_linear(np.asarray(color, float) / 255.0))
    if not table:
        raise VolumeReadError(f"'{path}' holds no label names")
    if doubled and notes is not None:
        notes.append(f"{os.path.basename(path)} gives one name to two labels: {', '.join(doubled[:4])}"
                     f"{' ...' if len(doubled) > 4 else ''}; the second is named with its number")
    return table


def _whole(value, path: str) -> int:
    v = _number(str(value).strip())
    if v is None or v != int(v):
        raise VolumeReadError(f"{os.path.basename(path)}: '{value}' is not a label number")
    return int(v)


def _json_table(raw: bytes, path: str, notes=None) -> dict:
    try:
        doc = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, ValueError) as err:
        raise VolumeReadError(f"the label table '{path}' is not valid JSON: {err}") from err
    if isinstance(doc, dict) and isinstance(doc.get("labels"), dict):       # nnU-Net dataset.json
        doc = doc["labels"]
    if not isinstance(doc, dict) or not doc:
        raise VolumeReadError(f"the label table '{path}' is not a JSON object of numbers and names "
                              "({\"1\": \"spleen\"})")
    rows = []
    for key, value in doc.items():
        if isinstance(value, str):                 # {"1": "spleen"}
            rows.append((_whole(key, path), value, None))
        elif isinstance(value, int | float) and not isinstance(value, bool):   # {"spleen": 1}
            rows.append((_whole(value, path), key, None))
        else:
            raise VolumeReadError(f"{os.path.basename(path)}: '{key}': {json.dumps(value)[:40]} is neither a name "
                                  "nor a label number")
    return _checked_table(rows, path, notes)


def _csv_table(raw: bytes, path: str, notes=None) -> dict:
    text = raw.decode("utf-8-sig", "replace")
    rows = []
    for k, row in enumerate(csv.reader(io.StringIO(text)), 1):
        row = [c.strip() for c in row]
        if not row or not any(row) or row[0].startswith("#"):
            continue
        if _number(row[0]) is None:
            if rows or k > 1:
                raise VolumeReadError(f"{os.path.basename(path)} row {k}: '{','.join(row)}' does not start with a "
                                      "label number")
            continue                                # the header row (id,name)
        if len(row) < 2:
            raise VolumeReadError(f"{os.path.basename(path)} row {k}: a label number needs a name (id,name)")
        color = [_number(c) for c in row[2:5]] if len(row) >= 5 else None
        rows.append((_whole(row[0], path), row[1], color if color and all(c is not None for c in color) else None))
    return _checked_table(rows, path, notes)


def xml_label_table(text: str, where: str) -> dict:
    """{number: LabelEntry} from an XML label table (``<Label Key="1" Red="1" Green="0"
    Blue="0" Alpha="1">name</Label>``, colors 0-1), as TotalSegmentator and Connectome
    Workbench store one in a NIfTI header extension; {} when the XML holds no labels."""
    try:
        root = ET.fromstring(text)
    except ET.ParseError as err:
        raise VolumeReadError(f"{where}: its label table (XML) is not well-formed ({err})") from err
    rows = []
    for el in root.iter():
        if el.tag.rsplit("}", 1)[-1] != "Label" or "Key" not in el.attrib:
            continue
        rgb = [_number(el.attrib.get(c, "")) for c in ("Red", "Green", "Blue")]
        color = [c * 255.0 for c in rgb] if all(c is not None for c in rgb) else None
        rows.append((_whole(el.attrib["Key"], where), (el.text or "").strip() or f"label {el.attrib['Key']}",
                     color))
    return _checked_table(rows, where) if rows else {}


def nifti_extension_table(header, where: str) -> dict:
    """The label table a NIfTI header's extensions hold (XML; see xml_label_table), {} if none."""
    for ext in getattr(header, "extensions", []) or []:
        try:
            content = ext.get_content()
        except Exception:           # (nibabel decodes some codes itself; those are not tables)
            continue
        if isinstance(content, bytes | bytearray):
            if len(content) > TABLE_LIMIT:
                raise VolumeReadError(f"{where}: a header extension of {len(content) / 2**20:.1f} MiB is more than "
                                      "Volumina reads")
            text = bytes(content).decode("utf-8", "replace").strip("\x00 \n\t")
            if text.startswith("<") and "<Label" in text:
                return xml_label_table(text, where)
    return {}


def _stem(path: str) -> str:
    name = os.path.basename(path)
    for ext in (".seg.nrrd", ".nii.gz", ".nii", ".nrrd", ".nhdr", ".mha", ".npy", ".npz"):
        if name.endswith(ext):
            return name[: -len(ext)]
    return os.path.splitext(name)[0]


def tables_beside(path: str) -> list[str]:
    """Table files next to the label map ``path`` under any name its distribution uses:
    atlas.nii.gz.txt, atlas.nii.txt, atlas.nii.lut, atlas.txt, atlas.lut, atlas.ctbl...,
    atlas_labels.csv, atlas_LUT.txt (TABLE_ENDINGS after each of its names, STEM_ENDINGS
    after its stem), in that order."""
    full = os.path.abspath(path)
    folder, name, stem = os.path.dirname(full), os.path.basename(full), _stem(path)
    bases = list(dict.fromkeys([name, name[:-3] if name.lower().endswith(".gz") else name, stem]))
    candidates = [os.path.join(folder, b + e) for b in bases for e in TABLE_ENDINGS]
    candidates += [os.path.join(folder, stem + e) for e in STEM_ENDINGS]
    seen = []
    for cand in candidates:
        if os.path.isfile(cand) and cand not in seen and cand != full:
            if cand.lower().endswith(".json") and not _json_is_table(cand):
                continue        # a BIDS sidecar beside the map, not its table
            seen.append(cand)
    return seen


def _json_is_table(path: str) -> bool:
    try:
        if os.path.getsize(path) > TABLE_LIMIT:
            return True          # (read_label_table refuses it with its size)
        with open(path, encoding="utf-8") as f:
            doc = json.load(f)
    except (OSError, ValueError):
        return True              # (read_label_table says what is wrong with it)
    if isinstance(doc, dict) and isinstance(doc.get("labels"), dict):
        doc = doc["labels"]
    return isinstance(doc, dict) and bool(doc) and all(
        isinstance(v, str) and _number(k) is not None or isinstance(v, int) for k, v in doc.items())


def table_for(path: str, names_path: str | None = None, notes: list | None = None) -> tuple[dict, list[str]]:
    """The label table for the map at ``path``: ``names_path`` when given, else every table
    beside it (names and colors merged). Returns (table, the files read)."""
    files = [names_path] if names_path else tables_beside(path)
    table = {}
    for f in files:               # names from one file, colors from another (mricron's .txt and .lut)
        for n, e in read_label_table(f, notes).items():
            old = table.get(n)
            if old is None:
                table[n] = e
                continue
            name = e.name if old.name.startswith("label ") else old.name
            table[n] = LabelEntry(name, old.color if old.color is not None else e.color)
    return table, files


def seg_nrrd_table(header: dict, where: str = "the .seg.nrrd") -> dict:
    """{(layer, label value): LabelEntry} from a 3D Slicer .seg.nrrd header (``where``: its path)."""
    out = {}
    i = 0
    while f"Segment{i}_Name" in header or f"Segment{i}_LabelValue" in header:
        name = str(header.get(f"Segment{i}_Name", f"Segment_{i + 1}"))
        value = field_number(header.get(f"Segment{i}_LabelValue", i + 1), f"Segment{i}_LabelValue", where,
                             whole=True, lo=0, hi=65535)
        layer = field_number(header.get(f"Segment{i}_Layer", 0), f"Segment{i}_Layer", where, whole=True, lo=0,
                             hi=MAX_FRAMES)
        color = header.get(f"Segment{i}_Color")
        rgb = None
        if color is not None:
            parts = [_number(t) for t in str(color).split()]
            if len(parts) >= 3 and all(p is not None for p in parts[:3]):
                rgb = srgb_to_linear(parts[:3])
        out[(layer, value)] = LabelEntry(name, rgb)
        i += 1
    return out
