"""Bringing a study into Blender: read it (core/io), fit it to the voxel budget, write its
grids into the content-keyed cache and add a volume object with its material. The import
operator, the sample operator and the command line all come here."""
from __future__ import annotations

import math
import os
from dataclasses import dataclass

import bpy
import numpy as np

from ..core import vdb
from ..core.assess.draw import histogram_picture
from ..core.colour_science import colour
from ..core.errors import VoluminaError
from ..core.io import attach_label_map, read_volume
from ..core.io.limits import DEFAULT_BUDGET
from ..core.io.read import declared_shape, study_format
from ..core.io.samples import load_sample as read_sample
from ..core.resample import budget_shape, fit_to_budget, resample_isotropic
from ..core.thumbnail import study_thumbnail
from ..core.transfer import default_preset
from ..core.transfer import preset as tf_preset
from ..core.value_scale import DENSITY_MODALITIES, value_scale
from ..core.volume import display_magnification, magnified, true_length
from ..shaders.volume_material import MATERIAL_LUT_SIZE, build_volume_material
from . import previews
from .blender_data import Made, progress, progress_reporter
from .study import Study, cache_dir, is_study

MIN_BUDGET = 8 ** 3
MAX_VOXEL_ASPECT = 1000      # a voxel's longest side over its shortest (thick MR slices: ~50)


def check_budget(max_voxels: int) -> None:
    """A voxel budget a study can be rendered at (refused, never clamped)."""
    if not MIN_BUDGET <= int(max_voxels) <= 4096 ** 3:
        raise VoluminaError(f"the voxel budget {max_voxels} is out of range ({MIN_BUDGET} to {4096 ** 3}); "
                            f"the default is {DEFAULT_BUDGET} (256^3)")


def check_voxel_shape(spacing) -> None:
    """Voxels far longer than wide come from a wrong spacing, and render as a needle no
    camera ray meets: refuse them with what to check."""
    lo, hi = min(spacing), max(spacing)
    if hi > MAX_VOXEL_ASPECT * lo:
        raise VoluminaError(f"voxel spacing {tuple(round(float(v), 6) for v in spacing[::-1])} mm (x, y, z) is "
                            f"{hi / lo:.3g} times longer one way than another (at most {MAX_VOXEL_ASPECT}); check "
                            "the spacing the file or --spacing gives")


@dataclass
class ImportOptions:
    """How a study is read and fitted; the import dialog and the CLI fill the same fields."""
    preset: str | None = None          # None: by the values (core.transfer.default_preset)
    max_voxels: int = DEFAULT_BUDGET
    resample_filter: str = "tent"
    isotropic: bool = False
    series_uid: str | None = None
    raw_shape: tuple | None = None
    raw_dtype: str = "int16"
    spacing: tuple | None = None       # raw and .npy files
    label_map: str | None = None       # a segmentation (core/io/labels.py SEGMENTATION_FORMATS)
    label_names: str | None = None     # its names/colors table (default: its own, or found beside it)


def ambient_of(tf) -> float:
    """The emission term of the volume material for a preset (its shading's ambient)."""
    return 0.25 if not tf.shading else 2.5 * tf.shading.get("ambient", 0.1)


