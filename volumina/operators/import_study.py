"""File > Import > Volume study (Volumina), and the sample-data operator."""
from __future__ import annotations

import os

import bpy
from bpy_extras.io_utils import ImportHelper

from ..core.errors import VoluminaError
from ..core.io.read import SPACING_FORMATS, file_filter, study_format
from ..core.io.samples import SAMPLES
from ..core.resample import DOWNSAMPLE_FILTERS
from ..core.transfer import PRESETS
from ..services.framing import settle_in_scene
from ..services.ingest import (
    ImportOptions,
    check_budget,
    finish_import,
    import_summary,
    load_sample,
    prepare_import,
    source_key,
)
from ..services.study import cache_dir, is_study
from .common import ModalWork, VoluminaOperator

AUTO_PRESET = [("AUTO", "By the values", "CT bone for Hounsfield units (CT), else MR default fitted to the "
                 "study's percentile window")]


class VOLUMINA_OT_import_volume(ModalWork, bpy.types.Operator, ImportHelper):
    """Import a study: DICOM (compressed too), NIfTI, Analyze, NRRD, MetaImage, MRC, OME-Zarr, TIFF, image stacks..."""
    bl_idname = "volumina.import_volume"
    bl_label = "Import Volume Study"
    bl_options = {"REGISTER", "UNDO", "PRESET"}

    filter_glob: bpy.props.StringProperty(default=file_filter(), options={"HIDDEN"})
    directory: bpy.props.StringProperty(subtype="DIR_PATH", options={"HIDDEN", "SKIP_SAVE"})
    preset: bpy.props.EnumProperty(name="Transfer function", items=AUTO_PRESET + PRESETS.enum_items(),
                                   default="AUTO")
    max_voxels: bpy.props.IntProperty(
        name="Voxel budget", default=0, min=0,
        description="Larger studies are downsampled to fit this many voxels (0: by this computer's memory, for "
                    "Cycles and EEVEE)")
    resample_filter: bpy.props.EnumProperty(name="Filter", items=DOWNSAMPLE_FILTERS.enum_items(), default="tent")
    isotropic: bpy.props.BoolProperty(
        name="Isotropic voxels", default=False,
        description="Resample onto cubic voxels of the finest spacing (before the budget)")
    series_uid: bpy.props.StringProperty(
        name="Series UID", description="DICOM: which series to read when a folder holds several")
    raw_shape: bpy.props.IntVectorProperty(name="Raw shape (z, y, x)", size=3, default=(0, 0, 0))
    raw_dtype: bpy.props.StringProperty(name="Raw dtype", default="int16")
    spacing: bpy.props.FloatVectorProperty(name="Spacing (z, y, x) mm", size=3,
                                           default=(1.0, 1.0, 1.0), min=1e-6)
    keep_table: bpy.props.BoolProperty(
        name="Keep table", default=False,
        description="Keep a CT's table and head rest (by default what lies apart from the body across air is left "
                    "out, so the patient is alone in every picture)")
    label_map: bpy.props.StringProperty(
        name="Segmentation", subtype="FILE_PATH",
        description="Optional segmentation made on this study: a label map (0 = background), .seg.nrrd, DICOM-SEG, "
                    "RTSTRUCT, or a folder of one mask per structure (TotalSegmentator); placed by its own geometry")
    label_names: bpy.props.StringProperty(
        name="Structure names", subtype="FILE_PATH",
        description="Optional table of the segmentation's names and colors (a FreeSurfer/Slicer/ITK-SNAP table, "
                    "JSON {\"1\": \"spleen\"} or an id,name CSV), when it does not carry them")

    def _path(self) -> str:
        path = self.filepath or self.directory
        if path and not os.path.exists(path) and self.directory:
            path = self.directory  # a DICOM folder chosen without a file
        return path or ""

    def draw(self, context):
        """Only the options that apply to the chosen file, and what it will become."""
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        path = self._path()
        fmt = study_format(path) if path else ""
        for name in ("preset", "max_voxels", "resample_filter", "isotropic", "keep_table"):
            layout.prop(self, name)
        if fmt == "dicom":
            layout.prop(self, "series_uid")
        if fmt == "raw":
            layout.prop(self, "raw_shape")
            layout.prop(self, "raw_dtype")
        if fmt in SPACING_FORMATS:
            layout.prop(self, "spacing")
        layout.prop(self, "label_map")
        if self.label_map:
            layout.prop(self, "label_names")
        raw = tuple(self.raw_shape) if all(self.raw_shape) else None
        layout.label(text=import_summary(path, ImportOptions(max_voxels=self.max_voxels, raw_shape=raw)),
                     icon="INFO")

    def _spacing_given(self, path: str) -> bool:
        """A .npy, or an image stack whose spacing was set (left at 1, 1, 1 the files' own is used)."""
        fmt = study_format(path)
        return path.lower().endswith(".npy") or (fmt in SPACING_FORMATS and tuple(self.spacing) != (1.0, 1.0, 1.0))

    def work(self, context):
        path = self._path()
        raw = tuple(self.raw_shape) if all(self.raw_shape) else None
        self._options = ImportOptions(
            preset=None if self.preset == "AUTO" else self.preset, max_voxels=self.max_voxels,
            resample_filter=self.resample_filter, isotropic=self.isotropic, series_uid=self.series_uid or None,
            raw_shape=raw, raw_dtype=self.raw_dtype,
            spacing=tuple(self.spacing) if raw or self._spacing_given(path) else None,
            label_map=bpy.path.abspath(self.label_map) if self.label_map else None,
            label_names=bpy.path.abspath(self.label_names) if self.label_map and self.label_names else None,
            keep_table=self.keep_table)
        check_budget(self._options.max_voxels)
        if not path:
            raise VoluminaError("choose a study file or a DICOM folder")
        self._key = source_key(path, self._options)
        return prepare_import, (path, self._options, cache_dir(), self._key)

    def finish(self, context, result):
        return _settled(context, *finish_import(context, result, self._options, self._key))


