"""Cardiac glue: the LV wall and bull's-eye plot as Blender meshes carrying the wall
parameters of core/cardiac as attributes, colored by materials whose mapping stays editable
(Attribute -> Map Range -> Color Ramp), animated over the cycle by shape keys.

Attributes: on the walls one float per vertex and parameter ('thickness' of the shown
phase and 'thickness_pNN' per phase, 'thickening', 'mmt', 'speed'), on the bull's-eye one
float per face; 'parameter_color' holds the core mapping's colors of the current choice
(the material computes the same from the attribute, so either can be shown).
"""
from __future__ import annotations

import json

import bpy
import numpy as np

from ..core.cardiac import aha, colormap
from ..core.cardiac.geometry import aha_plot_mesh, banded_wall_mesh, bullseye_mesh, wall_mesh
from ..core.errors import VoluminaError
from ..shaders.cardiac_material import cardiac_material

PARAMETERS = ("thickness", "thickening", "mmt", "speed")
UNITS = {"thickness": "mm", "thickening": "mm", "mmt": "phases", "speed": "mm/phase"}


def _mesh(name, verts, faces, units_per_mm):
    """A mesh from vertices (n, 3) mm and faces (m, 4) (a repeated vertex marks a triangle)."""
    faces = np.asarray(faces)
    # a repeated vertex marks a triangle: keep each corner once, in order
    loops = [f[np.r_[True, f[1:] != f[:-1]] & np.r_[np.ones(len(f) - 1, bool), f[-1] != f[0]]]
             if len(set(f)) < 4 else f for f in faces]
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


def attr_name(param: str, level: int = 0, phase: int | None = None, levels: int = 1) -> str:
    """Attribute names: 'thickening', 'thickness_p03', with '_l1' for stress level 1 when
    the study has several; '<name>_aha' holds the AHA segment means on the bull's-eye."""
    base = f"thickness_p{phase:02d}" if param == "thickness" and phase is not None else param
    return base if levels == 1 else f"{base}_l{level}"


def all_values(params, levels):
    """{attribute name: (S, N) values} for every parameter, level and phase."""
    out = {}
    for lv in range(levels):
        for ph in range(params.thickness.shape[1]):
            out[attr_name("thickness", lv, ph, levels)] = params.thickness[lv, ph]
        for name in PARAMETERS[1:]:
            out[attr_name(name, lv, None, levels)] = getattr(params, name)[lv]
    return out


def _ranges(values: dict) -> dict:
    """A shared range per parameter (all levels and phases), so colors compare across them."""
    groups = {}
    for k, v in values.items():
        groups.setdefault(k.split("_")[0], []).append(v)
    out = {}
    for g, vs in groups.items():
        finite = np.concatenate([np.ravel(v)[np.isfinite(np.ravel(v))] for v in vs])
        out[g] = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
        if out[g][1] <= out[g][0]:
            out[g] = (out[g][0], out[g][0] + 1.0)
    return out


