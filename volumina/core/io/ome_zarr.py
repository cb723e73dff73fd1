"""OME-Zarr (OME-NGFF 0.4 on zarr v2, 0.5 on zarr v3) multiscale images, and plain zarr
arrays, read with zarr (whose compiled codecs, numcodecs, ship in each platform's zip).

Of a multiscale image the finest level whose spatial voxels fit the voxel budget is read
(the coarsest when none does; the import then downsamples it), so a whole-organ light-sheet
pyramid costs what the budget allows, not its full resolution. Its scale and translation
(the level's, then the image's own) place it: physical = index x scale + translation, in the
axes' units (micrometre unless named). Of time and channel axes the first frame and channel
are read, each said in a note. A plain array carries no geometry: 1 mm voxels are assumed.
"""
from __future__ import annotations

import json
import math
import os

import numpy as np

from ..channels import MAX_CHANNELS, Channel, color_from_hex
from ..errors import VolumeReadError
from ..volume import Volume
from .header_values import numbers
from .limits import DEFAULT_BUDGET, check_declared
from .units import mm_per

MARKERS = (".zattrs", ".zgroup", ".zarray", "zarr.json")


def is_zarr(path: str) -> bool:
    """Whether ``path`` is a zarr store (a folder holding zarr's metadata files)."""
    return os.path.isdir(path) and any(os.path.isfile(os.path.join(path, m)) for m in MARKERS)


def _open(path: str):
    import zarr  # (here: its import takes a fifth of a second every start would pay)
    broken = _broken_metadata(path)
    if broken:
        raise VolumeReadError(f"'{path}': its metadata file '{broken[0]}' is not valid JSON ({broken[1]}); correct "
                              "it, or copy the store again")
    try:
        return zarr.open(path, mode="r")
    except Exception as err:   # zarr raises its own error types and plain ones for bad stores
        raise VolumeReadError(f"'{path}' is not a readable zarr store: {' '.join(str(err).split())[:200]}") from err


def _broken_metadata(path: str):
    """(name, what is wrong) of the store's first top-level metadata file that is not JSON."""
    for name in MARKERS:
        f = os.path.join(path, name)
        if os.path.isfile(f):
            try:
                with open(f, encoding="utf-8") as fh:
                    json.load(fh)
            except (OSError, ValueError) as err:
                return name, " ".join(str(err).split())[:120]
    return None


def _is_array(node) -> bool:
    import zarr
    return isinstance(node, zarr.Array)


def _multiscales(node) -> list | None:
    attrs = dict(node.attrs)
    if "ome" in attrs and isinstance(attrs["ome"], dict):        # NGFF 0.5
        attrs = attrs["ome"]
    ms = attrs.get("multiscales")
    return ms if isinstance(ms, list) and ms else None


def _transform(transforms, n: int, path: str) -> tuple[np.ndarray, np.ndarray]:
    scale, shift = np.ones(n), np.zeros(n)
    if not isinstance(transforms, (list, tuple)):
        transforms = [] if transforms is None else [transforms]
    for t in transforms:
        kind = t.get("type") if isinstance(t, dict) else None
        if kind == "scale":
            s = numbers(t.get("scale"), "a scale coordinate transformation", path, n, positive=True)
            scale, shift = scale * s, shift * s
        elif kind == "translation":
            v = numbers(t.get("translation"), "a translation coordinate transformation", path, n)
            shift = shift + v
        elif kind != "identity":
            raise VolumeReadError(f"'{path}' uses a '{kind}' coordinate transformation; Volumina reads scale and "
                                  "translation")
    return scale, shift


def _level(node, level, path: str):
    """The array of one multiscale level (a dataset entry), or one line saying what is wrong:
    no path, a path the store lacks, an array zarr cannot open (a codec it lacks)."""
    where = level.get("path") if isinstance(level, dict) else None
    if not isinstance(where, str) or not where:
        raise VolumeReadError(f"'{path}': a multiscales dataset names no path ({str(level)[:80]}); correct its "
                              ".zattrs / zarr.json")
    try:
        arr = node[where]
    except KeyError as err:
        raise VolumeReadError(f"'{path}': its multiscales name the level '{where}', which the store does not "
                              "hold; correct the metadata or copy the store whole") from err
    except Exception as err:       # zarr raises many types for an array it cannot open (codec, metadata)
        raise VolumeReadError(f"'{path}': its level '{where}' cannot be opened ({' '.join(str(err).split())[:160]}); "
                              "its codec or metadata is one zarr here does not read") from err
    if not _is_array(arr):
        raise VolumeReadError(f"'{path}': its level '{where}' is a group, not an array")
    return arr


