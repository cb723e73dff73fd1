"""Surfaces from a study: each structure of its segmentation, or an iso-value of its data
(bone at 300 HU), as a closed triangle mesh in patient millimetres (LPS) with its name and
color, for printing, slides and the browser.

A structure's surface is the 0.5 level of its mask smoothed by a small Gaussian (so the
boundary falls between voxels with sub-voxel accuracy instead of on voxel faces), meshed by
OpenVDB's volume-to-mesh (core/vdb.py mesh_from_array, Blender's own Volume to Mesh) on the
structure's box alone, so memory is one structure's box at a time whatever the study. An
iso-surface is meshed from the data itself. Options (SurfaceOptions): hole filling (the
mask's enclosed cavities filled), the largest connected part only (drops a CT's table or head
rest), Taubin smoothing (Taubin 1995: alternating lambda/mu Laplacian steps, which do not
shrink) followed by a rescale about the centroid to the unsmoothed volume (so the enclosed
volume is kept to a fraction of a percent), and a triangle budget (OpenVDB's adaptivity,
searched for the finest mesh within it).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .errors import ParameterError
from .labels import default_color
from .vdb import mesh_from_array, vdb_matrix
from .volume import Volume

MARGIN = 3                   # voxels of background around a structure's box (the Gaussian's reach)
SIGMA_VOXELS = 0.7           # the mask's smoothing, in voxels
TAUBIN = (0.5, -0.53)        # lambda, mu (Taubin 1995)
MAX_ADAPTIVITY_STEPS = 8


@dataclass(frozen=True)
class SurfaceOptions:
    """How surfaces are made: ``smooth`` Taubin iterations (volume kept), ``fill_holes``
    (a mask's enclosed cavities), ``largest`` (the largest connected part only),
    ``max_triangles`` (per surface; None: every voxel's)."""
    smooth: int = 10
    fill_holes: bool = False
    largest: bool = False
    max_triangles: int | None = None

    def __post_init__(self):
        if not 0 <= int(self.smooth) <= 200:
            raise ParameterError(f"smoothing takes 0 to 200 iterations, not {self.smooth}")
        if self.max_triangles is not None and int(self.max_triangles) < 12:
            raise ParameterError(f"a surface needs at least 12 triangles; the budget {self.max_triangles} is too small")


@dataclass
class Surface:
    """A closed surface: its name, linear RGB color, vertices (n, 3) in patient mm (LPS),
    triangles (m, 3) wound outward, and what making it noted."""
    name: str
    color: tuple
    vertices: np.ndarray
    faces: np.ndarray
    notes: list = field(default_factory=list)

    @property
    def volume_mm3(self) -> float:
        """The enclosed volume (divergence theorem), mm^3."""
        v = self.vertices[self.faces]
        return float(np.einsum("ij,ij->i", v[:, 0], np.cross(v[:, 1], v[:, 2])).sum() / 6.0)


def structure_boxes(ids: np.ndarray) -> dict[int, tuple]:
    """{label: (z0, z1, y0, y1, x0, x1)} of every non-zero label of ``ids``, from one pass
    over its slices and one over each label's slab (no full-size temporary)."""
    slices: dict[int, list] = {}
    for z in range(ids.shape[0]):
        for n in np.unique(ids[z]):
            if n:
                slices.setdefault(int(n), []).append(z)
    out = {}
    for n, zs in slices.items():
        slab = ids[zs[0]:zs[-1] + 1] == n
        ys = np.flatnonzero(slab.any(axis=(0, 2)))
        xs = np.flatnonzero(slab.any(axis=(0, 1)))
        out[n] = (zs[0], zs[-1] + 1, int(ys[0]), int(ys[-1]) + 1, int(xs[0]), int(xs[-1]) + 1)
    return out


def gaussian(arr: np.ndarray, sigma: float) -> np.ndarray:
    """``arr`` blurred by a separable Gaussian of ``sigma`` voxels (float32, same shape,
    the edges extended)."""
    r = max(1, int(np.ceil(3 * sigma)))
    k = np.exp(-0.5 * (np.arange(-r, r + 1) / sigma) ** 2).astype(np.float32)
    k /= k.sum()
    out = arr.astype(np.float32)
    for axis in range(3):
        pad = [(0, 0)] * 3
        pad[axis] = (r, r)
        padded = np.pad(out, pad, mode="edge")
        acc = np.zeros_like(out)
        for i, w in enumerate(k):
            acc += w * np.take(padded, range(i, i + out.shape[axis]), axis=axis)
        out = acc
    return out


def fill_cavities(mask: np.ndarray) -> np.ndarray:
    """``mask`` with every background region that does not reach its border filled (a
    hollow organ's cavity, holes in a bone), by flooding the outside from the border."""
    outside = np.zeros_like(mask, bool)
    free = ~mask
    outside[[0, -1]], outside[:, [0, -1]], outside[:, :, [0, -1]] = free[[0, -1]], free[:, [0, -1]], free[:, :, [0, -1]]
    while True:
        grown = outside.copy()
        grown[1:] |= outside[:-1]
        grown[:-1] |= outside[1:]
        grown[:, 1:] |= outside[:, :-1]
        grown[:, :-1] |= outside[:, 1:]
        grown[:, :, 1:] |= outside[:, :, :-1]
        grown[:, :, :-1] |= outside[:, :, 1:]
        grown &= free
        if np.array_equal(grown, outside):
            return ~outside
        outside = grown


def face_components(faces: np.ndarray, n_vertices: int) -> np.ndarray:
    """The connected part (a label per face) of each face, parts joined by shared vertices:
    labels propagated to the smallest along faces until nothing changes."""
    label = np.arange(n_vertices)
    while True:
        low = label[faces].min(axis=1)
        new = label.copy()
        np.minimum.at(new, faces.ravel(), np.repeat(low, 3))
        new = new[new]                              # (pointer jumping: long chains converge fast)
        if np.array_equal(new, label):
            return label[faces[:, 0]]
        label = new


def largest_part(vertices, faces, notes: list, what: str):
    """The largest connected part of a mesh by the volume it encloses (a CT's table, a thin
    slab, can have more triangles than the head on it); a note says what was dropped."""
    parts = face_components(faces, len(vertices))
    values, index = np.unique(parts, return_inverse=True)
    if len(values) <= 1:
        return vertices, faces
    t = vertices[faces]
    volumes = np.bincount(index, weights=np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2])))
    keep = faces[index == np.argmax(np.abs(volumes))]
    used = np.unique(keep)
    remap = np.full(len(vertices), -1, np.int64)
    remap[used] = np.arange(len(used))
    notes.append(f"{what}: its largest part kept, {len(values) - 1} smaller part(s) of "
                 f"{len(faces) - len(keep)} triangles left out")
    return vertices[used], remap[keep]