def build_lv(context, study, params, parameter="thickening", level=0, phase=0, range_name="red-blue",
             mapping="linear", steps=5, units_per_mm=0.001, stress_bands=False, lens_parameter=None):
    """Add 'LV epicardium', 'LV endocardium' and "LV bull's-eye" (and a 'LV lens' Empty when
    ``lens_parameter`` is given); every datablock is removed again if anything fails.
    ``stress_bands`` (studies with several stress levels): each slice's band on the
    epicardium and each bull's-eye ring split into one sub-band per level."""
    made = []
    try:
        keep = ~np.isnan(params.epi_points[level, phase]).any(axis=(1, 2)) & \
            ~np.isnan(params.endo_points[level, phase]).any(axis=(1, 2))
        if keep.sum() < 2:
            raise VoluminaError(f"phase {phase + 1} has both contours on fewer than two slices; pick "
                                "another phase (end-diastole for Sunnybrook)")
        if stress_bands and study.levels < 2:
            raise VoluminaError("stress bands need a study with several stress levels")
        params = _slices_of(params, keep)
        L = study.levels
        values = all_values(params, L)
        ranges = _ranges(values)
        shown = attr_name(parameter, level, phase, L)
        if shown not in values:
            raise VoluminaError(f"unknown cardiac parameter '{parameter}'; choose {', '.join(PARAMETERS)}")
        if not np.isfinite(values[shown]).any():
            raise VoluminaError(f"{parameter} could not be computed for this study: "
                                + "; ".join(params.notes or ["no values"]))
        lo, hi = ranges[parameter]
        S, N = values[shown].shape
        objs = {}
        seg = aha.segments(S, N)
        for which, pts in (("epicardium", params.epi_points), ("endocardium", params.endo_points)):
            if stress_bands and which == "epicardium":
                verts, faces, fl, fs, fk = banded_wall_mesh(pts[:, phase])
                me = _mesh(f"LV {which}", verts, faces, units_per_mm)
                for key, v in values.items():
                    if key.endswith("_l0"):
                        plain = key[:-3]
                        stack = np.stack([values[f"{plain}_l{lv}"] for lv in range(L)])
                        _float_attr(me, plain, stack[fl, fs, fk], "FACE")
                extra = None
            else:
                verts, faces = wall_mesh(pts[level, phase])
                me = _mesh(f"LV {which}", verts, faces, units_per_mm)
                extra = len(verts) - S * N          # the apex vertex takes its slice's mean

                def per_vertex(a):
                    a = np.asarray(a, float).reshape(S * N)
                    return np.concatenate([a, np.full(extra, np.nanmean(a[-N:]) if np.isfinite(a[-N:]).any()
                                                      else np.nan)])
                for key, v in values.items():
                    _float_attr(me, key, per_vertex(v), "POINT")
                _color_attr(me, "parameter_color",
                            colormap.colors(per_vertex(values[shown]), lo, hi, range_name, mapping, steps), "POINT")
            made.append(me)
            obj = bpy.data.objects.new(f"LV {which}", me)
            made.append(obj)
            if extra is not None:
                _shape_keys(obj, pts[level], phase, extra, units_per_mm)
            obj["volumina_ranges"] = json.dumps(ranges)
            obj["volumina_levels"] = L
            objs[which] = obj
        v, f, fs, fl, fk = bullseye_mesh(S, N, L if stress_bands else 1, radius=60.0)
        me = _mesh("LV bull's-eye", v, f, units_per_mm)
        made.append(me)
        for key, vals in values.items():
            lv_of = lambda k: int(k.rsplit("_l", 1)[1]) if "_l" in k else 0  # noqa: E731
            if stress_bands:
                if not key.endswith("_l0"):
                    continue
                plain = key[:-3]
                stack = np.stack([values[f"{plain}_l{lv}"] for lv in range(L)])
                _float_attr(me, plain, stack[fl, fs, fk], "FACE")
                means = np.stack([aha.segment_means(values[f"{plain}_l{lv}"], seg) for lv in range(L)])
                _float_attr(me, plain + "_aha", means[fl, seg[fs, fk] - 1], "FACE")
            else:
                _float_attr(me, key, vals[fs, fk], "FACE")
                _float_attr(me, key + "_aha", aha.segment_means(vals, seg)[seg[fs, fk] - 1], "FACE")
            del lv_of
        _float_attr(me, "aha_segment", seg[fs, fk].astype(float), "FACE")
        face_vals = (np.stack([values[attr_name(parameter, lv, phase, L)] for lv in range(L)])[fl, fs, fk]
                     if stress_bands else values[shown][fs, fk])
        _color_attr(me, "parameter_color", colormap.colors(face_vals, lo, hi, range_name, mapping, steps), "FACE")
        bull = bpy.data.objects.new("LV bull's-eye", me)
        made.append(bull)
        # the AHA 17-segment plot: its own flat mesh, one mean per segment
        av, af, aseg = aha_plot_mesh(radius=60.0)
        ame = _mesh("LV AHA plot", av, af, units_per_mm)
        made.append(ame)
        for key, vals in values.items():
            means = aha.segment_means(vals, seg)
            _float_attr(ame, key, means[aseg - 1], "FACE")
        _float_attr(ame, "aha_segment", aseg.astype(float), "FACE")
        aha_obj = bpy.data.objects.new("LV AHA plot", ame)
        made.append(aha_obj)
        aha_obj.location = (0.25, 0.0, 0.0)
        bull["volumina_ranges"] = json.dumps(ranges)
        bull["volumina_levels"] = L
        bull["volumina_bands"] = bool(stress_bands)
        objs["epicardium"]["volumina_bands"] = bool(stress_bands)
        bull.location = (0.12, 0.0, 0.0)
        lens = None
        if lens_parameter:
            empty = bpy.data.objects.new("LV lens", None)
            made.append(empty)
            empty.empty_display_type = "SPHERE"
            empty.scale = (0.02,) * 3
            empty.location = bull.location
            llo, lhi = ranges[lens_parameter]
            lens = dict(empty=empty, attribute=attr_name(lens_parameter, level, phase, 1 if stress_bands else L),
                        lo=llo, hi=lhi, range_name="dark-yellow")
            objs["lens"] = empty
        shown_attr = attr_name(parameter, level, phase, 1 if stress_bands else L)
        mat = cardiac_material("Volumina LV", shown_attr, lo, hi, range_name, mapping, steps, lens=lens)
        made.append(mat)
        objs["epicardium"].data.materials.append(mat)
        bull_mat = mat.copy()               # its own: the bull's-eye may show AHA segment means
        bull_mat.name = "Volumina LV bull's-eye"
        made.append(bull_mat)
        bull.data.materials.append(bull_mat)
        aha_mat = cardiac_material("Volumina LV AHA plot", attr_name(parameter, level, phase, L), lo, hi,
                                   range_name, mapping, steps)
        made.append(aha_mat)
        aha_obj.data.materials.append(aha_mat)
        objs["aha"] = aha_obj
        objs["bullseye"] = bull
        for o in objs.values():
            context.collection.objects.link(o)
        return objs
    except BaseException:
        from .study_object import remove_made
        remove_made(made)
        raise


