"""Cardiac studies in Blender: reading any supported source, the wall parameters, and the LV
wall and bull's-eye plot as meshes carrying them as attributes, colored by materials whose
mapping stays editable (Attribute -> Map Range -> Color Ramp), animated over the cycle by
shape keys. The Build operator, the panel's properties and the command line call these.

Attributes: on the walls one float per vertex and parameter ('thickness' of the shown
phase and 'thickness_pNN' per phase, 'thickening', 'mmt', 'speed'), on the bull's-eye one
float per face; 'parameter_color' holds the core mapping's colors of the current choice
(the material computes the same from the attribute, so either can be shown).
"""
from __future__ import annotations

import json
from dataclasses import dataclass, replace

import bpy
import numpy as np

from ..core.cardiac import aha, colormap
from ..core.cardiac.geometry import aha_plot_mesh, banded_wall_mesh, bullseye_mesh, wall_mesh
from ..core.cardiac.io_masks import read_label_nifti
from ..core.cardiac.io_sunnybrook import read_sunnybrook
from ..core.cardiac.io_volumina import read_study
from ..core.cardiac.orientation import orientation_of
from ..core.cardiac.parameters import PARAMETERS, wall_parameters
from ..core.cardiac.phantom import PhantomSpec, lv_phantom
from ..core.cardiac.phases import ed_es
from ..core.cardiac.strain import segment_strain
from ..core.errors import VoluminaError
from ..core.ticks import data_range
from ..core.vocabulary import Term, Vocabulary
from ..shaders.cardiac_material import cardiac_material, set_mapping, set_ramp
from .blender_data import Made
from .meshes import color_attribute, float_attribute, mesh_from_arrays

SMOOTH_LEVELS = 2             # Catmull-Clark levels of the walls (16 faces for each quad of the rings)
DOME_RINGS = 3                # rings of the walls' apical dome (core/cardiac/geometry.py apex_dome)
LV_INFO = "volumina_lv"       # on the epicardium: the study's name, phases, ED/ES, orientation
SOURCES = Vocabulary("cardiac source", [
    Term("phantom", "Phantom", "The synthetic LV with a hypokinetic, a dyssynchronous and a fast region"),
    Term("sunnybrook", "Sunnybrook case", "A Sunnybrook case folder (dicom/, i-contours/, o-contours/)"),
    Term("contours", "Volumina contours", "Volumina's .json / .npz contours (core/cardiac/io_volumina.py)"),
    Term("labels", "Label map", "A NIfTI label map, 3D or 4D (choose its label convention)"),
])


@dataclass
class CardiacSource:
    """Where a cardiac study comes from: ``kind`` (SOURCES) and its path; the phantom's
    shape; a label map's convention."""
    kind: str = "phantom"
    path: str = ""
    convention: str = "acdc"
    phases: int = 20
    slices: int = 10
    levels: int = 1
    septum_angle: float | None = None   # degrees as displayed (core/cardiac/orientation.py)


def load_cardiac(source: CardiacSource):
    """The CardiacStudy of ``source`` (read and checked; a septum angle given is recorded
    where the study has no RV to orient it by)."""
    SOURCES[source.kind]
    if source.kind == "phantom":
        if not 1 <= source.levels <= 8 or not 2 <= source.phases <= 200 or not 2 <= source.slices <= 64:
            raise VoluminaError("the phantom has 1 to 8 stress levels, 2 to 200 phases and 2 to 64 slices")
        study = lv_phantom(PhantomSpec(phases=source.phases, slices=source.slices, levels=source.levels))[0]
        study.validate()
    elif not source.path:
        raise VoluminaError(f"a {SOURCES[source.kind].label.lower()} needs its path")
    elif source.kind == "sunnybrook":
        study = read_sunnybrook(source.path)
    elif source.kind == "contours":
        study = read_study(source.path)
    else:
        study = read_label_nifti(source.path, source.convention)
    if source.septum_angle is not None:
        if "orientation" in study.meta:
            study.notes.append("the septum angle given was not used: the study's RV insertions place segment 1")
        else:
            study.meta["septum_angle_deg"] = float(source.septum_angle)
            study.meta["septum_angle_from"] = "as given"
    return study