def create_study_object(context, volume, preset: str | None = None, opacity_scale: float = 1.0,
                        mm_to_units: float = 0.001):
    """Write (or reuse) the study's grids and add a volume object with its material to the
    active collection; ``preset`` None chooses by the values (CT bone for Hounsfield units,
    else MR default on the study's window). On any failure every datablock made here is
    removed again."""
    scale = value_scale(volume.data, volume.modality, volume.unit)
    preset = preset or default_preset(scale.absolute)
    tf = tf_preset(preset, None if scale.absolute else scale.window)  # fails before anything is made
    if not mm_to_units > 0:
        raise VoluminaError("units per mm must be positive")
    wm = context.window_manager
    wm.progress_begin(0.0, 1.0)
    try:
        with Made() as made:
            manifest = vdb.cached_study(volume, cache_dir(), progress=progress_reporter(wm))
            data = bpy.data.volumes.new(volume.name)
            made.append(data)
            data.filepath = manifest["files"][0]
            # Density and step size in object space: the object's units are the grid's
            # millimetres, so extinction stays per mm whatever the scene scale.
            data.render.space = "OBJECT"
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
            obj = bpy.data.objects.new(volume.name, data)
            made.append(obj)
            obj.scale = (mm_to_units,) * 3
            s = obj.volumina
            s.is_study = True
            s.source = volume.meta.get("source", "")
            s.modality, s.unit = scale.modality, scale.unit
            s.absolute_values, s.window = scale.absolute, scale.window
            s.dims = tuple(reversed(volume.shape))
            s.frames = len(manifest["files"])
            s.spacing = tuple(reversed(volume.spacing))
            s.value_min, s.value_max = manifest["domain"]
            s.value_offset = manifest["value_offset"]
            s.mm_to_units = mm_to_units
            s.length_scale = float(volume.meta.get("magnified", 1.0))
            study = Study(obj)
            study.labels = manifest.get("labels", {})
            study.atlas = manifest.get("atlas")
            s.preset = preset              # no material yet, so these updates rebuild nothing
            s.opacity_scale = opacity_scale
            lo, hi = manifest["domain"]
            mat = build_volume_material(f"Volumina {obj.name}", tf.lut(MATERIAL_LUT_SIZE, (lo, hi)),
                                        opacity_scale, ambient_of(tf), value_span=hi - lo)
            made.append(mat)
            made.append(mat.node_tree.nodes["Transfer function"].image)
            data.materials.append(mat)
            context.collection.objects.link(obj)
            return obj
    finally:
        wm.progress_end()


def fit_for_import(volume, options: ImportOptions):
    """The core half of an import (NumPy only, no Blender data: safe in a worker thread):
    the voxel shape checked, isotropic resampling, the voxel budget. Returns (volume,
    its shape as read)."""
    original = volume.shape
    check_voxel_shape(volume.spacing)
    factor = display_magnification(volume)
    if factor > 1.0:
        volume = magnified(volume, factor)
        volume.meta.setdefault("notes", []).append(
            f"the study is {true_length(max(n * s for n, s in zip(volume.shape, volume.spacing)) / factor)} across: "
            f"it is shown {factor:.0e} times enlarged in the scene (scale bars and the panel give true lengths)")
    if options.isotropic and len(set(volume.spacing)) > 1:
        volume = resample_isotropic(volume, filter=options.resample_filter, max_voxels=options.max_voxels)
    return fit_to_budget(volume, options.max_voxels, options.resample_filter), original


def read_for_import(path: str, options: ImportOptions, progress=None):
    """Read the study at ``path`` with its optional label map and fit it (the core half of
    import_study; ``progress(fraction, what)`` may raise to cancel). Returns (volume, its
    shape as read)."""
    if not path:
        raise VoluminaError("choose a study file or a DICOM folder")
    check_budget(options.max_voxels)
    volume = read_volume(path, series_uid=options.series_uid or None, raw_shape=options.raw_shape,
                         raw_dtype=options.raw_dtype, progress=progress, spacing=options.spacing,
                         max_voxels=options.max_voxels)
    if options.label_map:
        attach_label_map(volume, options.label_map, options.label_names)
    return fit_for_import(volume, options)


def add_study(context, volume, options: ImportOptions, original=None):
    """The Blender half of an import: the study object (its grids written), selected and
    active. Returns (object, a one-line summary)."""
    original = volume.shape if original is None else original
    obj = create_study_object(context, volume, preset=options.preset)
    set_study_pictures(obj.name, volume)
    for other in context.view_layer.objects:
        if other is not None:          # (objects removed a moment ago, until the next update)
            other.select_set(False)
    obj.select_set(True)
    context.view_layer.objects.active = obj
    note = "" if volume.shape == original else f", resampled from {original[::-1]}"
    s = obj.volumina
    lo = float(volume.data.min())
    if lo == float(volume.data.max()):
        note += f"; every voxel is {lo:g}, so pictures of it show no structure"
    if not s.absolute_values:
        window = "window above the noise" if s.modality in DENSITY_MODALITIES else "percentile window"
        note += (f"; {s.modality or 'no modality'}: presets fit its values' {window} "
                 f"({s.window[0]:g} to {s.window[1]:g})")
    if volume.atlas is not None:
        note += f"; {len(volume.atlas.table)} labelled structures"
    for said in volume.meta.get("notes", []):        # what the readers assumed or decided
        note += f"; {said}"
    return obj, f"{obj.name} {volume.shape[::-1]} voxels{note}"