def _finest_first(node, levels, path: str, space) -> list:
    """(index in the metadata, array) of each level, the finest (most spatial voxels)
    first, whatever order the metadata lists them in."""
    arrays = [(k, _level(node, lv, path)) for k, lv in enumerate(levels)]
    return sorted(arrays, key=lambda ka: -math.prod(ka[1].shape[i] for i in space if i < len(ka[1].shape)))


def read_ome_zarr(path: str, limit: int | None = None, max_voxels: int | None = None) -> Volume:
    """Read the level of an OME-Zarr image (or a plain zarr array) that fits ``max_voxels``."""
    node = _open(path)
    notes = []
    if _is_array(node):
        return _plain(path, node, limit, notes)
    ms = _multiscales(node)
    if ms is None:
        arrays = [k for k, v in node.members() if _is_array(v)]
        if len(arrays) == 1:
            return _plain(path, node[arrays[0]], limit, notes)
        raise VolumeReadError(f"'{path}' is a zarr group without OME multiscales metadata"
                              f"{' and holds ' + str(len(arrays)) + ' arrays' if arrays else ''}; give an OME-Zarr "
                              "image or one array")
    if len(ms) > 1:
        notes.append(f"the store holds {len(ms)} multiscale images; the first is read")
    image = ms[0]
    axes, names, units, space = _axes(node, image, path)
    budget = int(max_voxels or DEFAULT_BUDGET)
    levels = image.get("datasets") or []
    if not levels:
        raise VolumeReadError(f"'{path}': its multiscales name no datasets")
    c_axis = next((i for i, a in enumerate(axes) if (a.get("type") if isinstance(a, dict) else None) == "channel"
                   or names[i] == "c"), None)
    ordered = _finest_first(node, levels, path, space)
    nc = min(ordered[0][1].shape[c_axis], MAX_CHANNELS) if c_axis is not None else 1
    if c_axis is not None and ordered[0][1].shape[c_axis] > MAX_CHANNELS:
        notes.append(f"the image has {ordered[0][1].shape[c_axis]} channels; the first {MAX_CHANNELS} are read")
    chosen, arr = next(((k, a) for k, a in ordered if math.prod(a.shape[i] for i in space) * nc <= budget),
                       ordered[-1])      # (every channel counts in the voxel budget)
    if len(arr.shape) != len(axes):
        raise VolumeReadError(f"'{path}': level '{levels[chosen]['path']}' has {len(arr.shape)} axes, the "
                              f"metadata {len(axes)}")
    if chosen != ordered[0][0]:
        full = ordered[0][1].shape
        kept = " x ".join(str(arr.shape[i]) for i in space[::-1])
        notes.append(f"level '{levels[chosen]['path']}' of {len(levels)} ({kept} of "
                     f"{' x '.join(str(full[i]) for i in space[::-1])} voxels) is read: the finest within the voxel "
                     "budget")
    scale, shift = _transform(levels[chosen].get("coordinateTransformations"), len(axes), path)
    s2, t2 = _transform(image.get("coordinateTransformations"), len(axes), path)
    scale, shift = scale * s2, shift * s2 + t2
    index = []
    for i, name in enumerate(names):
        if i in space or i == c_axis:
            index.append(slice(None))
        else:
            if arr.shape[i] > 1:
                notes.append(f"the image has {arr.shape[i]} along its '{name}' axis; the first is read")
            index.append(0)
    check_declared(path, [arr.shape[i] for i in space] + [nc], arr.dtype.itemsize, limit)
    planes = []
    for c in range(nc):
        if c_axis is not None:
            index[c_axis] = c
        try:
            planes.append(np.ascontiguousarray(arr[tuple(index)]))
        except Exception as err:       # a missing or damaged chunk, a codec zarr lacks
            raise VolumeReadError(f"cannot read '{path}' level {levels[chosen]['path']}: "
                                  f"{' '.join(str(err).split())[:200]}") from err
    data = planes[0]
    per = [mm_per(units[i], path, default="micrometer") for i in space]
    if any(not units[i] for i in space):
        notes.append("an axis names no unit: micrometres are assumed (OME-NGFF's usual unit)")
    spacing = [scale[i] * p for i, p in zip(space, per)]
    origin_zyx = [shift[i] * p for i, p in zip(space, per)]
    if len(space) == 2:
        planes = [p[None] for p in planes]
        data, spacing, origin_zyx = planes[0], [spacing[0]] + spacing, [0.0] + origin_zyx
    notes.append("OME-Zarr stores no anatomical orientation: the axes are taken as x, y, z of an axial stack")
    channels = _channels(node, planes) if nc > 1 else []
    if channels:
        notes.append(f"{nc} channels: {', '.join(c.name for c in channels)}, each in its own color")
    return Volume(data=data, spacing=tuple(spacing), origin=np.array(origin_zyx[::-1]),
                  name=str(image.get("name") or os.path.basename(os.path.normpath(path))),
                  meta={"source": "ome-zarr", "notes": notes}, channels=channels)


