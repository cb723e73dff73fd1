"""The LV and bull's-eye in Blender: attributes, colors, shape keys, editable mapping, a
small render per engine, and clean failure."""
import json
import os
import struct

import numpy as np
import pytest
import trimesh
from helpers.cli import run_cli
from helpers.layout import draw_panel

from volumina.core.cardiac import aha, colormap
from volumina.core.cardiac.phantom import PhantomSpec, lv_phantom
from volumina.panels.cardiac_panel import VOLUMINA_PT_cardiac


def _triangles(me):
    co = np.empty(len(me.vertices) * 3)
    me.vertices.foreach_get("co", co)
    tris = [[p.vertices[0], p.vertices[i], p.vertices[i + 1]] for p in me.polygons
            for i in range(1, len(p.vertices) - 1)]
    return co.reshape(-1, 3), np.array(tris)


def build(bpy, **kw):
    args = dict(phases=8, slices=6, points=32, parameter="thickening", color_range="red-blue")
    args.update(kw)
    assert bpy.ops.volumina.build_lv(**args) == {"FINISHED"}
    return {k: bpy.data.objects[f"LV {k}"] for k in ("epicardium", "endocardium", "bull's-eye")}


def attr(me, name):
    a = me.attributes[name]
    out = np.empty(len(a.data), np.float32)
    a.data.foreach_get("value", out)
    return out


def test_lv_meshes_carry_parameters_colors_and_shape_keys(scene, bl):
    objs = build(bl)
    epi, bull = objs["epicardium"], objs["bull's-eye"]
    me = epi.data
    dome = 3                                                   # the apical dome's rings, then its tip
    assert len(me.vertices) == 6 * 32 + dome * 32 + 1 and len(me.polygons) == (5 + dome) * 32 + 32
    assert trimesh.Trimesh(*_triangles(me)).is_winding_consistent
    th = attr(me, "thickening")
    assert th.shape == (len(me.vertices),) and np.isfinite(th).all()
    lo, hi = json.loads(epi["volumina_ranges"])["thickening"]      # the legend's nice range
    assert lo <= np.percentile(th, 2) and np.percentile(th, 98) <= hi
    col = np.empty(len(me.vertices) * 4, np.float32)
    me.color_attributes["parameter_color"].data.foreach_get("color", col)
    want = colormap.colors(th, lo, hi, "red-blue")
    np.testing.assert_allclose(col.reshape(-1, 4)[:-1, :3], want[:-1], atol=1e-5)
    assert {f"thickness_p{p:02d}" for p in range(8)} <= set(me.attributes.keys())
    keys = me.shape_keys
    assert keys is not None and not keys.use_relative and len(keys.key_blocks) == 9
    co = lambda k: np.array([v.co[:] for v in keys.key_blocks[k].data])  # noqa: E731
    moved = np.linalg.norm(co("phase 01") - co("phase 05"), axis=1)
    assert moved.max() > 0.002                               # > 2 mm between diastole and systole
    assert keys.animation_data is not None                    # eval_time keyframed over the cycle
    assert len(bull.data.polygons) == 6 * 32 and len(attr(bull.data, "thickening")) == 6 * 32
    nodes = epi.data.materials[0].node_tree.nodes
    assert nodes["Parameter"].attribute_name == "thickening"
    assert nodes["Mapping"].interpolation_type == "LINEAR" and len(nodes["Color range"].color_ramp.elements) == 2


def render_top(bpy, engine, obj, path):
    sc = bpy.context.scene
    cam = bpy.data.objects.new("Top", bpy.data.cameras.new("Top"))
    sc.collection.objects.link(cam)
    cam.data.type, cam.data.ortho_scale = "ORTHO", 0.13
    cam.location = (obj.location.x, obj.location.y, 1.0)
    if sc.world is None:
        sc.world = bpy.data.worlds.new("World")
    saved = [(sc, "camera", sc.camera), (sc.render, "engine", sc.render.engine),
             (sc.render, "resolution_x", sc.render.resolution_x), (sc.render, "resolution_y", sc.render.resolution_y),
             (sc.render, "resolution_percentage", sc.render.resolution_percentage),
             (sc.render.image_settings, "file_format", sc.render.image_settings.file_format),
             (sc.view_settings, "view_transform", sc.view_settings.view_transform),
             (sc.cycles, "samples", sc.cycles.samples), (sc.eevee, "taa_render_samples", sc.eevee.taa_render_samples),
             (sc.render, "filepath", sc.render.filepath)]
    try:
        sc.camera, sc.render.engine = cam, engine
        sc.render.resolution_x = sc.render.resolution_y = 64
        sc.render.resolution_percentage = 100
        sc.render.image_settings.file_format = "OPEN_EXR"
        sc.view_settings.view_transform = "Standard"
        sc.cycles.samples, sc.eevee.taa_render_samples = 4, 4
        sc.render.filepath = str(path)
        bpy.ops.render.render(write_still=True)
    finally:
        for o, a, v in saved:
            setattr(o, a, v)
        bpy.data.objects.remove(cam)
    img = bpy.data.images.load(str(path))
    px = np.array(img.pixels[:], np.float32).reshape(64, 64, 4)[::-1]
    bpy.data.images.remove(img)
    return px


