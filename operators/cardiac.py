"""Cardiac glue: the LV wall and bull's-eye plot as Blender meshes carrying the wall
parameters of core/cardiac as attributes, colored by materials whose mapping stays editable
(Attribute -> Map Range -> Color Ramp), animated over the cycle by shape keys.

Attributes: on the walls one float per vertex and parameter ('thickness' of the shown
phase and 'thickness_pNN' per phase, 'thickening', 'mmt', 'speed'), on the bull's-eye one
float per face; 'parameter_color' holds the core mapping's colors of the current choice
(the material computes the same from the attribute, so either can be shown).
"""
from __future__ import annotations

import bpy
import numpy as np

from ..core.cardiac import colormap
from ..core.cardiac.geometry import bullseye_mesh, wall_mesh
from ..core.errors import VoluminaError

PARAMETERS = ("thickness", "thickening", "mmt", "speed")
UNITS = {"thickness": "mm", "thickening": "mm", "mmt": "phases", "speed": "mm/phase"}


def _mesh(name, verts, faces, units_per_mm):
    """A mesh from vertices (n, 3) mm and faces (m, 4) (a repeated last-but-one vertex
    marks a triangle)."""
    faces = np.asarray(faces)
    tri = faces[:, 1] == faces[:, 2]
    loops = [f[[0, 1, 3]] if t else f for f, t in zip(faces, tri)]
    sizes = np.array([len(l) for l in loops])
    me = bpy.data.meshes.new(name)
    me.vertices.add(len(verts))
    me.vertices.foreach_set("co", (np.asarray(verts, np.float32) * units_per_mm).ravel())
    me.loops.add(int(sizes.sum()))
    me.loops.foreach_set("vertex_index", np.concatenate(loops).astype(np.int32))
    me.polygons.add(len(loops))
    me.polygons.foreach_set("loop_start", np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int32))
    me.polygons.foreach_set("loop_total", sizes.astype(np.int32))
    me.update(calc_edges=True)
    if me.validate(verbose=False):
        raise VoluminaError(f"the {name} mesh had invalid geometry (Blender's validator fixed it); "
                            "check the contours")
    return me


def _float_attr(me, name, values, domain):
    a = me.attributes.new(name, "FLOAT", domain)
    a.data.foreach_set("value", np.nan_to_num(np.asarray(values, np.float32), nan=np.nan).ravel())


def _color_attr(me, name, rgb, domain):
    c = me.color_attributes.new(name, "FLOAT_COLOR", domain)
    rgba = np.concatenate([rgb, np.ones(rgb.shape[:-1] + (1,))], axis=-1).astype(np.float32)
    c.data.foreach_set("color", rgba.ravel())


def mapping_material(name, attribute, lo, hi, range_name, mapping, steps=5, p_left=None, p_right=None):
    """Attribute -> Map Range (linear / stepped / smooth step) -> Color Ramp (the range's
    stops) -> emission-lit Principled BSDF: the same colors as core.cardiac.colormap."""
    mat = bpy.data.materials.get(name) or bpy.data.materials.new(name)
    nt = mat.node_tree
    nt.nodes.clear()
    attr = nt.nodes.new("ShaderNodeAttribute")
    attr.attribute_type, attr.attribute_name = "GEOMETRY", attribute
    attr.name = attr.label = "Parameter"
    mr = nt.nodes.new("ShaderNodeMapRange")
    mr.name = mr.label = "Mapping"
    mr.clamp = True
    if mapping == "smoothstep":
        pl = lo if p_left is None else p_left
        pr = hi if p_right is None else p_right
        mr.interpolation_type = "SMOOTHSTEP"
        mr.inputs["From Min"].default_value, mr.inputs["From Max"].default_value = pl, max(pr, pl + 1e-6)
    else:
        mr.interpolation_type = "STEPPED" if mapping == "discrete" else "LINEAR"
        mr.inputs["From Min"].default_value, mr.inputs["From Max"].default_value = lo, hi
        if mapping == "discrete":
            mr.inputs["Steps"].default_value = steps - 1
    ramp = nt.nodes.new("ShaderNodeValToRGB")
    ramp.name = ramp.label = "Color range"
    stops = colormap.color_range(range_name)
    els = ramp.color_ramp.elements
    while len(els) > 1:
        els.remove(els[-1])
    els[0].position, els[0].color = 0.0, (*stops[0], 1.0)
    for i, c in enumerate(stops[1:], start=1):
        e = els.new(i / (len(stops) - 1))
        e.color = (*c, 1.0)
    ramp.color_ramp.color_mode, ramp.color_ramp.interpolation = "RGB", "LINEAR"
    bsdf = nt.nodes.new("ShaderNodeBsdfPrincipled")
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    nt.links.new(attr.outputs["Fac"], mr.inputs["Value"])
    nt.links.new(mr.outputs["Result"], ramp.inputs["Fac"])
    nt.links.new(ramp.outputs["Color"], bsdf.inputs["Base Color"])
    nt.links.new(ramp.outputs["Color"], bsdf.inputs["Emission Color"])
    bsdf.inputs["Emission Strength"].default_value = 0.5
    nt.links.new(bsdf.outputs["BSDF"], out.inputs["Surface"])
    return mat


