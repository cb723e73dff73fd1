"""The study handle: the one place that reads and writes a study object's Volumina data.

A study is a Blender volume object whose grids Volumina wrote (core/vdb.py). Besides its
registered ``obj.volumina`` properties (dimensions, spacing, value range, preset, opacity
scale), it keeps, as JSON in ID properties: ``volumina_labels`` (label name -> grid name),
``volumina_fields`` (attached derived field -> (min, max)), ``volumina_tree`` (its
multidimensional transfer function) and ``volumina_sample``. Only :class:`Study` touches
those keys. Grids read back from the .vdb are cached per file (path, size, time), so the
renderers, the assessment and the component editor read a file once.
"""
from __future__ import annotations

import json
import os

import bpy
import numpy as np

from ..core import vdb
from ..core.channels import Channel, channel_field, channel_index
from ..core.errors import VoluminaError
from ..core.labels import LABELS_FIELD, LabelAtlas
from ..core.transfer import preset as tf_preset
from ..core.transfer_tree import is_channel_field, is_label_field
from ..core.volume import Volume

_GRIDS_CACHE: dict = {}      # (path, size, mtime) -> read grids; the last few files
_GRIDS_KEEP = 2


def cache_dir() -> str:
    """The OpenVDB cache: ``VOLUMINA_CACHE`` if set, else the extension's user directory
    (a user-writable folder outside the install folder that survives upgrades)."""
    env = os.environ.get("VOLUMINA_CACHE")
    if env:
        try:
            os.makedirs(env, exist_ok=True)
        except OSError as err:
            raise VoluminaError(f"cannot make the grid cache VOLUMINA_CACHE='{env}': {err.strerror}; point "
                                "VOLUMINA_CACHE at a folder you may write to") from err
        return env
    package = __package__.rpartition(".")[0]
    if package.startswith("bl_ext."):
        return bpy.utils.extension_path_user(package, path="cache", create=True)
    # Loaded as a plain package (bpy module scripts, tests): the same place it would have
    # as an extension of the user repository.
    path = bpy.utils.user_resource("EXTENSIONS", path=os.path.join(".user", "user_default", "volumina", "cache"))
    os.makedirs(path, exist_ok=True)
    return path


def read_grids_cached(path: str) -> dict:
    """core.vdb.read_grids of ``path`` ({'grids', 'metadata'}), read once while the file
    is unchanged."""
    st = os.stat(path)
    key = (path, st.st_size, st.st_mtime_ns)
    if key not in _GRIDS_CACHE:
        doc = vdb.read_grids(path)
        while len(_GRIDS_CACHE) >= _GRIDS_KEEP:
            _GRIDS_CACHE.pop(next(iter(_GRIDS_CACHE)))
        _GRIDS_CACHE[key] = doc
    return _GRIDS_CACHE[key]


def dense(grid, shape, dtype=np.float32) -> np.ndarray:
    """A grid read by core.vdb.read_grids as a full (z, y, x) array of the study's shape
    (a vector grid as (z, y, x, 3))."""
    a = grid["array"]
    z0, y0, x0 = grid["origin_index"]
    if a.ndim == 4:        # (3, z, y, x) vectors
        full = np.zeros((*shape, 3), dtype)
        a = np.moveaxis(a, 0, -1)
    else:
        full = np.full(shape, grid["background"], dtype)
    full[z0:z0 + a.shape[0], y0:y0 + a.shape[1], x0:x0 + a.shape[2]] = a
    return full


def is_study(obj) -> bool:
    return obj is not None and obj.type == "VOLUME" and obj.volumina.is_study


def active_study(context):
    """The active object if it is a study, else the scene's first study, else None."""
    obj = context.active_object
    if is_study(obj):
        return obj
    for obj in context.scene.objects:
        if is_study(obj):
            return obj
    return None