@pytest.mark.parametrize("engine", ["CYCLES", "BLENDER_EEVEE"])
def test_bullseye_render_shows_the_hypokinetic_region_in_blue(scene, bl, tmp_path, engine):
    """Red-blue thickening (red high): the phantom's hypokinetic sector (centred at 90
    degrees, slices 3-7) renders blue, the normal wall opposite (180 degrees) red."""
    objs = build(bl, slices=8, points=64)
    for name in ("epicardium", "endocardium"):
        objs[name].hide_render = True
    px = render_top(bl, engine, objs["bull's-eye"], tmp_path / "bull.exr")

    def at(angle_deg, radius_mm):
        plot = 120.0 + angle_deg          # AHA layout: the reference at 120 degrees, septum towards 180
        dx = radius_mm * np.cos(np.radians(plot)) * 0.001
        dy = radius_mm * np.sin(np.radians(plot)) * 0.001
        col, row = int(32 + dx / 0.13 * 64), int(32 - dy / 0.13 * 64)
        return px[row - 1:row + 2, col - 1:col + 2, :3].reshape(-1, 3).mean(axis=0)
    ring = 60 * (1 - 4.5 / 8)                      # slice 5's ring radius, mm
    hypo, normal = at(90, ring), at(180, ring)
    assert hypo[2] > 2 * hypo[0] + 0.02, hypo
    assert normal[0] > 2 * normal[2] + 0.02, normal


def test_bad_folder_builds_nothing(scene, bl, tmp_path):
    before = set(bl.data.objects.keys()), set(bl.data.meshes.keys())
    with pytest.raises(RuntimeError, match="no DICOM files"):
        bl.ops.volumina.build_lv(source="sunnybrook", path=str(tmp_path))
    assert (set(bl.data.objects.keys()), set(bl.data.meshes.keys())) == before


def test_stress_bands_and_lens(scene, bl, tmp_path):
    """5D phantom: every bull's-eye ring holds one sub-band per stress level (the
    hypokinetic region loses thickening under stress); inside the lens the second
    parameter shows with the second range (green appears; red-blue has none)."""
    objs = build(bl, slices=6, points=32, levels=2, stress_bands=True, lens_parameter="speed")
    bull = objs["bull's-eye"]
    assert len(bull.data.polygons) == 6 * 2 * 32
    th = attr(bull.data, "thickening").reshape(12, 32)         # rings: slice-major, level-minor
    hypo = slice(6, 10)                                        # points near 90 degrees of 32
    assert th[2 * 3 + 1, hypo].mean() < th[2 * 3, hypo].mean()   # slice 4: level 2 below level 1
    assert th[2 * 3 + 1, 20:28].mean() > th[2 * 3, 20:28].mean()  # normal wall: more under stress
    nodes = bull.data.materials[0].node_tree.nodes
    assert nodes["Lens"].object == bl.data.objects["LV lens"]
    assert nodes["Lens parameter"].attribute_name == "speed"
    for name in ("epicardium", "endocardium"):
        objs[name].hide_render = True
    px = render_top(bl, "BLENDER_EEVEE", bull, tmp_path / "lens.exr")
    # inside the 20 mm lens: the apical ring's inner part (its centre, the apex, is empty: the
    # phantom has no apical cap)
    centre = np.concatenate([px[32, 22:24, :3], px[32, 40:42, :3], px[22:24, 32, :3]]).mean(axis=0)
    rim = px[32, 6:9, :3].mean(axis=0)                             # 50 mm out, outside it
    green = lambda c: c[1] / max(c.sum(), 1e-6)  # noqa: E731  (share of green)
    assert green(centre) > 0.15 and green(rim) < 0.05, (centre, rim)