def parameter_values(params, name, level, phase):
    """(S, N) values of one parameter (thickness at ``phase``)."""
    if name == "thickness":
        return params.thickness[level, phase]
    if name not in PARAMETERS:
        raise VoluminaError(f"unknown cardiac parameter '{name}'; choose {', '.join(PARAMETERS)}")
    return getattr(params, name)[level]


def value_range(values):
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        raise VoluminaError("this parameter could not be computed for the study (see the notes)")
    lo, hi = float(v.min()), float(v.max())
    return (lo, hi if hi > lo else lo + 1.0)


def build_lv(context, study, params, parameter="thickening", level=0, phase=0, range_name="red-blue",
             mapping="linear", steps=5, units_per_mm=0.001):
    """Add 'LV epicardium', 'LV endocardium' and 'LV bull's-eye' objects; every datablock is
    removed again if anything fails."""
    made = []
    try:
        # the slices contoured in this phase (Sunnybrook leaves the outermost ones out)
        keep = ~np.isnan(params.epi_points[level, phase]).any(axis=(1, 2)) & \
            ~np.isnan(params.endo_points[level, phase]).any(axis=(1, 2))
        if keep.sum() < 2:
            raise VoluminaError(f"phase {phase + 1} has both contours on fewer than two slices; pick "
                                "another phase (end-diastole for Sunnybrook)")
        params = _slices_of(params, keep)
        values = parameter_values(params, parameter, level, phase)
        lo, hi = value_range(values)
        S, N = values.shape
        objs = {}
        for which, pts in (("epicardium", params.epi_points), ("endocardium", params.endo_points)):
            verts, faces = wall_mesh(pts[level, phase])
            me = _mesh(f"LV {which}", verts, faces, units_per_mm)
            made.append(me)
            extra = len(verts) - S * N          # the apex vertex takes its slice's mean

            def per_vertex(a):
                a = np.asarray(a, float).reshape(S * N)
                return np.concatenate([a, np.full(extra, np.nanmean(a[-N:]))])
            for name in PARAMETERS:
                if name == "thickness":
                    _float_attr(me, "thickness", per_vertex(params.thickness[level, phase]), "POINT")
                    for ph in range(params.thickness.shape[1]):
                        _float_attr(me, f"thickness_p{ph:02d}", per_vertex(params.thickness[level, ph]), "POINT")
                else:
                    _float_attr(me, name, per_vertex(getattr(params, name)[level]), "POINT")
            _color_attr(me, "parameter_color", colormap.colors(per_vertex(values), lo, hi, range_name,
                                                              mapping, steps), "POINT")
            obj = bpy.data.objects.new(f"LV {which}", me)
            made.append(obj)
            _shape_keys(obj, pts[level], phase, extra, units_per_mm)
            objs[which] = obj
        v, f, fs, fl, fk = bullseye_mesh(S, N, 1, radius=60.0)
        me = _mesh("LV bull's-eye", v, f, units_per_mm)
        made.append(me)
        for name in PARAMETERS:
            arr = parameter_values(params, name, level, phase)
            _float_attr(me, name, arr[fs, fk], "FACE")
        _color_attr(me, "parameter_color", colormap.colors(values[fs, fk], lo, hi, range_name, mapping, steps),
                    "FACE")
        bull = bpy.data.objects.new("LV bull's-eye", me)
        made.append(bull)
        mat = mapping_material("Volumina LV", parameter, lo, hi, range_name, mapping, steps)
        made.append(mat)
        for o in (objs["epicardium"], bull):
            o.data.materials.append(mat)
        for o in (*objs.values(), bull):
            context.collection.objects.link(o)
        bull.location = (0.12, 0.0, 0.0)
        objs["bullseye"] = bull
        return objs
    except BaseException:
        for block in reversed(made):
            coll = {bpy.types.Object: bpy.data.objects, bpy.types.Mesh: bpy.data.meshes,
                    bpy.types.Material: bpy.data.materials}
            for kind, where in coll.items():
                if isinstance(block, kind):
                    where.remove(block)
        raise


def _slices_of(params, keep):
    """The parameters restricted to the slices ``keep`` (a bool per slice)."""
    from dataclasses import replace
    return replace(params, thickness=params.thickness[:, :, keep],
                   thickness_nearest=params.thickness_nearest[:, :, keep],
                   centerline=params.centerline[:, :, keep], epi_points=params.epi_points[:, :, keep],
                   endo_points=params.endo_points[:, :, keep], iterations=params.iterations[:, :, keep],
                   thickening=params.thickening[:, keep], max_phase=params.max_phase[:, keep],
                   mmt=params.mmt[:, keep], speed=params.speed[:, keep])