class VOLUMINA_OT_load_sample(VoluminaOperator, bpy.types.Operator):
    """Load sample data: the CT head when installed (Debian invesalius-examples), else a phantom"""
    bl_idname = "volumina.load_sample"
    bl_label = "Load Sample Study"
    bl_options = {"REGISTER", "UNDO"}

    sample: bpy.props.EnumProperty(name="Sample", items=SAMPLES.enum_items(), default="ct-head")
    phantom_size: bpy.props.IntProperty(name="Phantom size", default=128, min=8, max=512)
    preset: bpy.props.EnumProperty(name="Transfer function", items=AUTO_PRESET + PRESETS.enum_items(),
                                   default="AUTO")
    max_voxels: bpy.props.IntProperty(name="Voxel budget", default=0, min=0,
                                      description="0: by this computer's memory")
    resample_filter: bpy.props.EnumProperty(name="Filter", items=DOWNSAMPLE_FILTERS.enum_items(), default="tent")

    def run(self, context):
        options = ImportOptions(preset=None if self.preset == "AUTO" else self.preset, max_voxels=self.max_voxels,
                                resample_filter=self.resample_filter)
        return _settled(context, *load_sample(context, self.sample, self.phantom_size, options))


class VOLUMINA_OT_select_study(VoluminaOperator, bpy.types.Operator):
    """Make this study the one the Volumina panels show and edit"""
    bl_idname = "volumina.select_study"
    bl_label = "Select Study"
    bl_options = {"REGISTER", "UNDO"}

    name: bpy.props.StringProperty(name="Study")

    def run(self, context):
        obj = context.scene.objects.get(self.name)
        if obj is None or not is_study(obj):
            raise VoluminaError(f"there is no study '{self.name}' in the scene")
        for other in context.view_layer.objects:
            other.select_set(False)
        obj.select_set(True)
        context.view_layer.objects.active = obj
        return None


def _settled(context, obj, summary: str) -> str:
    """The import's summary, and what was put aside of Blender's startup scene for it."""
    said = settle_in_scene(context, obj)
    return summary + (f"; {'; '.join(said)}" if said else "")


def menu_import(self, context):
    self.layout.operator(VOLUMINA_OT_import_volume.bl_idname, text="Volume study (Volumina)")
    self.layout.operator(VOLUMINA_OT_load_sample.bl_idname, text="Volume sample (Volumina)")


CLASSES = (VOLUMINA_OT_import_volume, VOLUMINA_OT_load_sample, VOLUMINA_OT_select_study)