def test_cardiac_panel_settings_drive_the_materials(scene, bl):
    objs = build(bl, lens_parameter="thickness")
    s = bl.context.scene.volumina_cardiac
    wall = objs["epicardium"].data.materials[0].node_tree.nodes
    bull = objs["bull's-eye"].data.materials[0].node_tree.nodes
    try:
        s.parameter, s.mapping, s.steps = "speed", "discrete", 4
        assert wall["Parameter"].attribute_name == "speed"
        assert wall["Mapping"].interpolation_type == "STEPPED" and wall["Mapping"].inputs["Steps"].default_value == 3
        s.aha_segments = True
        assert bull["Parameter"].attribute_name == "speed_aha" and wall["Parameter"].attribute_name == "speed"
        s.parameter, s.phase = "thickness", 4                   # phases numbered from 1
        assert wall["Parameter"].attribute_name == "thickness_p03" and bl.context.scene.frame_current == 4
        s.color_range = "blue-white-red"
        assert len(wall["Color range"].color_ramp.elements) == 3
        s.lens_parameter = "mmt"
        assert wall["Lens parameter"].attribute_name == "mmt"
        aha_vals = attr(objs["bull's-eye"].data, "thickening_aha")
        assert len(np.unique(np.round(aha_vals, 6))) <= 17
    finally:
        s.parameter, s.mapping, s.phase, s.aha_segments, s.lens_parameter = "thickening", "linear", 1, False, "NONE"
        s.color_range = "red-blue"
    layout = draw_panel(VOLUMINA_PT_cardiac, bl.context)
    drawn = [op for op, _ in layout.ops] + [name for name, _ in layout.props]
    want = {"volumina.build_lv", "parameter", "mapping", "color_range", "level", "phase", "lens_parameter"}
    assert want <= set(drawn)


def test_cli_cardiac_figure_and_bad_input(tmp_path):
    def run(*args):
        return run_cli("cardiac-figure", *args)
    out = tmp_path / "fig.png"
    ok = run("--phantom", "--parameter", "speed", "--mapping", "discrete", "--lens", "thickening",
             "--size", "320", "--dpi", "40", "--points", "64", "--export-mesh", str(tmp_path / "lv.ply"), "--out",
             str(out))
    assert ok.returncode == 0, ok.stderr[-2000:]
    assert trimesh.load(str(tmp_path / "lv.ply")).is_watertight
    img = bl_image_size(out)
    assert img == (320, 160)
    missing = run("--sunnybrook", str(tmp_path / "nothing"), "--out", str(tmp_path / "x.png"))
    assert missing.returncode == 2 and "no DICOM files" in missing.stderr
    bad = run("--phantom", "--range", "rainbow", "--out", str(tmp_path / "y.png"))
    assert bad.returncode == 2 and "invalid choice: 'rainbow'" in bad.stderr
    assert not (tmp_path / "x.png").exists() and not (tmp_path / "y.png").exists()


def bl_image_size(path):
    with open(path, "rb") as f:
        head = f.read(24)
    return struct.unpack(">II", head[16:24])


def test_aha_plot_has_17_segments_with_their_means(scene, bl):
    objs = build(bl, slices=8, points=48)
    plot = bl.data.objects["LV AHA plot"]
    seg = attr(plot.data, "aha_segment").astype(int)
    assert set(np.unique(seg)) == set(range(1, 18))
    vals = attr(plot.data, "thickening")
    means = {k: np.unique(np.round(vals[seg == k], 6)) for k in range(1, 18)}
    assert all(len(m) == 1 for m in means.values())          # one value per segment
    wall = objs["bull's-eye"].data
    per_face = attr(wall, "thickening").reshape(8, 48)
    study, _ = lv_phantom(PhantomSpec(phases=8, slices=8, points=48))
    want = aha.segment_means(per_face, aha.segments(8, 48, 1, aha.slice_rings_of(study)))
    np.testing.assert_allclose([means[k][0] for k in range(1, 18)], want, rtol=1e-5)
    # the hypokinetic sector (around 90 degrees: anteroseptal/inferoseptal, mid) is lowest
    assert int(np.argmin(want[6:12])) + 7 in (8, 9)
    assert plot.data.materials[0].node_tree.nodes["Parameter"].attribute_name == "thickening"