def _shape_keys(obj, pts_by_phase, shown, extra, units_per_mm):
    """One absolute shape key per phase, 'eval_time' keyframed over the scene's frames
    1..P so the wall moves through the cycle on the timeline."""
    P = pts_by_phase.shape[0]
    if np.isnan(pts_by_phase).any():
        return                                   # phases without contours: no animation
    obj.shape_key_add(name="Basis", from_mix=False)
    for ph in range(P):
        key = obj.shape_key_add(name=f"phase {ph + 1:02d}", from_mix=False)
        pts = pts_by_phase[ph].reshape(-1, 3)
        if extra:
            step = pts_by_phase[ph][-1].mean(axis=0) - pts_by_phase[ph][-2].mean(axis=0)
            pts = np.concatenate([pts, (pts_by_phase[ph][-1].mean(axis=0) + 0.5 * step)[None]])
        key.data.foreach_set("co", (pts * units_per_mm).astype(np.float32).ravel())
    keys = obj.data.shape_keys
    keys.use_relative = False
    blocks = keys.key_blocks
    for ph in range(P):
        keys.eval_time = blocks[f"phase {ph + 1:02d}"].frame
        keys.keyframe_insert("eval_time", frame=ph + 1)
    keys.eval_time = blocks[f"phase {shown + 1:02d}"].frame


def load_cardiac(source: str, folder: str = "", phases: int = 20, slices: int = 10, levels: int = 1):
    from ..core.cardiac.phantom import PhantomSpec, lv_phantom
    if source == "PHANTOM":
        return lv_phantom(PhantomSpec(phases=phases, slices=slices, levels=levels))[0]
    if source == "SUNNYBROOK":
        from ..core.cardiac.io_sunnybrook import read_sunnybrook
        return read_sunnybrook(folder)
    raise VoluminaError(f"unknown cardiac source '{source}'")


class VOLUMINA_OT_build_lv(bpy.types.Operator):
    """Build the color-coded left ventricle and its bull's-eye plot from segmented short-axis MRI"""
    bl_idname = "volumina.build_lv"
    bl_label = "Build Left Ventricle"
    bl_options = {"REGISTER", "UNDO"}

    source: bpy.props.EnumProperty(name="Source", items=[
        ("PHANTOM", "Phantom", "Synthetic LV with hypokinetic, dyssynchronous and fast regions"),
        ("SUNNYBROOK", "Sunnybrook folder", "A Sunnybrook case folder (dicom/, i-contours/, o-contours/)")],
        default="PHANTOM")
    folder: bpy.props.StringProperty(name="Folder", subtype="DIR_PATH")
    parameter: bpy.props.EnumProperty(name="Parameter", items=[(p, p.capitalize(), UNITS[p]) for p in PARAMETERS],
                                      default="thickening")
    mapping: bpy.props.EnumProperty(name="Mapping", items=[(m, m.capitalize(), "") for m in colormap.MAPPINGS])
    color_range: bpy.props.EnumProperty(name="Colors", items=[(r, r, "") for r in colormap.RANGES])
    steps: bpy.props.IntProperty(name="Colors (discrete)", default=5, min=2, max=32)
    phases: bpy.props.IntProperty(name="Phases (phantom)", default=20, min=2, max=200)
    slices: bpy.props.IntProperty(name="Slices (phantom)", default=10, min=2, max=64)
    levels: bpy.props.IntProperty(name="Stress levels (phantom)", default=1, min=1, max=8)
    level: bpy.props.IntProperty(name="Stress level", default=0, min=0)
    phase: bpy.props.IntProperty(name="Phase", default=0, min=0)
    points: bpy.props.IntProperty(name="Points per contour", default=128, min=16, max=1024)

    def execute(self, context):
        from ..core.cardiac.parameters import wall_parameters
        try:
            study = load_cardiac(self.source, bpy.path.abspath(self.folder), self.phases, self.slices,
                                 self.levels)
            if self.level >= study.levels or self.phase >= study.phases:
                raise VoluminaError(f"the study has {study.levels} stress level(s) and {study.phases} "
                                    "phases (counted from 0)")
            params = wall_parameters(study.validate(), points=self.points)
            phase = self.phase
            if self.source == "SUNNYBROOK" and self.phase == 0:
                # the phase whose contours are complete (end-diastole)
                complete = [ph for ph in range(study.phases) if not np.isnan(params.thickness[0, ph]).all()]
                phase = complete[0] if complete else 0
            build_lv(context, study, params, self.parameter, self.level, phase, self.color_range,
                     self.mapping, self.steps)
        except VoluminaError as err:
            self.report({"ERROR"}, f"Volumina: {err}")
            return {"CANCELLED"}
        for note in params.notes:
            self.report({"WARNING"}, f"Volumina: {note}")
        return {"FINISHED"}


CLASSES = (VOLUMINA_OT_build_lv,)