def _axes(node, image, path: str):
    """(axes as the metadata gives them, their names, units, the indices of the space axes)."""
    first = image["datasets"][0]["path"] if image.get("datasets") else None
    axes = image.get("axes") or ([{"name": n} for n in "tczyx"[-len(node[first].shape):]] if first else [])
    names = [str(a.get("name", a) if isinstance(a, dict) else a).lower() for a in axes]
    units = [str(a.get("unit", "")) if isinstance(a, dict) else "" for a in axes]
    space = [i for i, a in enumerate(axes) if (a.get("type") if isinstance(a, dict) else None) == "space"
             or names[i] in ("z", "y", "x")]
    if len(space) not in (2, 3):
        raise VolumeReadError(f"'{path}' has {len(space)} space axes ({', '.join(names)}); Volumina reads 3D images")
    return axes, names, units, space


def _channels(node, planes) -> list:
    """The channels of an image with their OMERO metadata (label, color, window) where the
    store gives it (``omero.channels``, NGFF 0.4 and 0.5)."""
    attrs = dict(node.attrs)
    attrs = attrs.get("ome", attrs) if isinstance(attrs.get("ome"), dict) else attrs
    omero = attrs.get("omero") if isinstance(attrs.get("omero"), dict) else {}
    described = omero.get("channels") if isinstance(omero.get("channels"), list) else []
    out = []
    for k, plane in enumerate(planes):
        d = described[k] if k < len(described) and isinstance(described[k], dict) else {}
        window = d.get("window") if isinstance(d.get("window"), dict) else {}
        lo, hi = window.get("start"), window.get("end")
        ok = all(isinstance(v, (int, float)) and math.isfinite(v) for v in (lo, hi)) and hi > lo
        name = str(d.get("label") or f"channel {k + 1}")
        out.append(Channel(name if name not in [c.name for c in out] else f"{name} ({k + 1})", plane,
                           color_from_hex(d.get("color", "")), (float(lo), float(hi)) if ok else None))
    return out


def _plain(path, arr, limit, notes) -> Volume:
    if arr.ndim not in (3, 4):
        raise VolumeReadError(f"'{path}' holds a zarr array of shape {arr.shape}; Volumina reads 3D (z, y, x) or 4D "
                              "(t, z, y, x) arrays")
    check_declared(path, arr.shape, arr.dtype.itemsize, limit)
    notes.append("a plain zarr array carries no geometry: 1 mm voxels are assumed")
    return Volume(data=np.asarray(arr[...]), name=os.path.basename(os.path.normpath(path)),
                  meta={"source": "zarr", "notes": notes})


def declared_shape(path: str, max_voxels: int | None = None) -> tuple | None:
    """(z, y, x) of the level :func:`read_ome_zarr` would read, from the metadata alone."""
    node = _open(path)
    if _is_array(node):
        return tuple(node.shape)
    ms = _multiscales(node)
    if not ms:
        return None
    levels = ms[0].get("datasets") or []
    spatial = [a.shape[-3:] for _, a in _finest_first(node, levels, path, range(-3, 0))]
    budget = int(max_voxels or DEFAULT_BUDGET)
    for s in spatial:
        if math.prod(s) <= budget:
            return tuple(s)
    return tuple(spatial[-1]) if spatial else None
