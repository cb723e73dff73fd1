"""File > Import > Volume study (Volumina), and the sample-data operator."""
from __future__ import annotations

import os

import bpy
from bpy_extras.io_utils import ImportHelper

from ..core.errors import VoluminaError
from ..core.io import attach_label_map, read_volume
from ..core.io.samples import load_sample
from ..core.resample import FILTERS, fit_to_budget, resample_isotropic
from ..properties import TF_ITEMS
from .study_object import create_study_object, progress_reporter

FILTER_ITEMS = [(k, k.capitalize(), f"Reconstruction filter '{k}' (thesis 2.1.2)") for k in FILTERS]
DEFAULT_BUDGET = 256 ** 3


def _finish(op, context, volume):
    """Shared tail of both operators: budget, object, selection, report."""
    original = volume.shape
    if getattr(op, "isotropic", False) and len(set(volume.spacing)) > 1:
        volume = resample_isotropic(volume, filter=op.resample_filter)
    volume = fit_to_budget(volume, op.max_voxels, op.resample_filter)
    obj = create_study_object(context, volume, preset=op.preset)
    for other in context.view_layer.objects:
        other.select_set(False)
    obj.select_set(True)
    context.view_layer.objects.active = obj
    note = "" if volume.shape == original else f", resampled from {original[::-1]}"
    op.report({"INFO"}, f"Volumina: {obj.name} {volume.shape[::-1]} voxels{note}")
    return obj


class VOLUMINA_OT_import_volume(bpy.types.Operator, ImportHelper):
    """Import a CT/MRI study (DICOM folder or file, NIfTI, NRRD, InVesalius, NumPy, raw)"""
    bl_idname = "volumina.import_volume"
    bl_label = "Import Volume Study"
    bl_options = {"REGISTER", "UNDO", "PRESET"}

    filter_glob: bpy.props.StringProperty(
        default="*.dcm;*.nii;*.nii.gz;*.nrrd;*.nhdr;*.inv3;*.npy;*.npz;*.raw", options={"HIDDEN"})
    directory: bpy.props.StringProperty(subtype="DIR_PATH", options={"HIDDEN", "SKIP_SAVE"})
    preset: bpy.props.EnumProperty(name="Transfer function", items=TF_ITEMS, default="ct-bone")
    max_voxels: bpy.props.IntProperty(
        name="Voxel budget", default=DEFAULT_BUDGET, min=8,
        description="Larger studies are downsampled to fit this many voxels")
    resample_filter: bpy.props.EnumProperty(name="Filter", items=FILTER_ITEMS, default="tent")
    isotropic: bpy.props.BoolProperty(
        name="Isotropic voxels", default=False,
        description="Resample onto cubic voxels of the finest spacing (before the budget)")
    series_uid: bpy.props.StringProperty(
        name="Series UID", description="DICOM: which series to read when a folder holds several")
    raw_shape: bpy.props.IntVectorProperty(name="Raw shape (z, y, x)", size=3, default=(0, 0, 0))
    raw_dtype: bpy.props.StringProperty(name="Raw dtype", default="int16")
    spacing: bpy.props.FloatVectorProperty(name="Spacing (z, y, x) mm", size=3,
                                           default=(1.0, 1.0, 1.0), min=1e-6)
    label_map: bpy.props.StringProperty(
        name="Label map", subtype="FILE_PATH",
        description="Optional segmentation on the same grid (integer labels, 0 = background)")

    def execute(self, context):
        path = self.filepath or self.directory
        if not path:
            self.report({"ERROR"}, "Volumina: choose a study file or a DICOM folder")
            return {"CANCELLED"}
        if not os.path.exists(path) and self.directory:
            path = self.directory  # a DICOM folder chosen without a file
        raw = tuple(self.raw_shape) if all(self.raw_shape) else None
        wm = context.window_manager
        wm.progress_begin(0.0, 1.0)
        try:
            volume = read_volume(path, series_uid=self.series_uid or None, raw_shape=raw,
                                 raw_dtype=self.raw_dtype, progress=progress_reporter(wm),
                                 spacing=tuple(self.spacing) if raw or path.lower().endswith(".npy") else None)
            if self.label_map:
                attach_label_map(volume, bpy.path.abspath(self.label_map))
        except VoluminaError as err:
            self.report({"ERROR"}, f"Volumina: {err}")
            return {"CANCELLED"}
        finally:
            wm.progress_end()
        try:
            _finish(self, context, volume)
        except VoluminaError as err:
            self.report({"ERROR"}, f"Volumina: {err}")
            return {"CANCELLED"}
        return {"FINISHED"}


class VOLUMINA_OT_load_sample(bpy.types.Operator):
    """Load sample data: the CT head when installed (Debian invesalius-examples), else a phantom"""
    bl_idname = "volumina.load_sample"
    bl_label = "Load Sample Study"
    bl_options = {"REGISTER", "UNDO"}

    sample: bpy.props.EnumProperty(name="Sample", items=[
        ("ct-head", "CT head", "InVesalius example CT head (phantom when not installed)"),
        ("phantom", "Phantom", "Synthetic CT head phantom in HU")], default="ct-head")
    phantom_size: bpy.props.IntProperty(name="Phantom size", default=128, min=8, max=512)
    preset: bpy.props.EnumProperty(name="Transfer function", items=TF_ITEMS, default="ct-bone")
    max_voxels: bpy.props.IntProperty(name="Voxel budget", default=DEFAULT_BUDGET, min=8)
    resample_filter: bpy.props.EnumProperty(name="Filter", items=FILTER_ITEMS, default="tent")

    def execute(self, context):
        try:
            volume = load_sample(self.sample, self.phantom_size)
            obj = _finish(self, context, volume)
            obj["volumina_sample"] = volume.meta["sample"]
        except VoluminaError as err:
            self.report({"ERROR"}, f"Volumina: {err}")
            return {"CANCELLED"}
        return {"FINISHED"}


def menu_import(self, context):
    self.layout.operator(VOLUMINA_OT_import_volume.bl_idname, text="Volume study (Volumina)")
    self.layout.operator(VOLUMINA_OT_load_sample.bl_idname, text="Volume sample (Volumina)")


CLASSES = (VOLUMINA_OT_import_volume, VOLUMINA_OT_load_sample)
