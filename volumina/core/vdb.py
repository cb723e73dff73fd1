"""OpenVDB output: named float grids placed at the study's true size and position.

The only module that touches OpenVDB. It uses Blender's bundled ``openvdb``; callers make it
importable first (``bpy.utils.expose_bundled_modules()``, or Blender's own Python).

Grids are written in world millimetres (LPS+, see core/volume.py). VDB index (i, j, k) is
the array's own (z, y, x): the grid transform maps i along the slice axis, j along rows and
k along columns, through spacing, direction and origin, so every reader (Blender, Houdini,
OpenVDB tools) places each voxel exactly where the study has it. This differs from the usual
habit of transposing arrays to (x, y, z) before ``copyFromArray``: the transform does the
permutation instead and no voxel is ever transposed (bench/bench_ingest.py measured the
transposing version at 2-5x the bare write; see BENCHMARKS.md). The transform's determinant
is then negative for a standard study; Cycles and EEVEE render such grids correctly (tests
render them in both).

Grids are sparse: OpenVDB keeps no leaf where every voxel is the grid's background (the
study's minimum), and a voxel within BACKGROUND_FRACTION of the value range above the
minimum (1/2048: half a texel of the 1024-texel look-up tables the materials classify
with, so it is classified as the minimum anyway) is written as the minimum. The files,
Blender's copy of them and Cycles' memory grow with the tissue, not the box: a study that
is half air costs half.

Arrays are converted and copied into the grid in contiguous slabs along z, so besides the
source array and the grids themselves only one slab is ever held. Files are written under a
temporary name and renamed, so a failed write leaves nothing behind.
"""
from __future__ import annotations

import errno
import hashlib
import json
import os
import shutil
import tempfile
import time
import zipfile
from collections.abc import Callable

import numpy as np

from .channels import with_defaults
from .errors import VoluminaError
from .io.atomic import STALE_SECONDS, write_atomically
from .volume import Volume

FORMAT_VERSION = 6  # bump when what a cached entry holds changes (2: (z, y, x) grid index;
#                    3: one 'value' grid relative to the study's minimum, no 'density';
#                    6: channel grids and their metadata)
SLAB_BYTES = 8 << 20  # float32 slab: enough rows for OpenVDB's threads, small in memory
BACKGROUND_FRACTION = 1 / 2048   # of the value range: voxels this close to the minimum are background


def _openvdb():
    try:
        import openvdb  # noqa: PLC0415 (bundled with Blender; importable only after exposure)
    except ImportError as err:
        raise VoluminaError(
            "OpenVDB is not importable: run inside Blender, or call "
            "bpy.utils.expose_bundled_modules() before writing grids") from err
    return openvdb


def vdb_matrix(volume: Volume) -> list[list[float]]:
    """OpenVDB's row-vector 4x4 taking index (i, j, k) = array (z, y, x) to world mm."""
    m = np.eye(4)
    m[:3, :3] = (volume.direction * np.asarray(volume.spacing)[None, :]).T  # row r: axis r
    m[3, :3] = volume.origin
    return m.tolist()


def shifter(lo: float, tolerance: float = 0.0) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """Slab function writing ``slab - lo`` (float32) into ``out``: the study's values
    relative to its minimum, so the grid's background 0 means the minimum; values less than
    ``tolerance`` above it become 0 (background: no leaf is kept where all are). The slab
    comes in its own dtype and is converted in the same pass."""
    base, tol = np.float32(lo), np.float32(tolerance)

    def f(slab: np.ndarray, out: np.ndarray) -> np.ndarray:
        np.subtract(slab, base, out=out, dtype=np.float32, casting="unsafe")
        if slab.dtype.kind == "f":
            np.maximum(out, 0.0, out=out)     # rounding only: lo bounds the data (exact for integers)
        if tol > 0:
            out[out < tol] = 0.0
        return out
    return f


