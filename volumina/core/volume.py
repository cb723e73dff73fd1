"""The Volume type every reader returns, and its geometry.

Conventions (one place, used everywhere):
- ``data`` is indexed (z, y, x), or (t, z, y, x) for a time series.
- ``spacing`` is in millimetres, in array-axis order (sz, sy, sx).
- World space is DICOM patient space, LPS+ (x to the patient's left, y posterior,
  z superior), in millimetres. In Blender this puts the face toward -Y (the front view) and
  the head's top toward +Z.
- ``direction`` is 3x3; column k is the world unit vector of array axis k (z, y, x). Columns
  need not be orthogonal: a gantry-tilted CT has a sheared slice axis.
- ``origin`` is the world position of the centre of voxel [0, 0, 0].
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .errors import ParameterError, VolumeDataError
from .labels import LabelAtlas

SUPPORTED_KINDS = "biuf"  # bool, signed/unsigned integers, floats

# The direction of an axial stack in array-axis order: z -> world +z, y -> +y, x -> +x.
AXIAL = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])


@dataclass
class Volume:
    """A study: voxels (z, y, x) or (t, z, y, x), spacing (mm), origin and direction (LPS), modality, unit, labels."""
    data: np.ndarray
    spacing: tuple[float, float, float] = (1.0, 1.0, 1.0)
    origin: np.ndarray = field(default_factory=lambda: np.zeros(3))
    direction: np.ndarray = field(default_factory=lambda: AXIAL.copy())
    modality: str = ""
    unit: str = ""
    times: np.ndarray | None = None  # ms, one per time step when data is 4D
    labels: dict[str, np.ndarray] = field(default_factory=dict)  # name -> uint8 mask (z, y, x)
    name: str = "volume"
    atlas: LabelAtlas | None = None  # a label map with its names and colors (core/labels.py)
    meta: dict = field(default_factory=dict)
    channels: list = field(default_factory=list)  # core/channels.py Channel: fluorescence, or R, G, B
    true_color: bool = False         # the channels are a color image's red, green, blue (data: its luma)

    def __post_init__(self):
        if "source" in self.meta:            # read from a file: NaN and infinity are its "no data"
            self.data = non_finite_as_background(self.data, self.meta)
            for c in self.channels:
                c.data = non_finite_as_background(c.data, self.meta)
        self.data = validate_array(self.data)
        for c in self.channels:
            c.data = validate_array(c.data)
            if c.data.shape != self.data.shape:
                raise VolumeDataError(f"channel '{c.name}' has shape {c.data.shape}, the study {self.data.shape}")
        if self.true_color and len(self.channels) < 3:
            raise VolumeDataError("a color study needs its red, green and blue channels")
        self.spacing = tuple(float(s) for s in np.asarray(self.spacing, dtype=float).ravel())
        if len(self.spacing) != 3 or not all(np.isfinite(s) and s > 0 for s in self.spacing):
            raise VolumeDataError(
                f"voxel spacing must be three positive millimetre values, got {self.spacing}")
        self.origin = np.asarray(self.origin, dtype=float).reshape(3)
        self.direction = np.asarray(self.direction, dtype=float).reshape(3, 3)
        if not (np.all(np.isfinite(self.origin)) and np.all(np.isfinite(self.direction))):
            raise VolumeDataError("the study's origin and orientation must be finite numbers; the file's "
                                  "geometry is damaged")
        if not abs(np.linalg.det(self.direction)) >= 1e-6:
            raise VolumeDataError("the direction matrix is singular: two axes point the same way")
        if self.data.ndim == 4:
            n = self.data.shape[0]
            if self.times is None:
                self.times = np.arange(n, dtype=float)
            self.times = np.asarray(self.times, dtype=float).ravel()
            if self.times.size != n:
                raise VolumeDataError(f"{n} time steps but {self.times.size} times")
        for key, mask in self.labels.items():
            if mask.shape != self.shape:
                raise VolumeDataError(
                    f"label '{key}' has shape {mask.shape}, the volume {self.shape}")
        if self.atlas is not None and self.atlas.ids.shape != self.shape:
            raise VolumeDataError(f"the label map has shape {self.atlas.ids.shape}, the volume {self.shape}")

    def label_mask(self, key: str) -> np.ndarray:
        """uint8 mask of structure ``key``: a named mask (InVesalius, contours), else a
        structure of the atlas by name or number; an unknown one is a clear error."""
        if key in self.labels:
            return self.labels[key]
        if self.atlas is not None:
            return self.atlas.mask(key)
        raise ParameterError(f"the transfer function reads label '{key}', which the study does not "
                             f"have (has: {', '.join(self.labels) or 'no labels'})")

    def label_names(self) -> list[str]:
        """Every structure a 'label:<name>' field may name (masks, then the atlas's)."""
        return list(self.labels) + (list(self.atlas.names()) if self.atlas is not None else [])

    @property
    def shape(self) -> tuple[int, int, int]:
        """Spatial shape (z, y, x)."""
        return tuple(self.data.shape[-3:])

    @property
    def is_time_series(self) -> bool:
        """Whether the data has a time axis first."""
        return self.data.ndim == 4

    def frame(self, t: int) -> np.ndarray:
        """The (z, y, x) array of frame ``t`` (the data itself when it has no time axis)."""
        return self.data[t] if self.is_time_series else self.data

    def index_to_world(self) -> np.ndarray:
        """4x4 matrix taking homogeneous (z, y, x, 1) voxel indices to world LPS mm."""
        m = np.eye(4)
        m[:3, :3] = self.direction * np.asarray(self.spacing)[None, :]
        m[:3, 3] = self.origin
        return m

    def world_extent(self) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned world bounding box (min, max) of the voxel cells, in mm."""
        nz, ny, nx = self.shape
        corners = np.array([[z, y, x, 1.0] for z in (-0.5, nz - 0.5)
                            for y in (-0.5, ny - 0.5) for x in (-0.5, nx - 0.5)])
        world = corners @ self.index_to_world().T
        return world[:, :3].min(axis=0), world[:, :3].max(axis=0)

    def value_range(self) -> tuple[float, float]:
        """(min, max) of the data."""
        return float(self.data.min()), float(self.data.max())


SMALLEST_SHOWN_MM = 1.0      # studies smaller than this across are shown enlarged (see magnified)
ENLARGED_TO_MM = 50.0


def display_magnification(volume: Volume) -> float:
    """The power of ten a study is shown enlarged by in Blender: 1 for anything 1 mm across
    or more; for smaller ones (a cryo-EM map of 60 nm, a 0.5 mm seed in micro-CT) the power
    that makes it at least 50 mm across. Blender's OpenVDB refuses voxels under about 10 nm,
    and extinction per mm, cameras and clipping are made for scenes of millimetres to
    metres; true lengths stay known (``meta['magnified']``) for scale bars and the panel."""
    extent = float(max(n * s for n, s in zip(volume.shape, volume.spacing)))
    if extent >= SMALLEST_SHOWN_MM:
        return 1.0
    return 10.0 ** math.ceil(math.log10(ENLARGED_TO_MM / extent))


def magnified(volume: Volume, factor: float) -> Volume:
    """``volume`` with every length (spacing, origin) ``factor`` times larger; ``factor`` is
    kept in ``meta['magnified']`` (times any earlier one)."""
    if factor == 1.0:
        return volume
    meta = {**volume.meta, "magnified": float(volume.meta.get("magnified", 1.0)) * factor}
    return Volume(data=volume.data, spacing=tuple(s * factor for s in volume.spacing), origin=volume.origin * factor,
                  direction=volume.direction, modality=volume.modality, unit=volume.unit, times=volume.times,
                  labels=volume.labels, name=volume.name, atlas=volume.atlas, meta=meta, channels=volume.channels,
                  true_color=volume.true_color)


def true_length(mm: float) -> str:
    """A length in the unit people read it in: '2 mm', '50 µm', '20 nm', '4 Å'."""
    for unit, per in (("m", 1e3), ("mm", 1.0), ("µm", 1e-3), ("nm", 1e-6)):
        if abs(mm) >= per * 0.999:
            return f"{mm / per:.3g} {unit}"
    return f"{mm / 1e-7:.3g} Å"


def validate_array(data) -> np.ndarray:
    """Check that ``data`` can be a volume: 3D or 4D, more than one voxel, a numeric dtype,
    finite values. Returns it as an ndarray without copying."""
    arr = np.asarray(data)
    if arr.dtype.kind not in SUPPORTED_KINDS:
        raise VolumeDataError(
            f"voxel type {arr.dtype} is not supported: use integers or floats "
            "(convert complex data to magnitude first)")
    if arr.ndim not in (3, 4):
        raise VolumeDataError(
            f"a volume needs 3 axes (z, y, x) or 4 (t, z, y, x); this array has shape {arr.shape}")
    if arr.size == 0:
        raise VolumeDataError(f"the volume is empty (shape {arr.shape}): the file holds no voxels")
    if arr.size == 1 or min(arr.shape[-3:]) < 1 or int(np.prod(arr.shape[-3:])) < 2:
        raise VolumeDataError(
            f"the volume has a single voxel (shape {arr.shape}); at least two are needed")
    if arr.dtype.kind == "b":
        arr = arr.view(np.uint8)
    if arr.dtype.kind == "f":
        bad = _count_nonfinite(arr)
        if bad:
            raise VolumeDataError(
                f"the volume holds {bad} NaN or infinite voxel(s); replace them "
                "(e.g. numpy.nan_to_num) before loading")
    return arr


def non_finite_as_background(data, meta: dict, slab: int = 16):
    """A file's NaN and infinite voxels (its "no data") as background: the lowest finite
    value, which the value grid keeps inactive (transparent in every engine); a note in
    ``meta`` says how many. Slab by slab (no full-size mask); the array is copied only when
    it holds such voxels and cannot be written (a memory map)."""
    arr = np.asarray(data)
    if arr.dtype.kind != "f" or arr.size < 2:
        return data
    bad = _count_nonfinite(arr, slab)
    if not bad:
        return data
    flat = arr.reshape(-1, *arr.shape[-2:])
    lows = [np.nanmin(np.where(np.isfinite(p), p, np.nan)) for p in
            (flat[i:i + slab] for i in range(0, flat.shape[0], slab)) if np.isfinite(p).any()]
    if not lows:
        raise VolumeDataError("every voxel of the study is NaN or infinite: the file holds no data")
    low = arr.dtype.type(min(lows))
    out = arr if arr.flags.writeable else arr.copy()
    out_flat = out.reshape(-1, *out.shape[-2:])
    for i in range(0, out_flat.shape[0], slab):
        part = out_flat[i:i + slab]
        part[~np.isfinite(part)] = low
    meta.setdefault("notes", []).append(
        f"{bad} voxel(s) are NaN or infinite (no data): read as background, the study's lowest value "
        f"({float(low):.6g}), transparent")
    return out


def _count_nonfinite(arr: np.ndarray, slab: int = 16) -> int:
    """Count NaN/Inf voxels slab by slab so no full-size boolean copy is made."""
    flat = arr.reshape(-1, *arr.shape[-2:])
    return int(sum(np.count_nonzero(~np.isfinite(flat[i:i + slab]))
                   for i in range(0, flat.shape[0], slab)))