def default_phase(study, params, points: int) -> int:
    """The phase shown when none is asked for: end-diastole when both contours exist there
    on at least two slices, else the first phase where they do (Sunnybrook has epicardia
    at end-diastole only)."""
    complete = [ph for ph in range(study.phases) if np.isfinite(params.thickness[0, ph]).sum() >= 2 * points]
    ed, _, _ = ed_es(study)
    if ed is not None and ed in complete:
        return ed
    return complete[0] if complete else 0


def default_parameter(params) -> tuple[str, str | None]:
    """(parameter, note): percent systolic thickening where the study has both contours at
    end-diastole and end-systole, else wall thickness (with a note saying why)."""
    if params.percent is not None and np.isfinite(params.percent).any():
        return "percent", None
    return "thickness", ("systolic thickening needs both contours at end-diastole and end-systole, which this "
                         "study lacks (it has no epicardium at end-systole): showing end-diastolic wall thickness")


def study_parameters(source: CardiacSource, points: int = 128):
    """(study, WallParameters) of a source."""
    study = load_cardiac(source)
    return study, wall_parameters(study, points=points)


def too_few_slices(study, params, level: int, phase: int, count: int) -> str:
    """Why a phase cannot be built (fewer than two slices with both contours), naming the
    pairs that crossed and the phases that can be."""
    ed, es, _ = ed_es(study)
    name = " (end-diastole)" if phase == ed else " (end-systole)" if phase == es else ""
    crossed = [w for (lv, ph, _), w in sorted(study.left_out.items()) if lv == level and ph == phase]
    usable = [ph + 1 for ph in range(study.phases)
              if (~np.isnan(params.epi_points[level, ph]).any(axis=(1, 2))).sum() >= 2]
    if crossed:
        text = (f"phase {phase + 1}{name} has {count} slice(s) with both contours: {len(crossed)} pair(s) there "
                f"cross (the endocardium runs outside the epicardium), so they were left out: "
                f"{'; '.join(crossed[:3])}{' ...' if len(crossed) > 3 else ''}; are these contours of one study?")
    else:
        text = f"phase {phase + 1}{name} has both contours on {count} slice(s); a left ventricle needs two"
    return text + (f"; phases with both contours on two slices or more: {', '.join(map(str, usable[:12]))}"
                   if usable else "; no phase of the study has both contours on two slices")


def nothing_measured(study, params) -> str | None:
    """Why nothing of ``study`` can be measured (no slice of any phase has both contours),
    naming the pairs left out because they cross; None when something can."""
    if np.isfinite(params.thickness).any():
        return None
    crossed = [w for _, w in sorted(study.left_out.items())]
    if crossed:
        return (f"nothing to measure: no slice has both contours in any phase; {len(crossed)} pair(s) cross (the "
                f"endocardium runs outside the epicardium) and were left out: {'; '.join(crossed[:3])}"
                f"{' ...' if len(crossed) > 3 else ''}; are these contours of one study?")
    return ("nothing to measure: no slice has both an endocardium and an epicardium in any phase; give the "
            "epicardium too (a wall is measured between the two)")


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
        for name in PARAMETERS.names()[1:]:
            out[attr_name(name, lv, None, levels)] = getattr(params, name)[lv]
    return out


def _ranges(values: dict) -> dict:
    """A shared color range per parameter (all levels and phases, so colors compare across
    them): the 2nd to 98th percentile widened to the nearest nice ticks (core/ticks.py
    data_range), so one outlier never stretches the legend and the legend is not much
    wider than the data."""
    groups = {}
    for k, v in values.items():
        groups.setdefault(k.split("_")[0], []).append(np.ravel(v))
    out = {}
    for g, vs in groups.items():
        lo, hi, _ = data_range(np.concatenate(vs))
        out[g] = (lo, hi)
    return out


LV_KEY, LV_ROLE = "volumina_lv_number", "volumina_lv_part"   # on each object of an LV: its number, its part