def test_a_second_lv_keeps_the_first_as_it_was(scene, bl):
    """Each LV owns its materials and the panel edits one LV: building a second (another
    parameter) and changing the panel leaves the first showing what it showed; selecting the
    first makes the panel edit it."""
    from volumina.services.cardiac import current_lv
    first = build(bl, parameter="thickness")
    shown = first["epicardium"].data.materials[0].node_tree.nodes["Parameter"].attribute_name
    s = bl.context.scene.volumina_cardiac
    try:
        assert bl.ops.volumina.build_lv(phases=8, slices=6, points=32, parameter="speed") == {"FINISHED"}
        second = current_lv(bl.context)
        assert second["epicardium"] != first["epicardium"]
        assert first["epicardium"].data.materials[0] != second["epicardium"].data.materials[0]
        assert first["epicardium"].data.materials[0].node_tree.nodes["Parameter"].attribute_name == shown
        s.parameter = "mmt"
        assert second["epicardium"].data.materials[0].node_tree.nodes["Parameter"].attribute_name == "mmt"
        assert first["epicardium"].data.materials[0].node_tree.nodes["Parameter"].attribute_name == shown
        bl.context.view_layer.objects.active = first["bull's-eye"]
        assert current_lv(bl.context)["epicardium"] == first["epicardium"]
        s.parameter = "speed"
        assert first["epicardium"].data.materials[0].node_tree.nodes["Parameter"].attribute_name == "speed"
        assert "Showing LV epicardium" in draw_panel(VOLUMINA_PT_cardiac, bl.context).labels
    finally:
        s.parameter = "thickening"


def test_the_cardiac_panel_stays_out_of_a_ct_session(scene, bl):
    assert bl.ops.volumina.load_sample(sample="phantom", phantom_size=24) == {"FINISHED"}
    assert draw_panel(VOLUMINA_PT_cardiac, bl.context) is None
    build(bl)
    assert draw_panel(VOLUMINA_PT_cardiac, bl.context) is not None


def test_a_study_whose_pairs_all_cross_says_so_with_its_files(scene, bl):
    """Epicardia from another study: every pair of a phase crosses and is left out; building
    that phase says exactly that, names the pairs' files and the phases that can be built."""
    from volumina.core.cardiac.parameters import wall_parameters
    from volumina.core.cardiac.study import CardiacStudy
    from volumina.core.errors import VoluminaError
    from volumina.services.cardiac import build_lv

    def circle(r, n=48, dx=0.0):
        t = np.linspace(0, 2 * np.pi, n, endpoint=False)
        return np.stack([dx + r * np.cos(t), r * np.sin(t)], 1)
    planes = np.array([[[0.0, 0.0, -10.0 * s], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]] for s in range(3)])
    good = [circle(20.0) for _ in range(3)], [circle(26.0) for _ in range(3)]
    crossed = [circle(20.0) for _ in range(3)], [circle(15.0, dx=12.0) for _ in range(3)]
    study = CardiacStudy(endo=[[crossed[0], good[0]]], epi=[[crossed[1], good[1]]], planes=planes,
                         sources={(k, 0, 0, s): f"{k}{s}.txt" for k in ("endo", "epi") for s in range(3)}).validate()
    params = wall_parameters(study, points=32)
    with pytest.raises(VoluminaError) as err:
        build_lv(bl.context, study, params, "thickness", 0, 0)
    text = str(err.value)
    assert "3 pair(s) there cross" in text and "endo0.txt" in text and "phases with both contours" in text
    assert text.endswith(": 2")


def test_export_model_from_the_panel_is_the_lv_as_shown(scene, bl, tmp_path):
    """The Cardiac panel's Export Model: the LV closed into one wall, each vertex in the
    color the panel's parameter, mapping and colors give its value; the phases as glTF
    morph targets."""
    objs = build(bl, phases=8, slices=6, points=32)
    s = bl.context.scene.volumina_cardiac
    s.parameter, s.color_range, s.mapping, s.steps = "speed", "viridis", "discrete", 6
    try:
        out = tmp_path / "lv.ply"
        assert bl.ops.volumina.export_lv_model(filepath=str(out), web_page=False) == {"FINISHED"}
        mesh = trimesh.load(str(out), process=False)
        assert mesh.is_watertight and mesh.volume > 0
        epi, endo = objs["epicardium"].data, objs["endocardium"].data
        values = np.concatenate([attr(epi, "speed"), attr(endo, "speed")])
        data = json.loads(objs["epicardium"]["volumina_ranges"])["speed"]
        lo, hi = colormap.round_classes(*data, 6)             # a discrete map's round class edges, as the figure
        want = colormap.colors(values, lo, hi, "viridis", "discrete", 6)
        from volumina.core.io.png import to_srgb8
        np.testing.assert_array_equal(mesh.visual.vertex_colors[:, :3], to_srgb8(want[None])[0])
        assert len(np.unique(mesh.visual.vertex_colors[:, :3], axis=0)) <= 6 + 1      # six classes (+ no value)
        assert (tmp_path / "lv_legend.png").exists()
        glb = tmp_path / "lv.glb"
        assert bl.ops.volumina.export_lv_model(filepath=str(glb), web_page=True) == {"FINISHED"}
        assert (tmp_path / "lv.html").exists()
        loaded = trimesh.load(str(glb))
        assert len(loaded.geometry) == 1
        bad = bl.ops.volumina.export_lv_model
        with pytest.raises(RuntimeError, match="writes .glb, .ply, .stl, .obj"):
            bad(filepath=str(tmp_path / "lv.fbx"), web_page=False)
    finally:
        s.parameter, s.color_range, s.mapping, s.steps = "thickening", "red-blue", "linear", 5