class Study:
    """A study object seen through Volumina: its facts, attachments, transfer function and
    grids. Cheap to make; holds nothing but the object."""

    def __init__(self, obj):
        if not is_study(obj):
            raise VoluminaError("this object is not a Volumina study; import one or load a sample first")
        self.obj = obj

    @classmethod
    def active(cls, context) -> Study | None:
        obj = active_study(context)
        return None if obj is None else cls(obj)

    @classmethod
    def require(cls, context) -> Study:
        """The active study, or the error a user sees when there is none."""
        obj = active_study(context)
        if obj is None:
            raise VoluminaError("there is no Volumina study in the scene; import one or load a sample first")
        return cls(obj)

    # --- facts and settings ----------------------------------------------------------
    @property
    def name(self) -> str:
        return self.obj.name

    @property
    def settings(self):
        """The registered properties (``obj.volumina``)."""
        return self.obj.volumina

    @property
    def shape(self) -> tuple:
        """(z, y, x) voxels."""
        nx, ny, nz = self.settings.dims
        return (nz, ny, nx)

    def preset_tf(self, name: str | None = None):
        """The study's preset (or ``name``) as a TransferFunction1D in its values: a preset
        for relative data fitted to the percentile window when the values are not absolute."""
        s = self.settings
        return tf_preset(name or s.preset, None if s.absolute_values else tuple(s.window))

    @property
    def domain(self) -> tuple:
        return (self.settings.value_min, self.settings.value_max)

    def _json(self, key, default):
        raw = self.obj.get(key)
        return default if raw is None else json.loads(raw)

    @property
    def labels(self) -> dict:
        """{label name: grid name} of the segmentation that came with the study."""
        return self._json("volumina_labels", {})

    @labels.setter
    def labels(self, value: dict) -> None:
        self.obj["volumina_labels"] = json.dumps(value)

    def facts(self) -> dict | None:
        """What the cache entry of the study's grids says of it (services/study_object.py
        study_facts), None when the entry keeps no facts or is gone."""
        folder = vdb.entry_of(bpy.path.abspath(self.obj.data.filepath), cache_dir()) if self.obj.data.filepath else None
        entry = vdb.cache_entry(folder) if folder else None
        return entry.get("facts") if entry else None

    @property
    def atlas(self) -> dict | None:
        """The label atlas that came with the study: {'bits': planes, 'table': {number:
        [name, color]}} (core/labels.py), or None."""
        return self._json("volumina_atlas", None)

    @atlas.setter
    def atlas(self, value: dict | None) -> None:
        if value is None:
            self.obj.pop("volumina_atlas", None)
        else:
            self.obj["volumina_atlas"] = json.dumps(value)

    def atlas_table(self) -> dict:
        """{number: LabelEntry} of the atlas (empty without one)."""
        atlas = self.atlas
        return LabelAtlas.table_from_json(atlas["table"]) if atlas else {}

    def label_number(self, field: str) -> int | None:
        """The atlas number a 'label:<key>' field names (a name, 'N' or 'label N'), None
        for a named mask or a key the study does not have."""
        key = field[6:]
        if key in self.labels or not self.atlas:
            return None
        table = self.atlas_table()
        names = {e.name: n for n, e in table.items()}
        text = key[6:] if key.startswith("label ") else key
        if key in names:
            return names[key]
        return int(text) if text.strip().isdigit() and int(text) in table else None

    def label_fields(self, fields) -> dict:
        """{field: (structure index or None for the 'labels' field itself, bit planes)}
        for the atlas fields among ``fields`` (core/labels.py)."""
        atlas = self.atlas
        if not atlas:
            return {}
        numbers = sorted(int(n) for n in atlas["table"])
        out = {}
        for f in fields:
            if f == LABELS_FIELD:
                out[f] = (None, atlas["bits"])
            elif f.startswith("label:"):
                n = self.label_number(f)
                if n is not None:
                    out[f] = (numbers.index(n) + 1, atlas["bits"])
        return out

    def has_label(self, field: str) -> bool:
        """Whether the study has the segmentation field ``field`` (core.transfer_tree.is_label_field)."""
        if field == LABELS_FIELD:
            return bool(self.atlas)
        return field[6:] in self.labels or self.label_number(field) is not None

    @property
    def channels(self) -> list[dict]:
        """The study's channels, each {'name', 'range', 'offset', 'grid'} (core/vdb.py
        channel_facts) with the Channels list's settings {'color' (display sRGB), 'window',
        'visible', 'opacity'} as they are now; empty for a one-value study."""
        facts = self._json("volumina_channels", [])
        items = self.settings.channels
        return [{**f, **({"color": tuple(items[k].color), "window": tuple(items[k].window),
                          "visible": bool(items[k].visible), "opacity": float(items[k].opacity)}
                         if k < len(items) else {})} for k, f in enumerate(facts)]

    @channels.setter
    def channels(self, value: list) -> None:
        """The channels' facts and settings (the settings go to the Channels list, without
        rebuilding the material: classify after)."""
        self.obj["volumina_channels"] = json.dumps([{k: c[k] for k in ("name", "range", "offset", "grid")}
                                                    for c in value])
        s = self.settings
        live, s.channels_live = s.channels_live, False
        try:
            s.channels.clear()
            for c in value:
                item = s.channels.add()
                item.name = c["name"]
                item.color = tuple(c.get("color", (1.0, 1.0, 1.0)))
                item.window = tuple(c.get("window", c["range"]))
                item.opacity = float(c.get("opacity", 0.1))
                item.visible = bool(c.get("visible", True))
        finally:
            s.channels_live = live

    @property
    def true_color(self) -> bool:
        """Whether the channels are a color image's red, green and blue."""
        return bool(self.obj.get("volumina_true_color", False))

    @true_color.setter
    def true_color(self, value: bool) -> None:
        self.obj["volumina_true_color"] = bool(value)

    @property
    def background(self) -> tuple | None:
        """A color study's background color in stored values (R, G, B), as picked; None:
        the color around the subject (core/channels.py border_color)."""
        value = self._json("volumina_background", None)
        return None if value is None else tuple(value)

    @background.setter
    def background(self, value) -> None:
        self.obj["volumina_background"] = json.dumps(None if value is None else [float(v) for v in value])

    def offsets(self) -> dict:
        """Field -> what to add to its grid's values (they are stored relative to their
        minimum: core/vdb.py)."""
        return {"scalar": self.settings.value_offset,
                **{channel_field(k): c["offset"] for k, c in enumerate(self.channels)}}

    @property
    def fields(self) -> dict:
        """{derived field: (min, max)} attached as grids."""
        return {k: tuple(v) for k, v in self._json("volumina_fields", {}).items()}

    @fields.setter
    def fields(self, value: dict) -> None:
        self.obj["volumina_fields"] = json.dumps(value)

    @property
    def tree(self) -> dict | None:
        """The stored multidimensional transfer function (None: the 1D preset renders)."""
        return self._json("volumina_tree", None)

    @tree.setter
    def tree(self, value: dict | None) -> None:
        if value is None:
            self.obj.pop("volumina_tree", None)
        else:
            self.obj["volumina_tree"] = json.dumps(value)

    @property
    def sample(self) -> str | None:
        return self.obj.get("volumina_sample")

    @sample.setter
    def sample(self, value: str) -> None:
        self.obj["volumina_sample"] = value

    def ranges(self) -> dict:
        """{field: (min, max)} of every field a transfer function may read ('scalar',
        attached fields, labels)."""
        out = {"scalar": self.domain, **self.fields}
        out.update({f"label:{n}": (0.0, 1.0) for n in self.labels})
        table = self.atlas_table()
        out.update({f"label:{e.name}": (0.0, 1.0) for e in table.values()})
        if table:
            out[LABELS_FIELD] = (0.0, float(len(table)))
        out.update({channel_field(k): tuple(c["range"]) for k, c in enumerate(self.channels)})
        return out

    def grid_names(self) -> dict:
        """Field name -> grid name for the fields whose grid is not named like the field."""
        return {"scalar": "value", **{f"label:{n}": g for n, g in self.labels.items()},
                **{channel_field(k): c["grid"] for k, c in enumerate(self.channels)}}

    @property
    def material(self):
        mats = self.obj.data.materials
        return mats[0] if mats else None

    @material.setter
    def material(self, mat) -> None:
        mats = self.obj.data.materials
        if mats:
            mats[0] = mat
        else:
            mats.append(mat)

    @property
    def units_per_mm(self) -> float:
        """The object's current world scale: Blender units per grid millimetre."""
        scale = np.array(self.obj.matrix_world.to_scale())
        if np.ptp(scale) > 1e-6 * np.max(np.abs(scale)):
            raise VoluminaError("the study object is scaled unevenly; Volumina needs a uniform scale "
                                "(apply or reset it)")
        return float(scale[0])

    # --- grids -------------------------------------------------------------------------
    def frame_files(self) -> list[str]:
        """The study's .vdb files: one, or one per frame of a sequence (stem_0001.vdb, ...)."""
        data = self.obj.data
        first = bpy.path.abspath(data.filepath)
        if not data.is_sequence:
            return [first]
        head, tail = first[:-len("0001.vdb")], first[-len("0001.vdb"):]
        if not tail.startswith("0001"):
            raise VoluminaError(f"the sequence's first file {first} is not numbered _0001.vdb")
        return [f"{head}{t + 1:04d}.vdb" for t in range(self.settings.frames)]

    def frame_at(self, scene) -> int:
        """The 0-based frame of the study that Blender shows at the scene's current frame
        (its volume sequence starts at scene frame 1 and repeats), so Volumina's engines
        render the frame Cycles and EEVEE render."""
        n = len(self.frame_files())
        if n == 1:
            return 0
        return (int(scene.frame_current) - int(self.obj.data.frame_start)) % n

    def grids(self, frame: int = 0) -> dict:
        """The grids of frame ``frame`` (0-based), read once per file."""
        files = self.frame_files()
        if not 0 <= frame < len(files):
            raise VoluminaError(f"the study has {len(files)} frame(s); there is no frame {frame + 1}")
        try:
            grids = read_grids_cached(files[frame])["grids"]
        except OSError as err:
            raise VoluminaError(f"cannot read the study's grids {files[frame]}: {err.strerror}; "
                                "import the study again") from err
        if "value" not in grids:
            raise VoluminaError(f"{files[frame]} has no 'value' grid; import the study with Volumina")
        return grids

    def volume(self, frame: int = 0) -> Volume:
        """One frame's values and geometry, read back from its 'value' grid."""
        grids = self.grids(frame)
        g = grids["value"]
        labels = {name: (dense(grids[grid], self.shape) > 0.5).astype(np.uint8)
                  for name, grid in self.labels.items() if grid in grids}
        to_world = g["index_to_world"]
        origin = to_world((0.0, 0.0, 0.0))
        axes = np.array([to_world(e) for e in np.eye(3)]) - origin   # rows: z, y, x steps
        spacing = np.linalg.norm(axes, axis=1)
        s = self.settings
        data = dense(g, self.shape)
        data += np.float32(s.value_offset)                             # stored relative to the minimum
        atlas = self.atlas
        if atlas:
            planes = [dense(grids[f"{vdb.LABEL_BIT}{k}"], self.shape) for k in range(atlas["bits"])]
            atlas = LabelAtlas.from_planes(planes, LabelAtlas.table_from_json(atlas["table"]))
        channels = [Channel(c["name"], data if c["grid"] == "value" else self.channel_array(grids, c),
                            tuple(c["color"]), tuple(c["window"])) for c in self.channels]
        return Volume(data=data, spacing=tuple(spacing), origin=origin,
                      direction=(axes / spacing[:, None]).T, modality=s.modality, unit=s.unit,
                      name=self.name, labels=labels, atlas=atlas, channels=channels, true_color=self.true_color)

    def channel_array(self, grids: dict, channel: dict) -> np.ndarray:
        """A channel's values (z, y, x) from its grid (stored relative to its minimum)."""
        if channel["grid"] not in grids:
            raise VoluminaError(f"the study's grids hold no '{channel['grid']}' for channel '{channel['name']}'; "
                                "import the study again")
        return dense(grids[channel["grid"]], self.shape) + np.float32(channel["offset"])

    def time_series(self) -> Volume:
        """Every frame (t, z, y, x) with the first frame's geometry and labels."""
        frames = [self.volume(t) for t in range(len(self.frame_files()))]
        v0 = frames[0]
        if len(frames) == 1:
            return v0
        return Volume(data=np.stack([f.data for f in frames]), spacing=v0.spacing, origin=v0.origin,
                      direction=v0.direction, modality=v0.modality, unit=v0.unit, name=v0.name,
                      labels=v0.labels, atlas=v0.atlas)

    def field_arrays(self, names, frame: int = 0) -> dict:
        """{name: (z, y, x) array} of attached derived fields (labels and 'scalar' are
        the volume's own)."""
        grids = self.grids(frame)
        out = {}
        for name in names:
            if name == "scalar" or is_label_field(name):
                continue
            if is_channel_field(name):
                k = channel_index(name)
                if k >= len(self.channels):
                    raise VoluminaError(f"the transfer function reads {name}, and the study has "
                                        f"{len(self.channels)} channel(s)")
                c = self.channels[k]
                out[name] = (dense(grids["value"], self.shape) + np.float32(self.settings.value_offset)
                             if c["grid"] == "value" else self.channel_array(grids, c))
                continue
            if name not in grids:
                raise VoluminaError(f"the field '{name}' is not attached to this study; compute it first")
            out[name] = dense(grids[name], self.shape)
        return out

    def preclassified_arrays(self, frame: int = 0):
        """(color (z, y, x, 3), extinction per mm (z, y, x)) baked by pre-classification."""
        grids = self.grids(frame)
        if "pre_color" not in grids or "pre_sigma" not in grids:
            raise VoluminaError("this pre-classified study lacks its 'pre_color'/'pre_sigma' grids; "
                                "classify it again")
        return dense(grids["pre_color"], self.shape), dense(grids["pre_sigma"], self.shape)

    def repoint(self, path: str) -> None:
        """Point the study at a newly written .vdb; if Blender cannot load it, go back."""
        data = self.obj.data
        old = data.filepath
        data.filepath = path
        data.grids.load()
        if not data.grids.is_loaded:
            message = data.grids.error_message
            data.filepath = old
            data.grids.load()
            raise VoluminaError(f"Blender could not load the new grids: {message}")