def study_histogram_name(name: str) -> str:
    """The preview (services/previews.py) holding study ``name``'s histogram."""
    return f"study histogram:{name}"


def study_thumbnail_name(name: str) -> str:
    """The preview holding study ``name``'s thumbnail (core/thumbnail.py)."""
    return f"study thumbnail:{name}"


THUMBNAIL_PIXELS = 96


def set_study_pictures(name: str, volume) -> None:
    """The Study panel's pictures of a study: the histogram of its values over their range
    (log-scaled) and its thumbnail (a maximum-intensity projection, core/thumbnail.py)."""
    data = volume.data[0] if volume.is_time_series else volume.data
    step = max(1, round((data.size / 2_000_000) ** (1 / 3)))        # a few million voxels are plenty
    sample = data[::step, ::step, ::step]
    previews.set_picture(study_histogram_name(name),
                         histogram_picture(sample, float(sample.min()), float(sample.max()), 256, 40))
    previews.set_picture(study_thumbnail_name(name), study_thumbnail(volume, THUMBNAIL_PIXELS))
    if volume.atlas is not None:
        for rgb in volume.atlas.colors():
            set_swatch(rgb)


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


def import_summary(path: str, options: ImportOptions) -> str:
    """One line for the import dialog: the voxels the chosen file declares, their memory as
    float32, and the grid they become within the voxel budget; or what is known before
    reading (a DICOM series or InVesalius project is measured when it is read)."""
    fmt = study_format(path) if path else ""
    if not path or not os.path.exists(path):
        return "Choose a study file or DICOM folder"
    shape = tuple(options.raw_shape) if fmt == "raw" and options.raw_shape else declared_shape(
        path, options.max_voxels)
    if shape is None:
        return {"dicom": "DICOM: the series is measured as it is read",
                "inv3": "InVesalius project: measured as it is read",
                "tiff": "TIFF: measured as it is read",
                "image-stack": "Image stack: its slices are measured as they are read",
                "raw": "Raw file: give its shape, data type and spacing"}.get(fmt, "The header could not be read")
    frames, spatial = (shape[0], shape[1:]) if len(shape) == 4 else (1, shape)
    voxels = math.prod(spatial)
    text = " x ".join(map(str, spatial[::-1])) + " voxels" + (f", {frames} frames" if frames > 1 else "")
    text += f" ({voxels * frames * 4 / 2**20:.0f} MB as float32)"
    kept = budget_shape(spatial, options.max_voxels)
    if kept != tuple(spatial):
        text += " -> " + " x ".join(map(str, kept[::-1])) + " within the voxel budget"
    return text


def import_study(context, path: str, options: ImportOptions | None = None):
    """Read the study at ``path`` (a DICOM file or folder, NIfTI, NRRD, InVesalius, NumPy
    or raw) with its optional label map and add it. Returns (object, summary). (The UI's
    import runs read_for_import in a worker thread and add_study after it: the same two.)"""
    options = options or ImportOptions()
    with progress(context.window_manager) as report:
        volume, original = read_for_import(path, options, report)
    return add_study(context, volume, options, original)


def load_sample(context, name: str = "ct-head", phantom_size: int = 128, options: ImportOptions | None = None):
    """Add a sample study: the CT head when installed, else the phantom. Returns
    (object, summary)."""
    options = options or ImportOptions()
    volume, original = fit_for_import(read_sample(name, phantom_size), options)
    obj, summary = add_study(context, volume, options, original)
    Study(obj).sample = volume.meta["sample"]
    return obj, summary


def restore_study_pictures(scene) -> list:
    """The studies of ``scene`` whose panel pictures are missing (a file was just opened:
    previews live in memory only). Each call to the returned list's functions remakes one
    study's from its grids; a study whose grids cannot be read keeps none (its panel says
    nothing more than before)."""
    def remake(obj):
        def step():
            try:
                set_study_pictures(obj.name, Study(obj).volume())
            except (VoluminaError, OSError, ReferenceError):
                return      # its grids are gone or unreadable: no picture, as the docstring says
        return step
    return [remake(o) for o in scene.objects
            if is_study(o) and previews.icon(study_thumbnail_name(o.name)) is None]