def test_crossing_contours_are_named_by_figure_and_report(tmp_path):
    """Contours whose endocardium runs outside its epicardium everywhere: the figure and the
    report both refuse (exit 2), say the pairs cross and name their files; nothing written."""
    def circle(r, n=32):
        a = 2 * np.pi * np.arange(n) / n
        return np.stack([r * np.cos(a), r * np.sin(a)], 1).tolist()
    doc = {"format": "volumina-cardiac", "version": 1, "name": "crossed", "times_ms": [0, 400],
           "planes": [[[0, 0, 10 * s], [1, 0, 0], [0, 1, 0]] for s in range(3)],
           "levels": [{"phases": [{"slices": [{"endo": circle(30), "epi": circle(25)} for _ in range(3)]}
                                  for _ in range(2)]}]}
    src = tmp_path / "crossed.json"
    src.write_text(json.dumps(doc))
    fig = run_cli("cardiac-figure", "--contours", src, "--out", tmp_path / "x.png")
    rep = run_cli("cardiac-report", "--contours", src, "--json", tmp_path / "x.json")
    for done in (fig, rep):
        assert done.returncode == 2, done.stderr[-1500:]
        assert "cross" in done.stderr and "crossed.json levels[0].phases[0].slices[0].endo" in done.stderr
        assert done.stderr.count("\n") == 1                       # one line
    assert not (tmp_path / "x.png").exists() and not (tmp_path / "x.json").exists()


def test_a_missing_output_folder_is_an_error_not_made(tmp_path):
    out = tmp_path / "no" / "such" / "fig.png"
    done = run_cli("cardiac-figure", "--phantom", "--size", "400", "--dpi", "60", "--out", out)
    assert done.returncode == 2 and "does not exist" in done.stderr and str(tmp_path / "no" / "such") in done.stderr
    assert not (tmp_path / "no").exists()


def _bends(me) -> np.ndarray:
    """Degrees between the normals of each pair of faces sharing an edge."""
    me.calc_loop_triangles()
    tri = np.empty(len(me.loop_triangles) * 3, np.int32)
    me.loop_triangles.foreach_get("vertices", tri)
    tri = tri.reshape(-1, 3)
    co = np.empty(len(me.vertices) * 3)
    me.vertices.foreach_get("co", co)
    v = co.reshape(-1, 3)[tri]
    n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-30)
    edges = {}
    for f, t in enumerate(tri):
        for a, b in ((t[0], t[1]), (t[1], t[2]), (t[2], t[0])):
            edges.setdefault((min(a, b), max(a, b)), []).append(f)
    pairs = np.array([fs for fs in edges.values() if len(fs) == 2])
    return np.degrees(np.arccos(np.clip((n[pairs[:, 0]] * n[pairs[:, 1]]).sum(axis=1), -1, 1)))


def test_the_wall_is_smooth_between_few_slices(scene, bl, tmp_path):
    """A real case of 9 slices (Sunnybrook SC-HF-I-2, else a 9-slice phantom): the wall as
    shown (Catmull-Clark over the rings) bends at most a third as sharply between faces as
    the rings' own mesh, whose kinks at the slices made the outline zigzag."""
    from helpers.paths import SUNNYBROOK_CASES
    case = os.path.join(SUNNYBROOK_CASES, "SC-HF-I-2")
    if os.path.isdir(case):
        assert bl.ops.volumina.build_lv(source="sunnybrook", path=case, parameter="thickness") == {"FINISHED"}
        objs = {"epicardium": bl.data.objects["LV epicardium"]}
    else:
        objs = build(bl, slices=9)
    wall = objs["epicardium"]
    assert any(m.type == "SUBSURF" and m.levels >= 2 for m in wall.modifiers)
    shown = wall.evaluated_get(bl.context.evaluated_depsgraph_get()).to_mesh()
    try:
        smooth = np.percentile(_bends(shown), 99)
    finally:
        wall.evaluated_get(bl.context.evaluated_depsgraph_get()).to_mesh_clear()
    rough = np.percentile(_bends(wall.data), 99)
    assert smooth < rough / 3, (smooth, rough)
