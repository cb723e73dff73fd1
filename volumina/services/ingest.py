"""Bringing a study into Blender: read it (core/io), fit it to the voxel budget, write its
grids into the content-keyed cache and add a volume object with its material. The import
operator, the sample operator and the command line all come here."""
from __future__ import annotations

import hashlib
import json
import math
import os
import threading
from dataclasses import dataclass, replace

from ..core import vdb
from ..core.body_mask import without_table
from ..core.engines import voxel_budget
from ..core.errors import VoluminaError
from ..core.io import attach_label_map, read_volume
from ..core.io.limits import DEFAULT_BUDGET
from ..core.io.quiet import quiet_libraries
from ..core.io.read import declared_shape, study_format
from ..core.io.samples import load_sample as read_sample
from ..core.io.streams import open_stream
from ..core.resample import budget_shape, fit_to_budget, resample_isotropic, stream_to_shape
from ..core.volume import display_magnification, magnified, true_length
from ..shaders.gpu_common import gpu_grid_limit
from .blender_data import give_memory_back, progress
from .study import Study, cache_dir
from .study_object import create_study_object, object_from_manifest, select_only, summary_of

MIN_BUDGET = 8 ** 3
MAX_VOXEL_ASPECT = 1000      # a voxel's longest side over its shortest (thick MR slices: ~50)


def check_budget(max_voxels: int | None) -> None:
    """A voxel budget a study can be rendered at (refused, never clamped); None is the
    engine's own (core/engines.py voxel_budget)."""
    if max_voxels and not MIN_BUDGET <= int(max_voxels) <= 4096 ** 3:
        raise VoluminaError(f"the voxel budget {max_voxels} is out of range ({MIN_BUDGET} to {4096 ** 3}); "
                            "leave it out for the engine's own (by this computer's memory)")


def budget_of(options) -> tuple[int, int | None, str]:
    """(voxels, voxels along an axis or None, why) the import fits a study into: the given
    budget, else the engine's (core/engines.py), for the GPU engine what this GPU was found
    to take (ImportOptions.gpu_limit)."""
    if options.max_voxels:
        return int(options.max_voxels), None, f"the voxel budget is {int(options.max_voxels):,} (--max-voxels)"
    budget, axis, why = voxel_budget(options.engine)
    if options.engine == "volumina-gpu" and options.gpu_limit:
        return int(options.gpu_limit[0]), axis, options.gpu_limit[1]
    return budget, axis, why


def measure_gpu(shape, options: ImportOptions) -> ImportOptions:
    """``options`` with, for the GPU engine with no budget given and a study of ``shape``
    (from its header, or as read where the header does not say) larger than the smallest
    budget, what this GPU takes (shaders/gpu_common.py gpu_grid_limit). On Blender's main
    thread only (the UI imports for Cycles/EEVEE budgets; the command line is on it)."""
    if options.engine != "volumina-gpu" or options.max_voxels or options.gpu_limit or shape is None \
            or math.prod(shape[-3:]) <= DEFAULT_BUDGET or threading.current_thread() is not threading.main_thread():
        return options
    return replace(options, gpu_limit=gpu_grid_limit())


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
    max_voxels: int | None = None      # None: the engine's own budget (core/engines.py voxel_budget)
    engine: str = "cycles"             # the engine the study is read for (its budget)
    gpu_limit: tuple | None = None     # for the GPU engine, (voxels, why) its GPU takes (measure_gpu)
    resample_filter: str = "tent"
    isotropic: bool = False
    series_uid: str | None = None
    raw_shape: tuple | None = None
    raw_dtype: str = "int16"
    spacing: tuple | None = None       # raw and .npy files
    label_map: str | None = None       # a segmentation (core/io/labels.py SEGMENTATION_FORMATS)
    label_names: str | None = None     # its names/colors table (default: its own, or found beside it)
    keep_table: bool = False           # a CT's table and head rest kept (default: left out, core/body_mask.py)