def build_grids(specs: dict, matrix) -> list:
    """FloatGrids from ``specs`` ({name: (array (z, y, x), convert or None, background)}).

    Grids over the same source array are filled together, one z slab at a time: each grid's
    ``convert(slab, out)`` reads the slab in its own dtype and writes float32 into a reused
    buffer (one pass), grids without one share one float32 copy of the slab, so neither page
    faults from fresh allocations nor repeated conversions add up."""
    vdb = _openvdb()
    grids, by_source = [], {}
    for name, (arr, convert, background) in specs.items():
        if arr.ndim == 4:   # (3, z, y, x) vectors: one Vec3SGrid, filled in z slabs too
            grids.append(_vector_grid(vdb, name, arr, matrix))
            continue
        grid = vdb.FloatGrid(float(background))
        grid.name = name
        grid.gridClass = vdb.GridClass.FOG_VOLUME  # a density-like field, as renderers expect
        grid.transform = vdb.createLinearTransform(matrix)
        grids.append(grid)
        by_source.setdefault(id(arr), (arr, []))[1].append((grid, convert))
    for arr, targets in by_source.values():
        offset = (0, 0, 0)
        if arr.dtype.kind in "bu" and all(c is None for _, c in targets):
            # a mask (labels, bit planes): only its box of non-zero voxels is copied, the
            # rest is the grid's background anyway. OpenVDB scans every voxel it is given:
            # a small structure in a large study costs its box, not the study (the CT head's
            # two InVesalius masks span nearly its whole grid: 24 ms each either way)
            box = _nonzero_box(arr)
            if box is None:
                continue
            offset = tuple(s.start for s in box)
            arr = arr[box]
        rows = max(1, SLAB_BYTES // (4 * arr.shape[1] * arr.shape[2]))
        base = np.empty((rows, *arr.shape[1:]), np.float32) if any(c is None for _, c in targets) else None
        scratch = np.empty((rows, *arr.shape[1:]), np.float32) if any(c for _, c in targets) else None
        for z0 in range(0, arr.shape[0], rows):
            n = min(rows, arr.shape[0] - z0)
            raw = arr[z0:z0 + n]
            if base is not None:
                base[:n] = raw
            for grid, convert in targets:
                part = base[:n] if convert is None else convert(raw, scratch[:n])
                grid.copyFromArray(part, ijk=(offset[0] + z0, offset[1], offset[2]))
    return grids


def _nonzero_box(arr: np.ndarray):
    """The smallest box of slices holding every non-zero voxel of ``arr``, None if none."""
    box = []
    for axis in range(3):
        hit = np.flatnonzero(arr.any(axis=tuple(a for a in range(3) if a != axis)))
        if not hit.size:
            return None
        box.append(slice(int(hit[0]), int(hit[-1]) + 1))
    return tuple(box)


def _vector_grid(vdb, name, arr, matrix):
    """A Vec3SGrid from a (3, z, y, x) array (e.g. a pre-classified color)."""
    if arr.shape[0] != 3:
        raise VoluminaError(f"vector grid '{name}' needs 3 components first, got {arr.shape}")
    grid = vdb.Vec3SGrid()
    grid.name = name
    grid.transform = vdb.createLinearTransform(matrix)
    rows = max(1, SLAB_BYTES // (12 * arr.shape[2] * arr.shape[3]))
    for z0 in range(0, arr.shape[1], rows):
        part = np.ascontiguousarray(np.moveaxis(arr[:, z0:z0 + rows], 0, -1), dtype=np.float32)
        grid.copyFromArray(part, ijk=(z0, 0, 0))
    return grid


def write_grids(path: str, grids: dict, matrix, metadata: dict | None = None) -> str:
    """Write ``grids`` ({name: (array (z, y, x), convert or None, background)}) into one
    ``.vdb`` at ``path``, atomically. Returns ``path``."""
    vdb = _openvdb()

    def write(tmp):
        built = build_grids(grids, matrix)
        vdb.write(tmp, built, metadata=dict(metadata or {}))
        del built
    return write_atomically(path, write, ".vdb")


def density_domain(volume: Volume) -> tuple[float, float]:
    """The study's value range (what its transfer functions' tables span); a constant
    study gets a unit-wide one so its transfer function still has a domain."""
    lo, hi = volume.value_range()
    return (lo, hi) if hi > lo else (lo, lo + 1.0)


def study_metadata(volume: Volume, domain) -> dict:
    """The metadata Volumina writes into a study's .vdb (domain, modality, unit, name)."""
    return {"volumina_domain_min": float(domain[0]), "volumina_domain_max": float(domain[1]),
            "volumina_value_offset": float(domain[0]), "volumina_format": FORMAT_VERSION,
            "volumina_modality": volume.modality, "volumina_unit": volume.unit,
            "volumina_name": volume.name}


LABEL_BIT = "label_bit_"     # an atlas's bit planes: label_bit_0, label_bit_1... (core/labels.py)
CHANNEL_GRID = "channel_"    # a multichannel study's channels: channel_1, channel_2... (core/channels.py)


def channel_facts(volume: Volume) -> list[dict]:
    """What the .vdb's metadata says of each channel: its name, color (display sRGB), window,
    value range, the offset its grid's values are relative to (its minimum) and the grid
    holding it ('value' for the channel that is the study's own data: one array, one grid)."""
    out = []
    for k, c in enumerate(with_defaults(volume.channels)):
        lo, hi = float(c.data.min()), float(c.data.max())
        shared = c.data is volume.data
        out.append({"name": c.name, "color": [float(v) for v in c.color], "window": [float(v) for v in c.window],
                    "range": [lo, hi if hi > lo else lo + 1.0],
                    "offset": float(volume.data.min()) if shared else lo,
                    "grid": "value" if shared else f"{CHANNEL_GRID}{k + 1}"})
    return out


def label_grid_names(volume: Volume) -> dict:
    """{label name: grid name}: segmentation labels are stored as grids label_1, label_2...
    (in sorted name order; the names themselves go into the file's metadata)."""
    return {name: f"label_{i + 1}" for i, name in enumerate(sorted(volume.labels))}


def write_study(volume: Volume, folder: str, stem: str = "volume", extra=None,
                progress=None) -> list[str]:
    """Write a study as one grid ``value``: the values minus the study's minimum
    (metadata ``volumina_value_offset``), so the grid's background 0 is the minimum and
    every renderer reads the same study outside the active voxels (air, not 0 HU); the
    shaders add the offset back or divide by the range. Also one 0/1 grid per segmentation
    label (see :func:`label_grid_names`) and ``extra`` grids ({name: array or one per
    frame}). A time series becomes ``stem_0001.vdb``, ``stem_0002.vdb``...; otherwise
    ``stem.vdb``. Returns the file paths."""
    lo, hi = density_domain(volume)
    shift = shifter(lo, (hi - lo) * BACKGROUND_FRACTION)
    matrix = vdb_matrix(volume)
    meta = study_metadata(volume, (lo, hi))
    labels = label_grid_names(volume)
    meta.update({f"volumina_{grid}": name for name, grid in labels.items()})
    planes = []
    if volume.atlas is not None:
        planes = volume.atlas.planes()
        meta["volumina_label_table"] = json.dumps(volume.atlas.to_json())
        meta["volumina_label_bits"] = str(len(planes))
    channels = channel_facts(volume)
    if channels:
        meta["volumina_channels"] = json.dumps(channels)
        meta["volumina_true_color"] = bool(volume.true_color)
    n = volume.data.shape[0] if volume.is_time_series else 1
    paths = []
    for t in range(n):
        frame = volume.frame(t)
        grids = {"value": (frame, shift, 0.0)}
        for c, facts in zip(volume.channels, channels):
            if facts["grid"] != "value":
                lo_c, hi_c = facts["range"]
                grids[facts["grid"]] = (c.data[t] if c.data.ndim == 4 else c.data,
                                        shifter(lo_c, (hi_c - lo_c) * BACKGROUND_FRACTION), 0.0)
        for name, grid in labels.items():
            grids[grid] = (volume.labels[name], None, 0.0)
        if volume.atlas is not None:
            for k, plane in enumerate(planes):
                grids[f"{LABEL_BIT}{k}"] = (plane, None, 0.0)
        for name, arr in (extra or {}).items():
            grids[name] = (arr[t] if volume.is_time_series else arr, None, 0.0)
        name = f"{stem}_{t + 1:04d}.vdb" if volume.is_time_series else f"{stem}.vdb"
        paths.append(write_grids(os.path.join(folder, name), grids, matrix, meta))
        if progress:
            progress((t + 1) / n, "writing OpenVDB")
    return paths


def mesh_from_array(arr: np.ndarray, matrix, iso: float, adaptivity: float = 0.0, origin_index=(0, 0, 0),
                    background: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (n, 3) world mm, triangles (m, 3), wound outward in the world) of the iso-surface at
    ``iso`` of ``arr`` (z, y, x; float32), whose voxel (0, 0, 0) is index ``origin_index`` of
    the grid transform ``matrix`` (vdb_matrix): OpenVDB's volume-to-mesh (Blender's own
    Volume to Mesh), ``adaptivity`` 0 (every voxel) to 1 (fewest polygons). Values below
    ``iso`` are outside; ``background`` (default: below ``iso``) fills the rest of space."""
    vdb = _openvdb()
    bg = float(iso) - 1.0 if background is None else float(background)
    grid = vdb.FloatGrid(bg)
    grid.transform = vdb.createLinearTransform(matrix)
    grid.copyFromArray(np.ascontiguousarray(arr, np.float32), ijk=tuple(int(v) for v in origin_index))
    points, tris, quads = grid.convertToPolygons(float(iso), float(adaptivity))
    del grid
    faces = np.concatenate([np.asarray(tris, np.int64).reshape(-1, 3), np.asarray(quads, np.int64)[:, [0, 1, 2]],
                            np.asarray(quads, np.int64)[:, [0, 2, 3]]])
    # OpenVDB winds the faces inward in index space; a transform that mirrors (Volumina's
    # (z, y, x) index to world (x, y, z) does) turns them outward in the world
    mirrors = np.linalg.det(np.asarray(matrix, float)[:3, :3]) < 0
    return np.asarray(points, np.float64), (faces if mirrors else faces[:, ::-1]).copy()


def openvdb_version() -> str:
    """The OpenVDB library that writes (and reads back) the grids: part of the cache key,
    because each Blender reads the files of its own OpenVDB release best (Blender 5.0's
    OpenVDB 12 warns 'unsupported VDB file format' on Blender 5.2's OpenVDB 13 files), and
    one cache folder may serve several Blender versions."""
    try:
        import openvdb  # noqa: PLC0415 (bundled with Blender; importable only after exposure)
    except ImportError:
        return "none"
    return ".".join(map(str, getattr(openvdb, "LIBRARY_VERSION", ()))) or "unknown"


def content_key(volume: Volume, options: dict | None = None) -> str:
    """A key for the study's content: voxels, geometry and write options, and the OpenVDB
    release that writes them."""
    h = hashlib.blake2b(digest_size=16)
    data = np.ascontiguousarray(volume.data)
    h.update(str((data.shape, data.dtype.str, volume.spacing, FORMAT_VERSION, openvdb_version(),
                  BACKGROUND_FRACTION)).encode())
    for arr in (volume.origin, volume.direction, volume.times if volume.times is not None else ()):
        h.update(np.asarray(arr, dtype=np.float64).tobytes())
    h.update(json.dumps(options or {}, sort_keys=True, default=str).encode())
    for name in sorted(volume.labels):
        h.update(name.encode())
        h.update(np.ascontiguousarray(volume.labels[name], dtype=np.uint8).tobytes())
    if volume.atlas is not None:
        h.update(json.dumps(volume.atlas.to_json(), sort_keys=True).encode())
        h.update(np.ascontiguousarray(volume.atlas.ids).tobytes())
    h.update(json.dumps([[c.name, c.color, c.window, c.data is volume.data] for c in volume.channels]
                        + [volume.true_color], default=str).encode())
    step = 1 << 24
    for arr in [data] + [np.ascontiguousarray(c.data) for c in volume.channels if c.data is not volume.data]:
        flat = arr.reshape(-1)
        for i in range(0, flat.size, step):
            h.update(memoryview(flat[i:i + step]).cast("B"))
    return h.hexdigest()


def cached_study(volume: Volume, cache_dir: str, options: dict | None = None,
                 progress=None, extra: dict | None = None, facts: dict | None = None) -> dict:
    """Write ``volume`` into the content-keyed cache (unless already there) and return its
    manifest: {'files': [...], 'domain': [lo, hi], 'key': ..., 'cached': bool}.

    ``extra`` ({name: array (z, y, x) or (3, z, y, x) for a vector grid}) adds derived-field
    grids; their content is part of the key. ``facts`` (JSON, and its 'pictures': {name:
    array}) is kept with the entry, so the study can be added again without its source.
    An entry is a folder built under a temporary name and renamed whole, so a half-written
    entry never exists under its key."""
    options = dict(options or {})
    for name, arr in sorted((extra or {}).items()):
        h = hashlib.blake2b(np.ascontiguousarray(arr, dtype=np.float32).tobytes(), digest_size=16)
        options[f"grid:{name}"] = h.hexdigest()
    key = content_key(volume, options)
    entry = os.path.join(cache_dir, key)
    cached = cache_entry(entry)
    if cached is not None:
        return {**cached, "cached": True, "key": key}
    try:
        os.makedirs(cache_dir, exist_ok=True)
        remove_stale(cache_dir)
        tmp = tempfile.mkdtemp(prefix=f".{key}-", dir=cache_dir)
    except OSError as err:
        raise VoluminaError(cache_error(cache_dir, err)) from err
    try:
        paths = write_study(volume, tmp, extra=extra, progress=progress)
        manifest = {"files": [os.path.basename(p) for p in paths],
                    "sizes": [os.path.getsize(p) for p in paths],
                    "domain": list(density_domain(volume)), "shape": list(volume.shape),
                    "spacing": list(volume.spacing), "frames": len(paths),
                    "times": None if volume.times is None else [float(t) for t in volume.times],
                    "grids": ["value", *sorted(extra or {})], "value_offset": float(density_domain(volume)[0]),
                    "labels": label_grid_names(volume),
                    "atlas": None if volume.atlas is None else {"bits": volume.atlas.bits,
                                                                "table": volume.atlas.to_json()},
                    "channels": channel_facts(volume), "true_color": bool(volume.true_color),
                    "ranges": {name: [float(np.min(a)), float(np.max(a))]
                               for name, a in (extra or {}).items()},
                    "facts": {k: v for k, v in (facts or {}).items() if k != "pictures"} or None}
        pictures = (facts or {}).get("pictures") or {}
        if pictures:
            np.savez(os.path.join(tmp, PICTURES), **{k: np.asarray(v, np.float32) for k, v in pictures.items()})
        with open(os.path.join(tmp, "manifest.json"), "w") as f:
            json.dump(manifest, f)
        try:
            os.replace(tmp, entry)
        except OSError:  # another writer got there first: theirs is as good as ours
            shutil.rmtree(tmp, ignore_errors=True)
            if cache_entry(entry) is None:      # ... unless what is there is no entry
                raise VoluminaError(f"cannot place the grid cache entry '{entry}': something else is in "
                                    "its way; remove it, or point VOLUMINA_CACHE at another folder") from None
    except OSError as err:
        shutil.rmtree(tmp, ignore_errors=True)
        raise VoluminaError(cache_error(cache_dir, err)) from err
    except BaseException:       # Ctrl-C and every other failure: no partial entry stays
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return {**manifest, "files": [os.path.join(entry, p) for p in manifest["files"]],
            "cached": False, "key": key, "pictures": pictures}


PICTURES = "pictures.npz"    # an entry's panel pictures (thumbnail, histogram)
SOURCES = "sources"          # the cache's index: source identity -> entry key


def remember_source(cache_dir: str, source_key: str, key: str) -> None:
    """Note that the source files and options ``source_key`` made the entry ``key``, so
    the next import of the same unchanged files finds it without reading them."""
    folder = os.path.join(cache_dir, SOURCES)
    try:
        os.makedirs(folder, exist_ok=True)

        def write(tmp):
            with open(tmp, "w") as f:
                f.write(key)
        write_atomically(os.path.join(folder, source_key), write, ".tmp")
    except (OSError, VoluminaError):
        pass        # (only a later import's speed depends on it)


def recall_source(cache_dir: str, source_key: str, need_facts: bool = True) -> dict | None:
    """The manifest (with its facts and pictures) of the entry the source ``source_key``
    made, when it is complete (and keeps its facts, unless ``need_facts`` is False: an
    entry of derived fields has none); None otherwise."""
    try:
        with open(os.path.join(cache_dir, SOURCES, source_key)) as f:
            key = f.read().strip()
    except (OSError, ValueError):
        return None
    if not key or not all(c in "0123456789abcdef" for c in key):
        return None
    manifest = cache_entry(os.path.join(cache_dir, key))
    if manifest is None or (need_facts and not manifest.get("facts")):
        return None
    return {**manifest, "cached": True, "key": key}


def cache_error(cache_dir: str, err: OSError) -> str:
    """One line for a cache that cannot be written (read-only, full, missing rights)."""
    why = "the disk is full" if err.errno == errno.ENOSPC else (err.strerror or str(err))
    return (f"cannot write the grid cache in '{cache_dir}': {why}; free space there, or point VOLUMINA_CACHE "
            "at a folder you may write to")


def entry_of(grid_file: str, cache_dir: str) -> str | None:
    """The cache entry folder ``grid_file`` lies in, or None when the file is not in one
    (a user's own .vdb): only what is the cache's is ever checked, and removed if broken."""
    folder = os.path.dirname(os.path.abspath(grid_file))
    name = os.path.basename(folder)
    if (os.path.dirname(folder) != os.path.abspath(cache_dir) or len(name) != 32
            or not all(c in "0123456789abcdef" for c in name)):
        return None
    return folder


def cache_entry(entry: str) -> dict | None:
    """The manifest of a complete cache entry (its files present, at the sizes written,
    their grid descriptors readable), or None; a broken entry (empty or damaged manifest, a
    missing, truncated or overwritten file) is removed so that it is built again."""
    manifest_path = os.path.join(entry, "manifest.json")
    if not os.path.lexists(entry):
        return None
    if os.path.islink(entry) or not os.path.isdir(entry):   # a file or a link in an entry's place
        discard_entry(entry)
        return None
    try:
        with open(manifest_path) as f:
            manifest = json.load(f)
        files = [os.path.join(entry, p) for p in manifest["files"]]
        sizes = manifest.get("sizes") or [None] * len(files)
        if files and all(os.path.isfile(p) and (s is None or os.path.getsize(p) == s) and _grids_readable(p)
                         for p, s in zip(files, sizes)):
            pictures = {}
            if os.path.isfile(os.path.join(entry, PICTURES)):
                with np.load(os.path.join(entry, PICTURES), allow_pickle=False) as z:
                    pictures = {k: z[k] for k in z.files}
            return {**manifest, "files": files, "pictures": pictures}
    except (OSError, ValueError, KeyError, TypeError, EOFError, zipfile.BadZipFile):
        pass                     # an unreadable or damaged manifest: the entry is broken
    discard_entry(entry)
    return None


def _grids_readable(path: str) -> bool:
    """Whether OpenVDB reads the file's grid descriptors: checked before Blender opens it,
    because Blender remembers a failed read of a path for the rest of its session."""
    try:
        return bool(_openvdb().readAllGridMetadata(path))
    except (OSError, RuntimeError, ValueError, IndexError, TypeError):
        return False


def discard_entry(entry: str) -> None:
    """Remove a cache entry found broken, or whatever occupies an entry's place (a file, a
    link, a folder without a manifest), so that the next write builds it again; one line
    naming the path when it cannot be removed (every later run would fail the same way)."""
    try:
        if os.path.islink(entry) or not os.path.isdir(entry):
            os.remove(entry)
        else:
            shutil.rmtree(entry)
    except FileNotFoundError:
        pass                     # (gone already: another run removed it)
    except OSError as err:
        raise VoluminaError(f"the grid cache entry '{entry}' is broken and cannot be removed: "
                            f"{err.strerror or err}; remove it by hand, or point VOLUMINA_CACHE at another "
                            "folder") from err


def remove_stale(cache_dir: str, older_than: float = STALE_SECONDS) -> int:
    """Remove unfinished entries (``.KEY-xxxx`` folders) older than any run takes: a killed
    run's (SIGKILL leaves no chance to clean up); returns how many."""
    now, removed = time.time(), 0
    try:
        names = os.listdir(cache_dir)
    except OSError:
        return 0
    for name in names:
        path = os.path.join(cache_dir, name)
        try:
            if name.startswith(".") and os.path.isdir(path) and now - os.path.getmtime(path) > older_than:
                shutil.rmtree(path, ignore_errors=True)
                removed += 1
        except OSError:
            continue
    return removed


def read_grids(path: str) -> dict:
    """Read every grid of a ``.vdb`` back: {name: {'array': float32 over the active bounding
    box, indexed like the study (z, y, x), 'origin_index': its first (z, y, x) index,
    'voxel_size': per index axis, 'index_to_world': fn((z, y, x)) -> world mm}}. For tests and
    inspection."""
    vdb = _openvdb()
    grids, meta = vdb.readAll(path)
    out = {}
    for g in grids:
        (i0, j0, k0), (i1, j1, k1) = g.evalActiveVoxelBoundingBox()
        if g.activeVoxelCount() == 0:   # all background: an empty box at the origin
            (i0, j0, k0), (i1, j1, k1) = (0, 0, 0), (-1, -1, -1)
        vector = g.valueTypeName.startswith("vec3")
        arr = np.zeros((i1 - i0 + 1, j1 - j0 + 1, k1 - k0 + 1, *((3,) if vector else ())),
                       dtype=np.float32)
        if arr.size:
            g.copyToArray(arr, ijk=(i0, j0, k0))
        if vector:
            arr = np.ascontiguousarray(np.moveaxis(arr, -1, 0))   # (3, z, y, x)
        xf = g.transform
        o = np.array(xf.indexToWorld((0.0, 0.0, 0.0)))
        axes = np.array([np.array(xf.indexToWorld(tuple(e))) - o for e in np.eye(3)])
        out[g.name] = {"array": arr, "origin_index": (i0, j0, k0),
                       "voxel_size": tuple(xf.voxelSize()),
                       "index_to_world": lambda ijk, o=o, axes=axes: o + np.asarray(ijk) @ axes,
                       "background": g.background if not vector else tuple(g.background)}
    del grids
    return {"grids": out, "metadata": dict(meta)}
