"""Label atlases: a segmentation as one map of label numbers (0 = background, up to 65535)
with a table of names and colors, and the structures' masks on demand.

Each structure has an index: its place (from 1) among the atlas's numbers in order. A
renderer that interpolates its grids (Cycles, EEVEE) cannot read indices from one grid:
halfway between structures 3 and 50 it would read 26.5, a third structure. So the map is
stored as bit planes (grid ``label_bit_k`` holds bit k of every voxel's index): wherever
the eight voxels around a sample hold at most two structures, every bit that differs
between them is interpolated with the same weight, so thresholding each plane at 0.5 gives
one of the two indices exactly (the nearer one). Only where three or more structures meet
within one voxel can a mixed index appear. n structures need bit_length(n) planes: 7 for
AAL's 116, TotalSegmentator's 117 or FreeSurfer's aseg, whatever their numbers (aparc+aseg
numbers reach 2035). The index also makes the "labels" field: a value per voxel that a
1D transfer function colors structure by structure (:func:`labels_function`).

Fields name a structure as ``label:<name>`` (``label:Hippocampus_L``), ``label:<number>``
or ``label:label <number>``.
"""
from __future__ import annotations

import colorsys
from dataclasses import dataclass, field

import numpy as np

from .errors import ParameterError
from .transfer import TransferFunction1D

MAX_LABEL = 65535


@dataclass(frozen=True)
class LabelEntry:
    """One structure: its name and display color (linear RGB 0-1), None when the table has none."""
    name: str
    color: tuple | None = None


def default_color(number: int) -> tuple:
    """A distinct color for a label without one (golden-angle hues, linear RGB)."""
    h = (number * 0.618033988749895) % 1.0
    r, g, b = colorsys.hsv_to_rgb(h, 0.65, 0.9)
    return tuple(float(c) ** 2.2 for c in (r, g, b))


@dataclass
class LabelAtlas:
    """``ids``: (z, y, x) uint16 label numbers; ``table``: {number: LabelEntry} for every
    number in the map (names from the atlas's table, else 'label N')."""
    ids: np.ndarray
    table: dict = field(default_factory=dict)

    def __post_init__(self):
        ids = np.asarray(self.ids)
        if ids.ndim != 3:
            raise ParameterError(f"a label map must be 3D (z, y, x), got {ids.ndim} dimensions")
        if ids.dtype != np.uint16:
            if ids.size and (ids.min() < 0 or ids.max() > MAX_LABEL):
                raise ParameterError(f"label numbers must lie in 0 to {MAX_LABEL}")
            ids = ids.astype(np.uint16)
        self.ids = ids
        present = [int(v) for v in np.unique(ids) if v != 0]
        table = {int(k): (v if isinstance(v, LabelEntry) else LabelEntry(*v)) for k, v in self.table.items()}
        self.table = {n: table.get(n, LabelEntry(f"label {n}")) for n in present}

    @property
    def numbers(self) -> list[int]:
        """The label numbers present, in order."""
        return sorted(self.table)

    @property
    def bits(self) -> int:
        """Bit planes needed for the structures' indices (at least 1)."""
        return max(1, len(self.table).bit_length())

    def index_map(self) -> np.ndarray:
        """(z, y, x) uint16 indices (0 background): the 'labels' field."""
        lookup = np.zeros(int(self.ids.max(initial=0)) + 1, np.uint16)
        lookup[self.numbers] = np.arange(1, len(self.numbers) + 1, dtype=np.uint16)
        return lookup[self.ids]

    def planes(self) -> list[np.ndarray]:
        """The bit planes of the indices, uint8 0/1 (z, y, x), bit 0 first."""
        index = self.index_map()
        return [((index >> k) & 1).astype(np.uint8) for k in range(self.bits)]

    @classmethod
    def from_planes(cls, planes, table: dict) -> LabelAtlas:
        """The atlas back from (interpolated or not) index bit planes, each thresholded at
        0.5, and its table (whose numbers in order the indices count)."""
        index = np.zeros(np.asarray(planes[0]).shape, np.uint16)
        for k, plane in enumerate(planes):
            index |= (np.asarray(plane) > 0.5).astype(np.uint16) << k
        numbers = np.array([0] + sorted(int(n) for n in table), np.uint16)
        return cls(numbers[np.minimum(index, len(numbers) - 1)], table)

    def names(self) -> dict:
        """{name: number}."""
        return {e.name: n for n, e in self.table.items()}

    def number(self, key: str) -> int:
        """The number of structure ``key`` (a name, 'N' or 'label N'), or an error naming some."""
        names = self.names()
        if key in names:
            return names[key]
        text = key[6:] if key.startswith("label ") else key
        if text.strip().isdigit() and int(text) in self.table:
            return int(text)
        shown = ", ".join(list(names)[:12]) + (", ..." if len(names) > 12 else "")
        raise ParameterError(f"the study's atlas has no structure '{key}' ({len(names)} structures: {shown}); "
                             "name one of them, or give its number (label:17)")

    def mask(self, key) -> np.ndarray:
        """uint8 0/1 mask of structure ``key`` (a name or number)."""
        n = key if isinstance(key, int) else self.number(key)
        return (self.ids == n).astype(np.uint8)

    def color_table(self) -> np.ndarray:
        """(max + 1, 4) float32 RGBA by number: the table's colors (or distinct defaults),
        opacity 1 for every structure, 0 for the background."""
        lut = np.zeros((max(self.table, default=0) + 1, 4), np.float32)
        for n, e in self.table.items():
            lut[n, :3] = e.color if e.color is not None else default_color(n)
            lut[n, 3] = 1.0
        return lut

    def colors(self) -> list:
        """Linear RGB per structure, in index order (the table's, else distinct defaults)."""
        return table_colors(self.table)

    def to_json(self) -> dict:
        """The table as JSON: {"number": [name, linear RGB or null]}."""
        return {str(n): [e.name, None if e.color is None else list(e.color)] for n, e in self.table.items()}

    @staticmethod
    def table_from_json(doc: dict) -> dict:
        """The table back from :meth:`to_json`."""
        return {int(n): LabelEntry(name, None if color is None else tuple(color)) for n, (name, color) in doc.items()}


def table_colors(table: dict) -> list:
    """Linear RGB per structure of ``table`` ({number: LabelEntry}), in index order."""
    return [table[n].color if table[n].color is not None else default_color(n) for n in sorted(table)]


LABELS_FIELD = "labels"      # the field of structure indices (1D functions color it per structure)
LABELS_PRESET = "labels"     # the preset that colors every structure from the atlas's table


def labels_function(colors, opacity: float = 1.0):
    """A 1D transfer function on the 'labels' field: structure i (from 1) in ``colors[i - 1]``
    (linear RGB) at ``opacity`` per mm, the background (0) transparent. Colors are constant
    over each index's half-unit neighbourhood, so any table that samples whole indices reads
    the structure's own color."""
    n = len(colors)
    if n == 0:
        raise ParameterError("the atlas has no structures to color")
    stops = [(0.0, tuple(colors[0]))]
    for i, c in enumerate(colors, 1):
        stops += [(i - 0.45, tuple(c)), (i + 0.45, tuple(c))]
    points = [(0.0, 0.0), (0.3, 0.0), (0.7, float(opacity)), (1.0, float(opacity)), (float(n) + 0.5, float(opacity))]
    return TransferFunction1D(points, stops, name="Atlas labels")