def fit_for_import(volume, options: ImportOptions):
    """The core half of an import (NumPy only, no Blender data: safe in a worker thread):
    the voxel shape checked, isotropic resampling, the voxel budget. Returns (volume,
    its shape as read)."""
    original = volume.shape
    check_voxel_shape(volume.spacing)
    if not options.keep_table:
        volume = without_table(volume)
    options = measure_gpu(volume.shape, options)    # (when the header did not say)
    budget, axis, why = budget_of(options)
    factor = display_magnification(volume)
    if factor > 1.0:
        volume = magnified(volume, factor)
        volume.meta.setdefault("notes", []).append(
            f"the study is {true_length(max(n * s for n, s in zip(volume.shape, volume.spacing)) / factor)} across: "
            f"it is shown {factor:.0e} times enlarged in the scene (scale bars and the panel give true lengths)")
    grids = 1 + sum(c.data is not volume.data for c in volume.channels)    # (each channel is a grid)
    if grids > 1:
        budget, why = budget // grids, f"{why}, shared by its {grids} grids (value and channels)"
    if options.isotropic and len(set(volume.spacing)) > 1:
        volume = resample_isotropic(volume, filter=options.resample_filter, max_voxels=budget)
    fitted = fit_to_budget(volume, budget, options.resample_filter, axis)
    if fitted.shape != volume.shape:
        fitted.meta["downsampled"] = (f"downsampled from {' x '.join(map(str, volume.shape[::-1]))} to "
                                      f"{' x '.join(map(str, fitted.shape[::-1]))} voxels: {why}")
    return fitted, original


def read_for_import(path: str, options: ImportOptions, progress=None):
    """Read the study at ``path`` with its optional label map and fit it (the core half of
    import_study; ``progress(fraction, what)`` may raise to cancel). Returns (volume, its
    shape as read)."""
    if not path:
        raise VoluminaError("choose a study file or a DICOM folder")
    check_budget(options.max_voxels)
    with quiet_libraries():                # (the readers name what their libraries would warn of)
        return _read_for_import(path, options, progress)


def _read_for_import(path: str, options: ImportOptions, progress=None):
    fmt = study_format(path) if os.path.exists(path) else ""
    stream = open_stream(path, fmt, options.raw_shape, options.raw_dtype, options.spacing,
                         options.series_uid or None) if fmt else None
    if options.engine == "volumina-gpu":         # (the header's shape: the GPU is measured before reading)
        options = measure_gpu(tuple(stream.shape) if stream is not None else declared_shape(path) if fmt else None,
                              options)
    budget, axis, why = budget_of(options)
    if stream is not None:
        target = budget_shape(stream.shape, budget, axis)
        if target == tuple(stream.shape):
            stream.close()                       # it fits: read whole, in its own type
        else:                                    # larger than its budget: downsampled as it is read
            original = tuple(stream.shape)
            volume = stream_to_shape(stream, target, options.resample_filter, progress)
            volume.meta["downsampled"] = (f"downsampled from {' x '.join(map(str, original[::-1]))} to "
                                          f"{' x '.join(map(str, target[::-1]))} voxels as it was read: {why}")
            if options.label_map:
                attach_label_map(volume, options.label_map, options.label_names)
            fitted, _ = fit_for_import(volume, options)
            return fitted, original
    volume = read_volume(path, series_uid=options.series_uid or None, raw_shape=options.raw_shape,
                         raw_dtype=options.raw_dtype, progress=progress, spacing=options.spacing,
                         max_voxels=budget)
    if options.label_map:
        attach_label_map(volume, options.label_map, options.label_names)
    return fit_for_import(volume, options)


def read_surface_study(path: str | None, options: ImportOptions, sample: str | None = None, phantom_size: int = 128):
    """The study at ``path`` (or the ``sample``) read and fitted as an import reads it, but
    not added: for work on its voxels alone (surfaces), no grid written, no cache. The
    budget is the Cycles one (this computer's memory) unless ``options`` sets one, so a
    segmentation keeps its full resolution."""
    options = replace(options, engine="cycles")
    if sample:
        return fit_for_import(read_sample(sample, phantom_size), options)[0]
    return read_for_import(path, options)[0]


def add_study(context, volume, options: ImportOptions, original=None, source_key: str | None = None):
    """The Blender half of an import: the study object (its grids and facts written),
    selected and active. Returns (object, a one-line summary)."""
    obj = create_study_object(context, volume, preset=options.preset, source_key=source_key, original=original)
    select_only(context, obj)
    return obj, summary_of(obj, Study(obj).facts() or {})


def add_cached_study(context, manifest: dict, options: ImportOptions):
    """The warm road: the study object of a cache entry the same unchanged source made,
    without reading a voxel of it. Returns (object, summary)."""
    obj = object_from_manifest(context, manifest, preset=options.preset)
    select_only(context, obj)
    return obj, summary_of(obj, manifest["facts"]) + "; read from the cache (its files are unchanged)"


SOURCE_INDEX_VERSION = 2         # bump when what a source identity covers changes (2: the given paths)