@dataclass
class _LVValues:
    """What every part of an LV shows, computed once: the slices kept (both contours on the
    shown level and phase), their values per attribute name and ranges, AHA segments."""
    params: object
    rings: np.ndarray
    levels: int
    values: dict            # attribute name -> (slices, points)
    ranges: dict            # parameter -> (lo, hi)
    parameter: str          # the parameter colored
    shown: str              # its attribute at the level and phase shown
    seg: np.ndarray         # (slices, points) AHA segment numbers
    ed: int | None
    es: int | None

    def segment_values(self, key, vals):
        """Per AHA segment: the mean, or for percent thickening the ratio of the means
        (as the report gives it)."""
        if key.split("_")[0] == "strain" and self.ed is not None and self.es is not None:
            lv = int(key.rsplit("_l", 1)[1]) if "_l" in key else 0
            mid = self.params.centerline[lv]
            return segment_strain(mid[self.ed], mid[self.es], self.seg)
        if key.split("_")[0] == "percent" and self.ed is not None and self.es is not None:
            lv = int(key.rsplit("_l", 1)[1]) if "_l" in key else 0
            return aha.segment_percent_change(self.params.thickness[lv, self.ed], self.params.thickness[lv, self.es],
                                              self.seg)
        return aha.segment_means(vals, self.seg)

    def level_stack(self, plain):
        """(levels, slices, points) of one parameter over every stress level."""
        return np.stack([self.values[f"{plain}_l{lv}"] for lv in range(self.levels)])


def build_lv(context, study, params, parameter="thickening", level=0, phase=0, range_name=colormap.DEFAULT_RANGE,
             mapping="linear", steps=5, units_per_mm=0.001, stress_bands=False, lens_parameter=None):
    """Add 'LV epicardium', 'LV endocardium' and "LV bull's-eye" (and a 'LV lens' Empty when
    ``lens_parameter`` is given); every datablock is removed again if anything fails.
    ``stress_bands`` (studies with several stress levels): each slice's band on the
    epicardium and each bull's-eye ring split into one sub-band per level. The bull's-eye
    is laid out as AHA's (anterior at the top, septum on the left). Returns the objects."""
    colors = (range_name, mapping, steps)
    with Made() as made:
        d = _lv_values(study, params, parameter, level, phase, stress_bands)
        objs = {which: _wall_object(made, d, which, pts, level, phase, units_per_mm, stress_bands, colors)
                for which, pts in (("epicardium", d.params.epi_points), ("endocardium", d.params.endo_points))}
        objs["bullseye"] = _bullseye_object(made, d, parameter, phase, units_per_mm, stress_bands, colors)
        objs["aha"] = _aha_object(made, d, units_per_mm)
        objs.update(_lv_materials(made, objs, d, parameter, level, phase, stress_bands, lens_parameter, colors))
        objs["epicardium"][LV_INFO] = json.dumps(_lv_info(study, d, parameter, level, phase))
        serial = 1 + max((int(o.get(LV_KEY, 0)) for o in bpy.data.objects), default=0)
        for role, o in objs.items():
            o[LV_KEY], o[LV_ROLE] = serial, role      # this LV's own: the panel edits one LV at a time
            context.collection.objects.link(o)
        if context.view_layer.objects.get(objs["epicardium"].name) is not None:
            context.view_layer.objects.active = objs["epicardium"]
        return objs


def _lv_values(study, params, parameter, level, phase, stress_bands) -> _LVValues:
    """The slices with both contours at ``level`` and ``phase`` and their values; an error
    when fewer than two remain or the parameter has no value."""
    keep = ~np.isnan(params.epi_points[level, phase]).any(axis=(1, 2)) & \
        ~np.isnan(params.endo_points[level, phase]).any(axis=(1, 2))
    if keep.sum() < 2:
        raise VoluminaError(too_few_slices(study, params, level, phase, int(keep.sum())))
    if stress_bands and study.levels < 2:
        raise VoluminaError("stress bands need a study with several stress levels")
    rings = aha.slice_rings_of(study)[keep]
    params = _slices_of(params, keep)
    values = all_values(params, study.levels)
    PARAMETERS[parameter]
    shown = attr_name(parameter, level, phase, study.levels)
    if not np.isfinite(values[shown]).any():
        raise VoluminaError(f"{parameter} could not be computed for this study: "
                            + "; ".join(params.notes or ["no values"]))
    S, N = values[shown].shape
    ed, es, _ = ed_es(study)
    return _LVValues(params, rings, study.levels, values, _ranges(values), parameter, shown,
                     aha.segments(S, N, params.septum_sign, rings), ed, es)


