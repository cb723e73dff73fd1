"""Derived fields and multidimensional transfer functions (load, save) on a study."""
from __future__ import annotations

import bpy

from ..core.derived import DISTANCE_KINDS, GRADIENT_METHODS
from ..core.errors import VoluminaError
from ..core.transfer_tree import FIELDS
from ..services import classification
from ..services.study import Study
from ..shaders.tree_material import MODELS
from .common import ModalWork, NeedsStudy, VoluminaOperator

FIELD_ITEMS = [*FIELDS.enum_items([f for f in FIELDS if f != "scalar"]),
               ("normal", "Normal", "Unit gradient vectors as a vector grid 'normal', for shading and outlines")]


class VOLUMINA_OT_compute_fields(NeedsStudy, ModalWork, bpy.types.Operator):
    """Compute derived fields (gradient magnitude, curvature, distance, visibility) and attach them as grids"""
    bl_idname = "volumina.compute_fields"
    bl_label = "Compute Fields"
    bl_options = {"REGISTER", "UNDO"}

    fields: bpy.props.EnumProperty(name="Fields", items=FIELD_ITEMS, options={"ENUM_FLAG"},
                                   default={"gradient_magnitude"})
    gradient_method: bpy.props.EnumProperty(name="Gradient", items=GRADIENT_METHODS.enum_items(), default="sobel27")
    distance_kind: bpy.props.EnumProperty(name="Distance to", items=DISTANCE_KINDS.enum_items(), default="point")
    mesh_object: bpy.props.StringProperty(name="Mesh", description="Mesh object for distance to a mesh")
    distance_point: bpy.props.FloatVectorProperty(name="Point (mm)", size=3)
    distance_normal: bpy.props.FloatVectorProperty(name="Normal", size=3, default=(0, 0, 1))
    iso_value: bpy.props.FloatProperty(name="Iso value", default=300.0)
    gpu_edt: bpy.props.BoolProperty(
        name="GPU distance transform", default=False,
        description="Compute exact distances to iso-surfaces and meshes with a GPU compute shader "
                    "(same results; for hardware GPUs: on software OpenGL no faster than the CPU)")

    def in_thread(self, context) -> bool:
        return not self.gpu_edt            # the GPU distance transform works on the main thread

    def work(self, context):
        study = Study.require(context)
        opts = classification.field_options(context, study, self.fields, gradient_method=self.gradient_method,
                               distance_kind=self.distance_kind, distance_point=tuple(self.distance_point),
                               distance_normal=tuple(self.distance_normal), iso_value=self.iso_value,
                               gpu_edt=self.gpu_edt)
        if "distance" in self.fields and self.distance_kind == "mesh":
            opts.mesh = classification.mesh_in_study_space(context, study, bpy.data.objects.get(self.mesh_object))
        self._study = study
        return classification.fields_job(study, sorted(self.fields), opts) or ((lambda progress: None), ())

    def finish(self, context, manifest):
        try:
            _ = self._study.obj.name          # (a removed object raises here)
        except ReferenceError:
            raise VoluminaError("the study was deleted while its fields were computed; nothing was attached") from None
        ranges = (classification.attach_field_grids(self._study, manifest) if manifest is not None
                  else self._study.ranges())
        return f"fields {', '.join(sorted(ranges))}"

    def invoke(self, context, event):
        return context.window_manager.invoke_props_dialog(self)

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        for name in ("fields", "gradient_method", "distance_kind"):
            layout.prop(self, name)
        kind = self.distance_kind
        if kind in ("point", "plane"):
            layout.prop(self, "distance_point")
        if kind == "plane":
            layout.prop(self, "distance_normal")
        if kind == "isosurface":
            layout.prop(self, "iso_value")
        if kind == "mesh":
            layout.prop_search(self, "mesh_object", context.scene, "objects")
        layout.prop(self, "gpu_edt")


class VOLUMINA_OT_load_transfer_tree(NeedsStudy, VoluminaOperator, bpy.types.Operator):
    """Classify the study with a multidimensional transfer function from a JSON file"""
    bl_idname = "volumina.load_transfer_tree"
    bl_label = "Load Transfer Function"
    bl_options = {"REGISTER", "UNDO"}

    filepath: bpy.props.StringProperty(subtype="FILE_PATH")
    model: bpy.props.EnumProperty(name="Optical model", items=MODELS.enum_items(), default="emission-absorption")
    pre_classify: bpy.props.BoolProperty(
        name="Pre-classify", default=False,
        description="Evaluate the tree per voxel and bake color and extinction into grids (thesis 3.1.1; as the "
                    "command line's --pre-classify): light materials, no live tuning")

    def run(self, context):
        study = Study.require(context)
        tree = classification.read_tree_file(bpy.path.abspath(self.filepath))
        options = classification.field_options(context, study, tree)
        if self.pre_classify:
            classification.apply_tree_preclassified(context, study, tree, options)
        else:
            classification.apply_tree(context, study, tree, self.model, options)

    def invoke(self, context, event):
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}


class VOLUMINA_OT_save_transfer_tree(NeedsStudy, VoluminaOperator, bpy.types.Operator):
    """Save the study's multidimensional transfer function, with its current weights and thresholds, as JSON"""
    bl_idname = "volumina.save_transfer_tree"
    bl_label = "Save Transfer Function"

    filepath: bpy.props.StringProperty(subtype="FILE_PATH", default="//transfer_function.json")

    def run(self, context):
        return f"saved {classification.save_tree(Study.require(context), bpy.path.abspath(self.filepath))}"

    def invoke(self, context, event):
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}


class VOLUMINA_OT_preclassify(NeedsStudy, VoluminaOperator, bpy.types.Operator):
    """Bake the study's transfer function: evaluate it per voxel into color and extinction grids (pre-classification,
    thesis 3.1.1), as the command line's --pre-classify does"""
    bl_idname = "volumina.preclassify"
    bl_label = "Pre-classify"
    bl_options = {"REGISTER", "UNDO"}

    def run(self, context):
        study = Study.require(context)
        tree = study.tree
        if tree is None:
            raise VoluminaError("the study has no transfer function tree to bake: load one (Load) first")
        options = classification.field_options(context, study, tree)
        classification.apply_tree_preclassified(context, study, tree, options)
        return "pre-classified: color and extinction baked per voxel"


CLASSES = (VOLUMINA_OT_compute_fields, VOLUMINA_OT_load_transfer_tree, VOLUMINA_OT_save_transfer_tree,
           VOLUMINA_OT_preclassify)