def source_files(path: str) -> list[str]:
    """Every file reading ``path`` may look at: a folder's files below it; a file's
    companions of the same stem (.hdr/.img, .mhd/.raw); a DICOM file's whole folder (its
    series is gathered from there)."""
    p = os.path.abspath(os.path.expanduser(path))
    if os.path.isdir(p):
        found = []
        for folder, dirs, names in os.walk(p):
            dirs.sort()
            found += [os.path.join(folder, n) for n in sorted(names)]
        return found
    folder, name = os.path.split(p)
    if study_format(p) == "dicom":
        return source_files(folder)
    stem = name.split(".")[0]
    return [os.path.join(folder, n) for n in sorted(os.listdir(folder)) if n.split(".")[0] == stem] or [p]


def source_key(path: str, options: ImportOptions) -> str | None:
    """The identity of the study an import reads: the paths given (a file of a DICOM folder
    reads its own series, so two files of one folder are two sources, never one), every
    file reading them may look at (source_files: path, size, modification and change time,
    inode), the segmentation and its table the same way, and every option that changes the
    voxels (budget, filter, series, raw layout, spacing). None when a file cannot be looked
    at (the import then reads, and nothing is recalled)."""
    try:
        h = hashlib.blake2b(digest_size=16)
        budget = budget_of(options)
        h.update(json.dumps([SOURCE_INDEX_VERSION, vdb.FORMAT_VERSION, vdb.openvdb_version(), budget[:2],
                             options.resample_filter, options.isotropic, options.series_uid, options.raw_shape,
                             options.raw_dtype, options.spacing, options.keep_table], default=str).encode())
        for role, p in (("study", path), ("labels", options.label_map), ("names", options.label_names)):
            if not p:
                continue
            h.update(f"{role}\0{os.path.abspath(os.path.expanduser(p))}\0".encode())
            for f in source_files(p):
                st = os.stat(f)
                h.update(f"{f}\0{st.st_size}\0{st.st_mtime_ns}\0{st.st_ctime_ns}\0{st.st_ino}\0".encode())
        return h.hexdigest()
    except OSError:
        return None


def import_summary(path: str, options: ImportOptions) -> str:
    """One line for the import dialog: the voxels the chosen file declares, their memory as
    float32, and the grid they become within the voxel budget; or what is known before
    reading (a DICOM series or InVesalius project is measured when it is read)."""
    fmt = study_format(path) if path else ""
    if not path or not os.path.exists(path):
        return "Choose a study file or DICOM folder"
    budget, axis, _ = budget_of(options)
    shape = tuple(options.raw_shape) if fmt == "raw" and options.raw_shape else declared_shape(path, budget)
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
    kept = budget_shape(spatial, budget, axis)
    if kept != tuple(spatial):
        text += " -> " + " x ".join(map(str, kept[::-1])) + " within the voxel budget"
    return text


def prepare_import(path: str, options: ImportOptions, cache: str, key: str | None, progress=None):
    """The core half of an import (no Blender data: a worker thread may run it): the cache
    entry the same unchanged source made (("cached", manifest): nothing is read), else the
    study read and fitted (("read", volume, its shape as read))."""
    manifest = vdb.recall_source(cache, key) if key else None
    if manifest is not None:
        return ("cached", manifest)
    return ("read", *read_for_import(path, options, progress))


def finish_import(context, prepared, options: ImportOptions, key: str | None):
    """The Blender half of an import, warm or cold (prepare_import's result)."""
    if prepared[0] == "cached":
        return add_cached_study(context, prepared[1], options)
    _, volume, original = prepared
    out = add_study(context, volume, options, original, key)
    del volume, prepared
    give_memory_back()
    return out


def import_study(context, path: str, options: ImportOptions | None = None):
    """Read the study at ``path`` (any format core/io/read.py FORMATS names) with its
    optional segmentation and add it; an unchanged source already in the cache is not read
    again. Returns (object, summary). (The UI's import runs prepare_import in a worker
    thread and finish_import after it: the same two.)"""
    options = options or ImportOptions()
    check_budget(options.max_voxels)
    key = source_key(path, options) if path else None
    with progress(context.window_manager) as report:
        prepared = prepare_import(path, options, cache_dir(), key, report)
    return finish_import(context, prepared, options, key)


def load_sample(context, name: str = "ct-head", phantom_size: int = 128, options: ImportOptions | None = None):
    """Add a sample study: the CT head when installed, else the phantom. Returns
    (object, summary)."""
    options = options or ImportOptions()
    volume, original = fit_for_import(read_sample(name, phantom_size), options)
    obj, summary = add_study(context, volume, options, original)
    Study(obj).sample = volume.meta["sample"]
    del volume
    give_memory_back()
    return obj, summary