def _wall_object(made, d: _LVValues, which, pts, level, phase, units_per_mm, stress_bands, colors):
    """One wall (epicardium or endocardium) as a smooth mesh with every value as an
    attribute: per vertex (the apical dome's rings repeat the apical slice's, its tip their
    mean) with the phases as shape keys, or with stress bands one face band per level."""
    lo, hi = d.ranges[d.parameter]
    if stress_bands and which == "epicardium":
        verts, faces, fl, fs, fk = banded_wall_mesh(pts[:, phase])
        me = mesh_from_arrays(f"LV {which}", verts, faces, units_per_mm)
        me.shade_smooth()
        for key in d.values:
            if key.endswith("_l0"):
                float_attribute(me, key[:-3], d.level_stack(key[:-3])[fl, fs, fk], "FACE")
        dome = False
    else:
        verts, faces = wall_mesh(pts[level, phase], dome_rings=DOME_RINGS)
        me = mesh_from_arrays(f"LV {which}", verts, faces, units_per_mm)
        me.shade_smooth()                   # a smooth surface: lit for shape, no facets
        n = d.values[d.shown].shape[1]

        def per_vertex(a):
            a = np.asarray(a, float).reshape(-1)
            tip = np.nanmean(a[-n:]) if np.isfinite(a[-n:]).any() else np.nan
            return np.concatenate([a, np.tile(a[-n:], DOME_RINGS), [tip]])
        for key, v in d.values.items():
            float_attribute(me, key, per_vertex(v), "POINT")
        color_attribute(me, "parameter_color", colormap.colors(per_vertex(d.values[d.shown]), lo, hi, *colors), "POINT")
        dome = True
    made.append(me)
    obj = bpy.data.objects.new(f"LV {which}", me)
    made.append(obj)
    if dome:
        _shape_keys(obj, pts[level], phase, units_per_mm)
    # a smooth wall between the slices' rings (Catmull-Clark, Blender's own): no zigzag outline
    # on a study of a few slices; its values are interpolated with it, so colors stay smooth
    smooth = obj.modifiers.new("Smooth wall", "SUBSURF")
    smooth.levels = smooth.render_levels = SMOOTH_LEVELS
    obj["volumina_ranges"] = json.dumps(d.ranges)
    obj["volumina_levels"] = d.levels
    obj["volumina_units_per_mm"] = units_per_mm         # (services/cardiac_model.py reads the mesh back in mm)
    if which == "epicardium":
        obj["volumina_bands"] = bool(stress_bands)
    return obj
def _bullseye_object(made, d: _LVValues, parameter, phase, units_per_mm, stress_bands, colors):
    """The bull's-eye (AHA's layout): one face per slice and point, every value and its AHA
    segment mean as face attributes (with stress bands one sub-ring per level)."""
    L = d.levels
    v, f, fs, fl, fk = bullseye_mesh(*d.values[d.shown].shape, L if stress_bands else 1, radius=60.0,
                                     septum_sign=d.params.septum_sign, slice_rings=d.rings)
    me = mesh_from_arrays("LV bull's-eye", v, f, units_per_mm)
    made.append(me)
    for key, vals in d.values.items():
        if stress_bands:
            if not key.endswith("_l0"):
                continue
            plain = key[:-3]
            float_attribute(me, plain, d.level_stack(plain)[fl, fs, fk], "FACE")
            means = np.stack([d.segment_values(f"{plain}_l{lv}", d.values[f"{plain}_l{lv}"]) for lv in range(L)])
            float_attribute(me, plain + "_aha", means[fl, d.seg[fs, fk] - 1], "FACE")
        else:
            float_attribute(me, key, vals[fs, fk], "FACE")
            float_attribute(me, key + "_aha", d.segment_values(key, vals)[d.seg[fs, fk] - 1], "FACE")
    float_attribute(me, "aha_segment", d.seg[fs, fk].astype(float), "FACE")
    face_vals = (np.stack([d.values[attr_name(parameter, lv, phase, L)] for lv in range(L)])[fl, fs, fk]
                 if stress_bands else d.values[d.shown][fs, fk])
    lo, hi = d.ranges[parameter]
    color_attribute(me, "parameter_color", colormap.colors(face_vals, lo, hi, *colors), "FACE")
    bull = bpy.data.objects.new("LV bull's-eye", me)
    made.append(bull)
    bull["volumina_ranges"] = json.dumps(d.ranges)
    bull["volumina_levels"] = L
    bull["volumina_bands"] = bool(stress_bands)
    bull.location = (0.12, 0.0, 0.0)
    return bull