def taubin(vertices: np.ndarray, faces: np.ndarray, iterations: int) -> np.ndarray:
    """Taubin smoothing (uniform Laplacian, lambda then mu each iteration), then the mesh
    rescaled about its centroid to its volume before smoothing."""
    if iterations <= 0 or not len(faces):
        return vertices
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    edges = np.concatenate([edges, edges[:, ::-1]])
    n = len(vertices)
    degree = np.bincount(edges[:, 0], minlength=n).astype(np.float64)[:, None]
    degree[degree == 0] = 1.0
    before = _volume(vertices, faces)
    v = vertices.copy()
    for _ in range(int(iterations)):
        for w in TAUBIN:
            # the neighbours' mean per coordinate (bincount: many times faster than np.add.at)
            mean = np.stack([np.bincount(edges[:, 0], weights=v[edges[:, 1], c], minlength=n) for c in range(3)], 1)
            v = v + w * (mean / degree - v)
    after = _volume(v, faces)
    if after > 0 and before > 0:
        c = v.mean(axis=0)
        v = c + (v - c) * (before / after) ** (1.0 / 3.0)
    return v


def _volume(vertices, faces) -> float:
    t = vertices[faces]
    return float(np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2])).sum() / 6.0)


def _mesh(arr, matrix, iso, origin, options: SurfaceOptions, notes: list, what: str):
    """Mesh ``arr`` at ``iso``, within the triangle budget when there is one."""
    vertices, faces = mesh_from_array(arr, matrix, iso, 0.0, origin)
    budget = options.max_triangles
    if budget and len(faces) > budget:
        lo, hi, best = 0.0, 1.0, None
        for _ in range(MAX_ADAPTIVITY_STEPS):
            mid = (lo + hi) / 2
            v, f = mesh_from_array(arr, matrix, iso, mid, origin)
            if len(f) <= budget:
                best, hi = (v, f), mid
            else:
                lo = mid
        if best is None:
            best = mesh_from_array(arr, matrix, iso, 1.0, origin)
        notes.append(f"{what}: {len(faces)} triangles reduced to {len(best[1])} (the budget: {budget})")
        vertices, faces = best
    return vertices, faces


def _finish(name, color, vertices, faces, options: SurfaceOptions, notes: list) -> Surface:
    if options.largest:
        vertices, faces = largest_part(vertices, faces, notes, name)
    return Surface(name, tuple(float(c) for c in color), taubin(vertices, faces, options.smooth), faces, notes)


