"""A study's Blender object, made from a cache entry: its grids, the facts the render and
the panels need (name, modality, value scale, geometry, notes) and its pictures
(thumbnail, histogram), all kept with the entry, so that a study read once is added again
without reading a voxel of its source (ingest.py's warm road).

``study_facts`` says what a freshly read study is; ``create_study_object`` writes it into
the cache (core/vdb.py) with those facts and makes the object; ``object_from_manifest``
makes the object from any entry, fresh or warm.
"""
from __future__ import annotations

import os

import bpy
import numpy as np

from ..core import vdb
from ..core.assess.draw import histogram_picture
from ..core.channels import default_opacity, mixture_tree, true_color_tree
from ..core.colour_science import colour
from ..core.derived import compute_fields
from ..core.errors import VoluminaError
from ..core.labels import LabelAtlas, default_color
from ..core.thumbnail import study_thumbnail
from ..core.transfer import default_preset
from ..core.transfer import preset as tf_preset
from ..core.transfer_tree import FIELDS
from ..core.value_scale import DENSITY_MODALITIES, value_scale
from ..shaders.tree_material import build_tree_material
from ..shaders.volume_material import MATERIAL_LUT_SIZE, build_volume_material
from . import previews
from .blender_data import Made, progress_reporter
from .study import Study, cache_dir, is_study

THUMBNAIL_PIXELS = 96


def ambient_of(tf) -> float:
    """The emission term of the volume material for a preset (its shading's ambient)."""
    return 0.25 if not tf.shading else 2.5 * tf.shading.get("ambient", 0.1)


def study_facts(volume, original=None) -> dict:
    """What a study is, for its object, panel and summary, in JSON (the cache keeps it),
    and its pictures ({'thumbnail', 'histogram'}: (h, w, 4) float32) under 'pictures'."""
    scale = value_scale(volume.data, volume.modality, volume.unit, volume.true_color)
    data = volume.data[0] if volume.is_time_series else volume.data
    step = max(1, round((data.size / 2_000_000) ** (1 / 3)))        # a few million voxels are plenty
    sample = data[::step, ::step, ::step]
    lo, hi = float(volume.data.min()), float(volume.data.max())
    return {"name": volume.name, "source": volume.meta.get("source", ""), "modality": scale.modality,
            "unit": scale.unit, "absolute": bool(scale.absolute), "window": [float(w) for w in scale.window],
            "shape": list(volume.shape), "spacing": list(volume.spacing),
            "original": list(original if original is not None else volume.shape),
            "magnified": float(volume.meta.get("magnified", 1.0)), "constant": lo == hi, "minimum": lo,
            "downsampled": volume.meta.get("downsampled"), "notes": list(volume.meta.get("notes", [])),
            "table_removed": volume.meta.get("table_removed"),
            "structures": 0 if volume.atlas is None else len(volume.atlas.table),
            "channels": len(volume.channels),
            "pictures": {"histogram": histogram_picture(sample, float(sample.min()), float(sample.max()), 256, 40),
                         "thumbnail": study_thumbnail(volume, THUMBNAIL_PIXELS),
                         **{f"histogram_channel_{k}": _channel_histogram(c.data, step)
                            for k, c in enumerate(volume.channels)}}}


def _channel_histogram(data, step: int):
    frame = data[0] if data.ndim == 4 else data
    sample = frame[::step, ::step, ::step]
    return histogram_picture(sample, float(sample.min()), float(sample.max()), 256, 40)


def create_study_object(context, volume, preset: str | None = None, opacity_scale: float = 1.0,
                        mm_to_units: float = 0.001, source_key: str | None = None, original=None):
    """Write (or reuse) the study's grids with its facts and add a volume object with its
    material to the active collection; ``preset`` None chooses by the values (CT bone for
    Hounsfield units, else MR default on the study's window); ``source_key`` (ingest.py)
    remembers which source files made the entry. On any failure every datablock made here
    is removed again."""
    facts = study_facts(volume, original)
    _preset_for(facts, preset)                     # a bad preset fails before anything is written
    # a color study's distance to its background comes with it: its classification cuts by it
    extra = compute_fields(volume, ["color_distance"]) if volume.true_color else None
    wm = context.window_manager
    wm.progress_begin(0.0, 1.0)
    try:
        manifest = vdb.cached_study(volume, cache_dir(), progress=progress_reporter(wm), facts=facts, extra=extra)
    finally:
        wm.progress_end()
    if source_key:
        vdb.remember_source(cache_dir(), source_key, manifest["key"])
    return object_from_manifest(context, manifest, preset, opacity_scale, mm_to_units)


def _preset_for(facts, preset):
    preset = preset or default_preset(facts["absolute"])
    return preset, tf_preset(preset, None if facts["absolute"] else tuple(facts["window"]))