def _aha_object(made, d: _LVValues, units_per_mm):
    """The AHA 17-segment plot: its own flat mesh, one mean per segment."""
    av, af, aseg = aha_plot_mesh(radius=60.0)
    me = mesh_from_arrays("LV AHA plot", av, af, units_per_mm)
    made.append(me)
    for key, vals in d.values.items():
        float_attribute(me, key, d.segment_values(key, vals)[aseg - 1], "FACE")
    float_attribute(me, "aha_segment", aseg.astype(float), "FACE")
    obj = bpy.data.objects.new("LV AHA plot", me)
    made.append(obj)
    obj.location = (0.25, 0.0, 0.0)
    return obj


def _lv_materials(made, objs, d: _LVValues, parameter, level, phase, stress_bands, lens_parameter, colors) -> dict:
    """The walls', the bull's-eye's (its own: it may show segment means) and the AHA plot's
    materials, with the lens Empty when ``lens_parameter`` is given. Returns {'lens': Empty}
    or nothing."""
    lo, hi = d.ranges[parameter]
    extra, lens = {}, None
    if lens_parameter:
        empty = bpy.data.objects.new("LV lens", None)
        made.append(empty)
        empty.empty_display_type = "SPHERE"
        empty.scale = (0.02,) * 3
        empty.location = objs["bullseye"].location
        llo, lhi = d.ranges[lens_parameter]
        lens = dict(empty=empty, attribute=attr_name(lens_parameter, level, phase, 1 if stress_bands else d.levels),
                    lo=llo, hi=lhi, range_name="dark-yellow")
        extra["lens"] = empty
    shown_attr = attr_name(parameter, level, phase, 1 if stress_bands else d.levels)
    mat = cardiac_material("Volumina LV", shown_attr, lo, hi, *colors, lens=lens)
    made.append(mat)
    objs["epicardium"].data.materials.append(mat)
    bull_mat = mat.copy()
    bull_mat.name = "Volumina LV bull's-eye"
    made.append(bull_mat)
    objs["bullseye"].data.materials.append(bull_mat)
    aha_mat = cardiac_material("Volumina LV AHA plot", d.shown, lo, hi, *colors)
    made.append(aha_mat)
    objs["aha"].data.materials.append(aha_mat)
    return extra


def _lv_info(study, d: _LVValues, parameter, level, phase) -> dict:
    """What the LV keeps of its study (the panel, the figure and the report read it)."""
    return {
        "study": study.name, "phases": study.phases, "levels": d.levels, "phase": phase, "level": level,
        "ed": d.ed, "es": d.es, "parameter": parameter, "rings": [int(r) for r in d.rings],
        "points": int(d.values[d.shown].shape[1]), "dome_rings": DOME_RINGS,
        "modality": study.meta.get("modality", ""), "description": study.meta.get("description", ""),
        "patient": study.meta.get("patient", ""), "source": study.meta.get("source", ""),
        "septum_sign": int(d.params.septum_sign), "orientation": orientation_of(study).source,
        "phase_ms": float(np.median(np.diff(study.times))) if study.phases > 1 else None,
        "times_ms": (None if np.array_equal(study.times, np.arange(study.phases)) else
                     [float(t) for t in study.times]),          # (phase numbers only: no times known)
        "notes": list(d.params.notes)}