def structure_surfaces(volume: Volume, names=None, options: SurfaceOptions | None = None,
                       progress=None) -> list[Surface]:
    """A surface for each structure of the study's atlas (those ``names`` gives, by name or
    number, else all), in its table's color; masks of the study ('labels') too."""
    options = options or SurfaceOptions()
    atlas = volume.atlas
    table = atlas.table if atlas is not None else {}
    wanted = _wanted(volume, names)
    matrix = vdb_matrix(volume)
    out = []
    boxes = structure_boxes(atlas.ids) if atlas is not None and any(isinstance(w, int) for w in wanted) else {}
    for i, key in enumerate(wanted):
        if isinstance(key, int):
            if key not in boxes:
                continue
            entry = table.get(key)
            name = entry.name if entry is not None else f"label {key}"
            color = entry.color if entry is not None and entry.color is not None else default_color(key)
            box = boxes[key]
            lo = [max(0, box[2 * a] - MARGIN) for a in range(3)]
            hi = [min(volume.shape[a], box[2 * a + 1] + MARGIN) for a in range(3)]
            mask = atlas.ids[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]] == key
        else:
            name, color = key, default_color(i + 1)
            full = volume.labels[key] != 0
            nz = [np.flatnonzero(full.any(axis=tuple(b for b in range(3) if b != a))) for a in range(3)]
            if not all(len(x) for x in nz):
                continue
            lo = [max(0, int(x[0]) - MARGIN) for x in nz]
            hi = [min(volume.shape[a], int(nz[a][-1]) + 1 + MARGIN) for a in range(3)]
            mask = full[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]]
        notes: list = []
        surface = structure_surface(mask, matrix, lo, name, color, options, notes)
        if surface is not None:
            out.append(surface)
        if progress:
            progress((i + 1) / len(wanted), f"surface of {name}")
    if not out:
        raise ParameterError("none of the structures asked for marks a voxel of the study; nothing to make")
    return out


def structure_surface(mask, matrix, origin, name, color, options: SurfaceOptions, notes: list) -> Surface | None:
    """One structure's surface from its ``mask`` (bool, its box with a margin), the box's
    first voxel at index ``origin`` of the study's grid transform ``matrix``."""
    padded = np.pad(mask, 1)                      # (closed where the structure meets the study's edge)
    if options.fill_holes:
        filled = fill_cavities(padded)
        if filled.sum() > padded.sum():
            notes.append(f"{name}: {int(filled.sum() - padded.sum())} voxels of enclosed cavities filled")
        padded = filled
    field = gaussian(padded, SIGMA_VOXELS)
    vertices, faces = _mesh(field, matrix, 0.5, [o - 1 for o in origin], options, notes, name)
    if not len(faces):
        return None
    return _finish(name, color, vertices, faces, options, notes)


def iso_surface(volume: Volume, iso: float, name: str | None = None, color=(0.9, 0.85, 0.75),
                options: SurfaceOptions | None = None) -> Surface:
    """The surface where the study's values cross ``iso`` (bone at 300 HU), in one color."""
    options = options or SurfaceOptions()
    data = volume.frame(0)
    lo, hi = float(data.min()), float(data.max())
    if not lo < iso < hi:
        raise ParameterError(f"the iso-value {iso:g} lies outside the study's values ({lo:g} to {hi:g}); "
                             "choose one between them")
    notes: list = []
    name = name or f"iso {iso:g}{(' ' + volume.unit) if volume.unit else ''}"
    padded = np.pad(data.astype(np.float32, copy=False), 1, constant_values=lo)
    vertices, faces = _mesh(padded, vdb_matrix(volume), float(iso), (-1, -1, -1), options, notes, name)
    if not len(faces):
        raise ParameterError(f"no surface at {iso:g}: no voxel crosses it")
    return _finish(name, color, vertices, faces, options, notes)


def _wanted(volume: Volume, names) -> list:
    """The structures ``names`` asks for: atlas numbers (ints) and mask names (str)."""
    table = volume.atlas.table if volume.atlas is not None else {}
    if not table and not volume.labels:
        raise ParameterError("the study has no segmentation to make surfaces of; import it with one (--labels), "
                             "or give an iso-value (--iso)")
    if not names:
        return [*sorted(table), *volume.labels]
    by_name = {e.name: n for n, e in table.items()}
    out = []
    for key in names:
        text = str(key).strip()
        if text in volume.labels:
            out.append(text)
        elif text in by_name:
            out.append(by_name[text])
        elif text.isdigit() and int(text) in table:
            out.append(int(text))
        else:
            shown = ", ".join(list(by_name)[:12] + list(volume.labels)[:6])
            raise ParameterError(f"the study has no structure '{text}'; its structures: {shown}")
    return out