def object_from_manifest(context, manifest: dict, preset: str | None = None, opacity_scale: float = 1.0,
                         mm_to_units: float = 0.001):
    """The study object of a cache entry (core/vdb.py cached_study's manifest, with its
    facts), linked to the active collection; its panel pictures set."""
    facts = manifest["facts"]
    preset, tf = _preset_for(facts, preset)
    if not mm_to_units > 0:
        raise VoluminaError("units per mm must be positive")
    with Made() as made:
        data = bpy.data.volumes.new(facts["name"])
        made.append(data)
        data.filepath = manifest["files"][0]
        # Density and step size in object space: the object's units are the grid's
        # millimetres, so extinction stays per mm whatever the scene scale.
        data.render.space = "OBJECT"
        # No clipping: the grids are sparse already (background voxels are inactive), and
        # any clipping makes Cycles deep-copy the whole grid before its NanoVDB conversion
        # (another ~4 bytes per active voxel at the render's peak).
        data.render.clipping = 0.0
        data.grids.load()  # checks the first file; a sequence's frames load per scene frame
        if not data.grids.is_loaded and manifest.get("cached"):
            # damaged inside, where the cache's checks do not look; Blender remembers the
            # failed read of this path until it quits, so the next run builds it again
            vdb.discard_entry(os.path.dirname(manifest["files"][0]))
            raise VoluminaError("the cached grids of this study were damaged and are removed; run again "
                                "to build them anew")
        if not data.grids.is_loaded or "value" not in {g.name for g in data.grids}:
            raise VoluminaError(f"Blender could not load the written grids: "
                                f"{data.grids.error_message or 'no value grid'}")
        if len(manifest["files"]) > 1:
            data.is_sequence = True
            data.frame_start = 1   # scene frame f shows file _000f
            data.frame_duration = len(manifest["files"])
            data.sequence_mode = "REPEAT"
        obj = bpy.data.objects.new(facts["name"], data)
        made.append(obj)
        obj.scale = (mm_to_units,) * 3
        s = obj.volumina
        s.is_study = True
        s.source = facts["source"]
        s.modality, s.unit = facts["modality"], facts["unit"]
        s.absolute_values, s.window = facts["absolute"], facts["window"]
        s.dims = tuple(reversed(facts["shape"]))
        s.frames = len(manifest["files"])
        s.spacing = tuple(reversed(facts["spacing"]))
        s.value_min, s.value_max = manifest["domain"]
        s.value_offset = manifest["value_offset"]
        s.mm_to_units = mm_to_units
        s.surface_iso = 300.0 if facts["unit"] == "HU" else float(sum(facts["window"]) / 2)
        s.length_scale = facts["magnified"]
        study = Study(obj)
        study.labels = manifest.get("labels", {})
        study.atlas = manifest.get("atlas")
        extent = max(n * sp for n, sp in zip(facts["shape"], facts["spacing"]))
        study.channels = [{**c, "visible": True, "opacity": default_opacity(extent)}
                          for c in manifest.get("channels", [])]
        study.true_color = bool(manifest.get("true_color"))
        study.fields = {k: tuple(v) for k, v in (manifest.get("ranges") or {}).items() if k in FIELDS}
        s.preset = preset              # no material yet, so these updates rebuild nothing
        s.opacity_scale = opacity_scale
        lo, hi = manifest["domain"]
        if study.channels:             # (a tree of its channels, not the 1D preset)
            made += classify_channels(study, opacity_scale)
            s.channels_live = True
        else:
            mat = build_volume_material(f"Volumina {obj.name}", tf.lut(MATERIAL_LUT_SIZE, (lo, hi)),
                                        opacity_scale, ambient_of(tf), value_span=hi - lo)
            made.append(mat)
            made.append(mat.node_tree.nodes["Transfer function"].image)
            data.materials.append(mat)
        context.collection.objects.link(obj)
    set_study_pictures(obj.name, manifest)
    return obj


def channels_tree(study: Study) -> dict:
    """The classification of a study's channels as its Channels list sets them: the
    channels' mixture (fluorescence), or the voxels' own colors cut at the background (a
    color study), core/channels.py."""
    if study.true_color:
        hi = max(c["range"][1] for c in study.channels[:3])
        top = 255.0 if hi <= 255 else 65535.0 if hi <= 65535 else float(hi)
        lo, up = study.settings.window
        return true_color_tree((lo, lo + 0.25 * (up - lo)), "color_distance" in study.fields, (0.0, top))
    return mixture_tree(study.channels)


def classify_channels(study: Study, opacity_scale: float) -> list:
    """The study's material becomes its channels' classification (channels_tree) in one
    tree material (shaders/tree_material.py), the same in every engine. Returns what it made
    (the material and its tables)."""
    tree = channels_tree(study)
    mat = build_tree_material(f"Volumina tree {study.name}", tree, study.ranges(), opacity_scale,
                              grid_names=study.grid_names(), study=study.obj, offsets=study.offsets())
    study.material = mat
    study.tree = tree
    return [mat] + [n.image for n in mat.node_tree.nodes if n.bl_idname == "ShaderNodeTexImage" and n.image]