def current_lv(context) -> dict:
    """The LV the Cardiac panel shows and edits, {role: object} (roles as build_lv returns
    them): the one the active object belongs to, else the one built last; {} when there is
    none. Several LVs may share a file; each keeps its own materials and settings."""
    lvs: dict = {}
    for o in bpy.data.objects:
        if LV_KEY in o:
            lvs.setdefault(int(o[LV_KEY]), {})[str(o.get(LV_ROLE, ""))] = o
    active = getattr(context, "active_object", None)
    if active is not None and LV_KEY in active and int(active[LV_KEY]) in lvs:
        chosen = lvs[int(active[LV_KEY])]
    elif lvs:
        chosen = lvs[max(lvs)]
    else:   # an LV built before LVs were numbered: by its names
        chosen = {k: bpy.data.objects.get(n) for k, n in (
            ("epicardium", "LV epicardium"), ("endocardium", "LV endocardium"), ("bullseye", "LV bull's-eye"),
            ("lens", "LV lens"), ("aha", "LV AHA plot"))}
        chosen = {k: v for k, v in chosen.items() if v is not None}
    return chosen if "epicardium" in chosen and "bullseye" in chosen else {}


def lv_info(wall) -> dict:
    """What build_lv recorded on the epicardium about its study (for figures)."""
    return json.loads(wall.get(LV_INFO, "{}"))


def refresh_cardiac(context) -> None:
    """Follow the Cardiac panel: the materials read the chosen parameter (of the chosen
    stress level and phase) through the chosen mapping and colors; the walls move to the
    phase (its frame). Nothing is recomputed."""
    s = context.scene.volumina_cardiac
    lv = current_lv(context)
    if not lv:
        return
    wall, bull = lv["epicardium"], lv["bullseye"]
    ranges = json.loads(wall.get("volumina_ranges", "{}"))
    levels = int(wall.get("volumina_levels", 1))
    banded = bool(wall.get("volumina_bands", False))
    level = min(max(s.level, 1), levels) - 1          # the panel counts from 1
    phases = max(1, len([k for k in wall.data.attributes.keys() if k.startswith("thickness_p")]) // (
        1 if banded else levels))
    phase = min(max(s.phase, 1), phases) - 1
    name = attr_name(s.parameter, level, phase, 1 if banded else levels)
    lo, hi = ranges.get(s.parameter, (0.0, 1.0))
    targets = [(wall, ""), (bull, "_aha" if s.aha_segments else "")]
    aha_plot = lv.get("aha")
    if aha_plot is not None:
        targets.append((aha_plot, ""))
    for obj, suffix in targets:
        mat = obj.data.materials[0]
        nodes = mat.node_tree.nodes
        nodes["Parameter"].attribute_name = name + suffix
        set_mapping(nodes["Mapping"], lo, hi, s.mapping, s.steps,
                    s.p_left if s.mapping == "smoothstep" else None,
                    s.p_right if s.mapping == "smoothstep" else None)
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
    return replace(params, thickness=params.thickness[:, :, keep],
                   thickness_nearest=params.thickness_nearest[:, :, keep],
                   centerline=params.centerline[:, :, keep], epi_points=params.epi_points[:, :, keep],
                   endo_points=params.endo_points[:, :, keep], iterations=params.iterations[:, :, keep],
                   thickening=params.thickening[:, keep], max_phase=params.max_phase[:, keep],
                   mmt=params.mmt[:, keep], speed=params.speed[:, keep],
                   percent=None if params.percent is None else params.percent[:, keep],
                   strain=None if params.strain is None else params.strain[:, keep])


def _shape_keys(obj, pts_by_phase, shown, units_per_mm):
    """One absolute shape key per phase (the wall and its apical dome as that phase's
    contours make them), 'eval_time' keyframed over the scene's frames 1..P so the wall
    moves through the cycle on the timeline."""
    P = pts_by_phase.shape[0]
    if np.isnan(pts_by_phase).any():
        return                                   # phases without contours: no animation
    obj.shape_key_add(name="Basis", from_mix=False)
    for ph in range(P):
        key = obj.shape_key_add(name=f"phase {ph + 1:02d}", from_mix=False)
        pts = wall_mesh(pts_by_phase[ph], dome_rings=DOME_RINGS)[0]
        key.data.foreach_set("co", (pts * units_per_mm).astype(np.float32).ravel())
    keys = obj.data.shape_keys
    keys.use_relative = False
    blocks = keys.key_blocks
    for ph in range(P):
        keys.eval_time = blocks[f"phase {ph + 1:02d}"].frame
        keys.keyframe_insert("eval_time", frame=ph + 1)
    keys.eval_time = blocks[f"phase {shown + 1:02d}"].frame


