"""Reading a study back from its Blender object: the values, labels and derived fields held
in its .vdb grids (one file, or one per frame of a sequence), as core arrays."""
from __future__ import annotations

import json

import bpy
import numpy as np

from ..core import vdb
from ..core.errors import VoluminaError
from ..core.volume import Volume


def _dense(grid, shape, dtype=np.float32) -> np.ndarray:
    """A grid read by core.vdb.read_grids as a full (z, y, x) array of the study's shape."""
    full = np.full(shape, grid["background"], dtype)
    z0, y0, x0 = grid["origin_index"]
    a = grid["array"]
    full[z0:z0 + a.shape[0], y0:y0 + a.shape[1], x0:x0 + a.shape[2]] = a
    return full


def frame_files(obj) -> list[str]:
    """The study's .vdb files: one, or one per frame of a sequence (stem_0001.vdb, ...)."""
    data = obj.data
    first = bpy.path.abspath(data.filepath)
    if not data.is_sequence:
        return [first]
    head, tail = first[:-len("0001.vdb")], first[-len("0001.vdb"):]
    if not tail.startswith("0001"):
        raise VoluminaError(f"the sequence's first file {first} is not numbered _0001.vdb")
    return [f"{head}{t + 1:04d}.vdb" for t in range(obj.volumina.frames)]


def study_grids(obj) -> dict:
    """The grids of a single-frame study (Volumina's own renderers read one frame)."""
    if obj.data.is_sequence:
        raise VoluminaError("Volumina's own renderers and the assessment read single-frame studies; "
                            "this one is a time series (render it with Cycles or EEVEE)")
    grids = vdb.read_grids(bpy.path.abspath(obj.data.filepath))["grids"]
    if "value" not in grids:
        raise VoluminaError("this volume has no 'value' grid; import it with Volumina")
    return grids


def study_time_series(obj) -> Volume:
    """A sequence study read back frame by frame (t, z, y, x), with its frame times."""
    frames = []
    for path in frame_files(obj):
        grids = vdb.read_grids(path)["grids"]
        if "value" not in grids:
            raise VoluminaError(f"{path} has no 'value' grid; import the study with Volumina")
        frames.append(study_volume(obj, grids))
    v0 = frames[0]
    return Volume(data=np.stack([f.data for f in frames]), spacing=v0.spacing, origin=v0.origin,
                  direction=v0.direction, modality=v0.modality, unit=v0.unit, name=v0.name,
                  labels=v0.labels)


def study_volume(obj, grids: dict | None = None) -> Volume:
    """The study's values and geometry, read back from its 'value' grid."""
    grids = grids or study_grids(obj)
    g = grids["value"]
    nx, ny, nz = obj.volumina.dims
    full = _dense(g, (nz, ny, nx))
    labels = {}
    for name, grid in json.loads(obj.get("volumina_labels", "{}")).items():
        if grid in grids:
            labels[name] = (_dense(grids[grid], (nz, ny, nx)) > 0.5).astype(np.uint8)
    to_world = g["index_to_world"]
    origin = to_world((0.0, 0.0, 0.0))
    axes = np.array([to_world(e) for e in np.eye(3)]) - origin   # rows: z, y, x steps
    spacing = np.linalg.norm(axes, axis=1)
    return Volume(data=full, spacing=tuple(spacing), origin=origin,
                  direction=(axes / spacing[:, None]).T, modality=obj.volumina.modality,
                  unit=obj.volumina.unit, name=obj.name, labels=labels)


def study_fields(obj, names, grids: dict | None = None) -> dict:
    """{name: (z, y, x) array} of attached derived fields (their grids hold the values)."""
    grids = grids or study_grids(obj)
    nx, ny, nz = obj.volumina.dims
    out = {}
    for name in names:
        if name == "scalar" or name.startswith("label:"):
            continue
        if name not in grids:
            raise VoluminaError(f"the field '{name}' is not attached to this study; compute it first")
        out[name] = _dense(grids[name], (nz, ny, nx))
    return out