def refresh_cardiac(context) -> None:
    """Follow the Cardiac panel: the materials read the chosen parameter (of the chosen
    stress level and phase) through the chosen mapping and colors; the walls move to the
    phase (its frame). Nothing is recomputed."""
    s = context.scene.volumina_cardiac
    wall, bull = bpy.data.objects.get("LV epicardium"), bpy.data.objects.get("LV bull's-eye")
    if wall is None or bull is None:
        return
    ranges = json.loads(wall.get("volumina_ranges", "{}"))
    levels = int(wall.get("volumina_levels", 1))
    banded = bool(wall.get("volumina_bands", False))
    level = min(s.level, levels - 1)
    phases = max(1, len([k for k in wall.data.attributes.keys() if k.startswith("thickness_p")]) // (
        1 if banded else levels))
    phase = min(s.phase, phases - 1)
    name = attr_name(s.parameter, level, phase, 1 if banded else levels)
    lo, hi = ranges.get(s.parameter, (0.0, 1.0))
    from ..shaders.cardiac_material import set_mapping, set_ramp
    targets = [(wall, ""), (bull, "_aha" if s.aha_segments else "")]
    aha_plot = bpy.data.objects.get("LV AHA plot")
    if aha_plot is not None:
        targets.append((aha_plot, ""))
    for obj, suffix in targets:
        mat = obj.data.materials[0]
        nodes = mat.node_tree.nodes
        nodes["Parameter"].attribute_name = name + suffix
        set_mapping(nodes["Mapping"], lo, hi, s.mapping.lower(), s.steps,
                    s.p_left if s.mapping == "SMOOTHSTEP" else None,
                    s.p_right if s.mapping == "SMOOTHSTEP" else None)
        set_ramp(nodes["Color range"], s.color_range)
        if obj is aha_plot and banded:
            nodes["Parameter"].attribute_name = attr_name(s.parameter, level, phase, levels)
        if "Lens parameter" in nodes and s.lens_parameter != "NONE":
            nodes["Lens parameter"].attribute_name = attr_name(s.lens_parameter, level, phase,
                                                               1 if banded else levels) + suffix
            llo, lhi = ranges.get(s.lens_parameter, (0.0, 1.0))
            set_mapping(nodes["Lens mapping"], llo, lhi, "linear")
            set_ramp(nodes["Lens colors"], s.lens_range)
    if wall.data.shape_keys is not None:
        context.scene.frame_set(phase + 1)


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
    stress_bands: bpy.props.BoolProperty(name="Stress bands", default=False,
                                         description="One sub-band per stress level on every slice band")
    lens_parameter: bpy.props.EnumProperty(name="Lens", items=[("NONE", "No lens", "")] + [
        (p, p.capitalize(), f"Show {p} inside the lens") for p in PARAMETERS], default="NONE")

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
                     self.mapping, self.steps, stress_bands=self.stress_bands,
                     lens_parameter=None if self.lens_parameter == "NONE" else self.lens_parameter)
        except VoluminaError as err:
            self.report({"ERROR"}, f"Volumina: {err}")
            return {"CANCELLED"}
        for note in params.notes:
            self.report({"WARNING"}, f"Volumina: {note}")
        return {"FINISHED"}


CLASSES = (VOLUMINA_OT_build_lv,)