def summary_of(obj, facts: dict) -> str:
    """The import's one line: the voxels, what fitting them did, the values' scale, the
    structures and every note the readers made."""
    shape, original = tuple(facts["shape"]), tuple(facts["original"])
    note = f"; {facts['downsampled']}" if facts.get("downsampled") else (
        "" if shape == original else f", resampled from {original[::-1]}")
    s = obj.volumina
    if facts["constant"]:
        note += f"; every voxel is {facts['minimum']:g}, so pictures of it show no structure"
    if not s.absolute_values:
        window = "window above the noise" if s.modality in DENSITY_MODALITIES else "percentile window"
        note += (f"; {s.modality or 'no modality'}: presets fit its values' {window} "
                 f"({s.window[0]:g} to {s.window[1]:g})")
    if facts["structures"]:
        note += f"; {facts['structures']} labelled structures"
    for said in facts["notes"]:        # what the readers assumed or decided
        note += f"; {said}"
    return f"{obj.name} {shape[::-1]} voxels{note}"


def select_only(context, obj) -> None:
    """Make ``obj`` the one selected and active object."""
    for other in context.view_layer.objects:
        if other is not None:          # (objects removed a moment ago, until the next update)
            other.select_set(False)
    obj.select_set(True)
    context.view_layer.objects.active = obj


def study_histogram_name(name: str) -> str:
    """The preview (services/previews.py) holding study ``name``'s histogram."""
    return f"study histogram:{name}"


def channel_histogram_name(name: str, index: int) -> str:
    """The preview holding the histogram of study ``name``'s channel ``index`` (from 0)."""
    return f"study histogram:{name}:channel {index}"


def study_thumbnail_name(name: str) -> str:
    """The preview holding study ``name``'s thumbnail (core/thumbnail.py)."""
    return f"study thumbnail:{name}"


def set_study_pictures(name: str, manifest: dict) -> None:
    """The Study panel's pictures of a study from its cache entry: the histogram of its
    values over their range (log-scaled), its thumbnail (a maximum-intensity projection,
    core/thumbnail.py) and its structures' color swatches."""
    pictures = manifest.get("pictures") or {}
    if "histogram" in pictures:
        previews.set_picture(study_histogram_name(name), pictures["histogram"])
    if "thumbnail" in pictures:
        previews.set_picture(study_thumbnail_name(name), pictures["thumbnail"])
    for key, picture in pictures.items():
        if key.startswith("histogram_channel_"):
            previews.set_picture(channel_histogram_name(name, int(key.rsplit("_", 1)[1])), picture)
    atlas = manifest.get("atlas")
    if atlas:
        for n, e in LabelAtlas.table_from_json(atlas["table"]).items():
            set_swatch(e.color if e.color is not None else default_color(n))


def swatch_name(rgb) -> str:
    """The preview of a structure color's swatch (one per color, shared by studies)."""
    return "swatch:" + "".join(f"{int(round(min(max(c, 0.0), 1.0) * 255)):02x}" for c in rgb)


def set_swatch(rgb) -> None:
    """A small square of the linear RGB ``rgb`` as the display shows it (sRGB-encoded, as
    Blender's Standard view transform shows the renders)."""
    name = swatch_name(rgb)
    if previews.icon(name) is None:
        srgb = colour.cctf_encoding(np.clip(np.asarray(rgb, float), 0.0, 1.0), "sRGB")
        square = np.ones((16, 16, 4), np.float32)
        square[..., :3] = srgb
        previews.set_picture(name, square)


def restore_study_pictures(scene) -> list:
    """The studies of ``scene`` whose panel pictures are missing (a file was just opened:
    previews live in memory only). Each call to the returned list's functions remakes one
    study's, from its cache entry where it keeps them, else from its grids; a study whose
    grids cannot be read keeps none (its panel says nothing more than before)."""
    def remake(obj):
        def step():
            try:
                study = Study(obj)
                folder = vdb.entry_of(bpy.path.abspath(study.obj.data.filepath), cache_dir())
                entry = vdb.cache_entry(folder) if folder else None
                if entry is None or not entry.get("pictures"):
                    volume = study.volume()
                    entry = {**(entry or {}), "pictures": study_facts(volume)["pictures"],
                             "atlas": study.atlas}
                set_study_pictures(obj.name, entry)
            except (VoluminaError, OSError, ReferenceError):
                return      # its grids are gone or unreadable: no picture, as the docstring says
        return step
    return [remake(o) for o in scene.objects
            if is_study(o) and previews.icon(study_thumbnail_name(o.name)) is None]
