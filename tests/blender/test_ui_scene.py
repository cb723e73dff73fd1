"""The UI leaves the user's scene theirs: Render Study renders the scene as it is (its
camera, lights and world, each untouched, the output settings put back), Frame Study is its
own action, a look is one property change that sets lights, world and color management,
and an import into Blender's startup scene puts the startup Cube and camera out of the way
(and says so) so the first render shows the study."""
import os

import numpy as np
import pytest
import SimpleITK as sitk
import tifffile
from helpers.images import blender_pixels
from helpers.layout import LayoutRecorder, draw_panel
from mathutils import Matrix, Vector

from volumina.operators.cutters import VOLUMINA_OT_add_cutter
from volumina.operators.import_study import VOLUMINA_OT_import_volume, VOLUMINA_OT_load_sample
from volumina.panels import CLASSES
from volumina.panels.classify_panel import VOLUMINA_PT_appearance
from volumina.panels.import_study_panel import VOLUMINA_PT_study
from volumina.panels.render_panel import VOLUMINA_PT_lighting, VOLUMINA_PT_render
from volumina.services.framing import CAMERA_NAME
from volumina.services.render import ui_output_path
from volumina.services.study import Study
from volumina.shaders.looks import LIGHT_NAMES, LOOKS


def phantom(bl):
    assert bl.ops.volumina.load_sample(sample="phantom", phantom_size=32, preset="ct-bone") == {"FINISHED"}
    return bl.context.view_layer.objects.active


def users_scene(bl):
    """A camera, a light and a world color of the user's own, the camera looking at the study."""
    scene = bl.context.scene
    cam = bl.data.objects.new("My camera", bl.data.cameras.new("My camera"))
    scene.collection.objects.link(cam)
    eye = Vector((0.0, -0.9, 0.15))
    cam.matrix_world = Matrix.Translation(eye) @ (-eye).to_track_quat("-Z", "Y").to_matrix().to_4x4()
    scene.camera = cam
    light = bl.data.objects.new("My light", bl.data.lights.new("My light", "POINT"))
    light.data.energy = 123.0
    light.location = (0.3, -0.4, 0.5)
    scene.collection.objects.link(light)
    if scene.world is None:
        scene.world = bl.data.worlds.new("World")
    scene.world.node_tree.nodes["Background"].inputs["Color"].default_value = (0.2, 0.3, 0.4, 1.0)
    scene.render.resolution_x, scene.render.resolution_y = 1920, 1080
    bl.context.view_layer.update()
    return cam, light


def state(bl, cam, light):
    scene = bl.context.scene
    return (tuple(map(tuple, cam.matrix_world)), tuple(map(tuple, light.matrix_world)), light.data.energy,
            tuple(scene.world.node_tree.nodes["Background"].inputs["Color"].default_value), scene.camera.name,
            scene.render.resolution_x, scene.render.resolution_y, scene.render.engine,
            sorted(o.name for o in scene.objects))


@pytest.mark.parametrize("engine", ["volumina-gpu", "cycles"])
def test_render_study_twice_keeps_the_users_camera_light_and_world(scene, bl, tmp_path, engine):
    phantom(bl)
    cam, light = users_scene(bl)
    before = state(bl, cam, light)
    for i in range(2):
        path = str(tmp_path / f"{engine}{i}.png")
        assert bl.ops.volumina.render_study(filepath=path, engine=engine, size=32, samples=4) == {"FINISHED"}
        assert os.path.isfile(path)
        assert state(bl, cam, light) == before
    assert not [n for n in LIGHT_NAMES if n in bl.data.objects]
    px = blender_pixels(bl, path)
    assert px.shape[:2] == (32, 32)
    assert np.abs(px[12:20, 12:20, :3] - px[0, 0, :3]).max() > 10      # the user's camera sees the study


def test_frame_study_is_its_own_action(scene, bl):
    obj = phantom(bl)
    cam, light = users_scene(bl)
    mine = tuple(map(tuple, cam.matrix_world))
    assert bl.ops.volumina.frame_study() == {"FINISHED"}
    assert bl.context.scene.camera.name == CAMERA_NAME
    assert tuple(map(tuple, cam.matrix_world)) == mine                # the user's camera was not moved
    centre = sum((obj.matrix_world @ Vector(c) for c in obj.bound_box), Vector()) / 8
    view = bl.context.scene.camera.matrix_world.to_3x3() @ Vector((0, 0, -1))
    to_study = (centre - bl.context.scene.camera.matrix_world.translation).normalized()
    assert view.dot(to_study) > 0.99


def test_choosing_a_look_sets_lights_world_and_color_management(scene, bl):
    phantom(bl)
    s = bl.context.scene.volumina_render
    s.look = "cinematic"
    wanted = {name for name, _, _ in LOOKS.value("cinematic").lights}
    assert wanted and all(n in bl.context.scene.objects for n in wanted)
    assert bl.context.scene.view_settings.view_transform == LOOKS.value("cinematic").view_transform
    s.background = (0.5, 0.25, 0.125)
    color = bl.context.scene.world.node_tree.nodes["Background"].inputs["Color"].default_value
    assert tuple(color)[:3] == pytest.approx((0.5, 0.25, 0.125))
    s.look = "unshaded"
    assert not (wanted - {n for n, _, _ in LOOKS.value("unshaded").lights}) & set(bl.context.scene.objects.keys())


def test_an_import_into_the_startup_scene_shows_the_study(bl, tmp_path):
    bl.ops.wm.read_factory_settings()
    try:
        scene = bl.context.scene
        assert {"Cube", "Camera", "Light"} <= set(scene.objects.keys())
        phantom(bl)
        cube = scene.objects["Cube"]
        assert cube.hide_render and cube.hide_get()
        assert scene.camera.name == CAMERA_NAME
        assert scene.objects["Camera"].matrix_world.translation.length > 9       # not moved
        path = str(tmp_path / "startup.png")
        assert bl.ops.volumina.render_study(filepath=path, engine="cycles", size=32, samples=4) == {"FINISHED"}
        px = blender_pixels(bl, path)
        assert np.abs(px[12:20, 12:20, :3] - px[0, 0, :3]).max() > 10
    finally:
        bl.ops.wm.read_factory_settings(use_empty=True)


def test_a_users_own_scene_is_not_tidied(scene, bl):
    cube = bl.data.objects.new("Cube", bl.data.meshes.new("Cube"))      # not Blender's startup cube
    scene.collection.objects.link(cube)
    phantom(bl)
    assert not cube.hide_render


def test_the_panels_follow_the_work_with_the_controls_in_place(scene, bl, tmp_path):
    """Study > Appearance (look, preset, opacity; the tree editor a sub-panel) > Lighting >
    Render (engine, quality, output, size, Frame, Render; outlines and post-processing as
    sub-panels), in that order in the sidebar; no Apply button."""
    phantom(bl)
    order = [c.__name__ for c in CLASSES if issubclass(c, bl.types.Panel) and not getattr(c, "bl_parent_id", None)]
    assert order == ["VOLUMINA_PT_study", "VOLUMINA_PT_appearance", "VOLUMINA_PT_lighting", "VOLUMINA_PT_render",
                     "VOLUMINA_PT_assess", "VOLUMINA_PT_cardiac"]
    props = lambda panel: [n for n, _ in draw_panel(panel, bl.context).props]      # noqa: E731
    assert {"look", "preset", "opacity_scale"} <= set(props(VOLUMINA_PT_appearance))
    # one button per cutter kind: plane, sphere, box
    assert [n for n, _ in draw_panel(VOLUMINA_PT_appearance, bl.context).ops].count("volumina.add_cutter") == 3
    assert {"background", "transparent"} <= set(props(VOLUMINA_PT_lighting))
    render = draw_panel(VOLUMINA_PT_render, bl.context)
    names = [n for n, _ in render.props]
    for name in ("renderer", "output_path", "output_size", "volumina_quality", "use_outline", "post"):
        assert name in names, name
    ops = [name for name, _ in render.ops]
    assert "volumina.frame_study" in ops and "volumina.render_study" in ops and "volumina.apply_quality" not in ops
    assert "preset" not in [n for n, _ in draw_panel(VOLUMINA_PT_study, bl.context).props]


def test_renders_from_the_panel_go_to_a_place_the_user_knows(scene, bl, tmp_path):
    s = bl.context.scene.volumina_render
    assert ui_output_path(bl.context.scene) == os.path.join(os.path.expanduser("~"), "volumina.png")
    s.output_path = str(tmp_path) + os.sep
    assert ui_output_path(bl.context.scene) == os.path.join(str(tmp_path), "volumina.png")
    assert ui_output_path(bl.context.scene, "figure.png") == os.path.join(str(tmp_path), "figure.png")
    s.output_path = str(tmp_path / "mine.png")
    assert ui_output_path(bl.context.scene) == str(tmp_path / "mine.png")
    # a figure beside the chosen render, not over it
    assert ui_output_path(bl.context.scene, "figure.png") == str(tmp_path / "mine_figure.png")
    phantom(bl)
    assert bl.ops.volumina.render_study_figure(views={"front"}, engine="volumina-gpu", size=48) == {"FINISHED"}
    assert (tmp_path / "mine_figure.png").is_file() and not (tmp_path / "mine.png").exists()


def test_the_import_dialog_shows_what_applies_and_what_the_file_becomes(scene, bl, tmp_path):
    import nibabel as nib
    nib.save(nib.Nifti1Image(np.zeros((300, 200, 100), np.int16), np.eye(4)), str(tmp_path / "ct.nii.gz"))
    (tmp_path / "scan.raw").write_bytes(b"\0" * 64)
    dicom = tmp_path / "series"
    dicom.mkdir()

    def drawn(path, **props):
        op = type("Op", (), {"filepath": path, "directory": "", "max_voxels": 256 ** 3, "raw_shape": (0, 0, 0),
                             "label_map": "", **props})()
        op.layout = LayoutRecorder()
        op._path = lambda: path
        VOLUMINA_OT_import_volume.draw(op, bl.context)
        return [n for n, _ in op.layout.props], op.layout.labels

    props, labels = drawn(str(tmp_path / "ct.nii.gz"))
    assert not {"raw_shape", "raw_dtype", "spacing", "series_uid"} & set(props)
    assert {"preset", "max_voxels", "label_map"} <= set(props)
    assert labels == ["300 x 200 x 100 voxels (23 MB as float32)"]
    props, labels = drawn(str(tmp_path / "ct.nii.gz"), max_voxels=10 ** 6)
    kept = [int(v) for v in labels[0].split("-> ")[1].split(" within")[0].split(" x ")]
    assert labels[0].endswith(" within the voxel budget") and np.prod(kept) <= 10 ** 6 < np.prod(kept) * 1.05
    assert kept[0] / kept[2] == pytest.approx(3.0, rel=0.05)              # every axis shrunk by one factor
    props, labels = drawn(str(tmp_path / "scan.raw"))
    assert {"raw_shape", "raw_dtype", "spacing"} <= set(props) and "shape, data type and spacing" in labels[0]
    props, labels = drawn(str(dicom))
    assert "series_uid" in props and "raw_shape" not in props and labels[0].startswith("DICOM")
    stack = tmp_path / "microct"                    # a folder of slices: their spacing may be given
    stack.mkdir()
    for z in range(3):
        tifffile.imwrite(stack / f"s{z}.tif", np.zeros((8, 9), np.uint16))
    props, labels = drawn(str(stack))
    assert "spacing" in props and "series_uid" not in props and labels[0].startswith("Image stack")
    sitk.WriteImage(sitk.GetImageFromArray(np.zeros((4, 5, 6), np.int16)), str(tmp_path / "ct.mha"))
    props, labels = drawn(str(tmp_path / "ct.mha"), label_map=str(tmp_path / "seg.nii.gz"))
    assert "spacing" not in props and {"label_map", "label_names"} <= set(props)
    assert labels == ["6 x 5 x 4 voxels (0 MB as float32)"]


def test_end_users_are_offered_three_engines_and_the_reference_on_request(scene, bl):
    phantom(bl)
    s = bl.context.scene.volumina_render
    engines = lambda: [v for n, v in draw_panel(VOLUMINA_PT_render, bl.context).props if n == "renderer"]  # noqa: E731
    assert engines() == ["cycles", "eevee", "volumina-gpu"]
    s.developer = True
    assert engines() == ["cycles", "eevee", "volumina-gpu", "volumina-ref"]
    assert "developer" in [n for n, _ in draw_panel(VOLUMINA_PT_render, bl.context).props]


def test_a_render_job_saves_the_image_and_gives_the_scene_back(scene, bl, tmp_path):
    """The UI's Cycles/EEVEE road (Blender's render job; its handlers and timer are
    simulated here, the render itself runs synchronously in background mode): the image
    written equals Render Study's, the scene's settings come back, a stopped job leaves
    nothing behind."""
    from volumina.services.render import RenderJob, blender_render
    obj = phantom(bl)
    cam, light = users_scene(bl)
    before = state(bl, cam, light)
    study = Study(obj)
    job = RenderJob(blender_render(bl.context, study, str(tmp_path / "job.png"), "cycles", 32, 4))
    job.render.begin()
    assert bl.context.scene.render.resolution_x == 32
    bl.ops.render.render()
    job._complete(bl.context.scene, None)
    assert job.finish() == str(tmp_path / "job.png") and state(bl, cam, light) == before
    assert bl.ops.volumina.render_study(filepath=str(tmp_path / "sync.png"), engine="cycles", size=32,
                                        samples=4) == {"FINISHED"}
    assert np.array_equal(blender_pixels(bl, tmp_path / "job.png"), blender_pixels(bl, tmp_path / "sync.png"))
    stopped = RenderJob(blender_render(bl.context, study, str(tmp_path / "stopped.png"), "cycles", 32, 4))
    stopped.render.begin()
    stopped._cancelled()
    assert stopped.finish() is None and state(bl, cam, light) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["job.png", "sync.png"]


def test_a_render_job_whose_image_comes_out_incomplete_keeps_the_old_one(scene, bl, tmp_path, monkeypatch):
    """A full disk under the UI's render job: Blender's save cuts the image short and reports
    success (simulated by cutting the saved image before the check); the old image stays, the job says
    why in one line (its timer has no operator to report through), the scene comes back."""
    from volumina.services import render as render_service
    obj = phantom(bl)
    cam, light = users_scene(bl)
    before = state(bl, cam, light)
    out = tmp_path / "kept.png"
    out.write_bytes(b"the old image")
    job = render_service.RenderJob(render_service.blender_render(bl.context, Study(obj), str(out), "cycles", 32, 4))
    job.render.begin()
    bl.ops.render.render()
    job._complete(bl.context.scene, None)
    whole = render_service.png_complete

    def cut_short(path):              # the saved image cut short before the check, as a full disk leaves it
        with open(path, "r+b") as f:
            f.truncate(os.path.getsize(path) // 2)
        return whole(path)
    monkeypatch.setattr(render_service, "png_complete", cut_short)
    told = []
    monkeypatch.setattr(render_service, "_tell_user", told.append)
    assert job._poll() is None
    assert out.read_bytes() == b"the old image" and state(bl, cam, light) == before
    assert told and str(out) in told[0] and "incomplete" in told[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["kept.png"]


def test_the_study_panel_lists_the_studies_and_shows_a_histogram(scene, bl):
    """With two studies the panel lists both with their thumbnails (the one the panels edit
    pressed) and picking one makes it active; the thumbnail is the study's front-view
    projection, remade when missing (a reopened file); the histogram's bars follow the
    values (log-scaled counts of the study)."""
    first = phantom(bl)
    second = phantom(bl)
    layout = draw_panel(VOLUMINA_PT_study, bl.context)
    listed = [p.name for n, p in layout.ops if n == "volumina.select_study"]
    assert sorted(listed) == sorted([first.name, second.name])
    assert "icon" in layout.templates
    assert bl.ops.volumina.select_study(name=first.name) == {"FINISHED"}
    assert bl.context.view_layer.objects.active == first
    from volumina.services import previews
    from volumina.services.study_object import study_histogram_name
    # each listed with its thumbnail, the active one's shown large above its histogram
    assert all(p.icon_value is not None for n, p in layout.ops if n == "volumina.select_study")
    assert layout.templates.count("icon") == 2
    from volumina.core.thumbnail import study_thumbnail
    from volumina.services.study_object import THUMBNAIL_PIXELS, restore_study_pictures, study_thumbnail_name
    thumb = previews.pixels(study_thumbnail_name(first.name))
    # (previews hold 8 bits a channel)
    np.testing.assert_allclose(thumb, study_thumbnail(Study(first).volume(), THUMBNAIL_PIXELS), atol=1 / 255)
    assert restore_study_pictures(bl.context.scene) == []                  # nothing missing
    previews.drop(study_thumbnail_name(second.name))                       # as in a file just opened
    steps = restore_study_pictures(bl.context.scene)
    assert len(steps) == 1
    steps[0]()
    assert previews.pixels(study_thumbnail_name(second.name)) is not None
    bars = previews.pixels(study_histogram_name(first.name))
    assert bars is not None and bars.shape[:2] == (40, 256)
    filled = (bars[..., :3].max(axis=2) > 0.3).sum(axis=0)                  # bar heights per column
    assert filled.max() > 30 and (filled > 0).mean() > 0.1
    data = Study(first).volume().data
    counts, _ = np.histogram(data, bins=128, range=(float(data.min()), float(data.max())))
    assert filled[int(np.argmax(counts)) * 2] == filled.max()              # the commonest value: the tallest bar


def test_undo_after_a_failed_import_steps_back_over_the_last_real_change(scene, bl, tmp_path):
    """As Ctrl+Z in the UI: the window manager pushes an undo step after each operator that
    declares UNDO and finishes (here pushed by hand as it does: calling an operator with
    undo on segfaults in background Blender 5.2, checked with Blender's own mesh operators).
    A failed import changes nothing, so one undo takes back the cutter added before it, and
    another the study; redo brings both back, the study's classification with them."""
    window = bl.context.window_manager.windows[0]
    view = next(a for a in window.screen.areas if a.type == "VIEW_3D")
    bad = tmp_path / "nan.npy"
    np.save(bad, np.full((4, 4, 4), np.nan, np.float32))

    def outline():
        return (sorted(o.name for o in bl.data.objects), sorted(m.name for m in bl.data.materials),
                sorted(v.name for v in bl.data.volumes))

    def as_the_ui(op, **kw):
        result = op(**kw)
        if result == {"FINISHED"}:
            bl.ops.ed.undo_push(message=op.idname())
        return result
    for cls in (VOLUMINA_OT_load_sample, VOLUMINA_OT_import_volume, VOLUMINA_OT_add_cutter):
        assert "UNDO" in cls.bl_options, cls.__name__
    with bl.context.temp_override(window=window, screen=window.screen, area=view):
        bl.ops.ed.undo_push(message="start")
        empty = outline()
        assert as_the_ui(bl.ops.volumina.load_sample, sample="phantom", phantom_size=24) == {"FINISHED"}
        with_study = outline()
        assert as_the_ui(bl.ops.volumina.add_cutter, kind="plane") == {"FINISHED"}
        with_cutter = outline()
        assert with_cutter != with_study != empty
        with pytest.raises(RuntimeError, match="NaN or infinite"):
            as_the_ui(bl.ops.volumina.import_volume, filepath=str(bad))
        assert outline() == with_cutter
        bl.ops.ed.undo()
        assert outline() == with_study
        study = next(o for o in bl.context.scene.objects if o.name in with_study[0] and o.type == "VOLUME")
        assert Study(study).tree is None                      # the preset's classification again
        bl.ops.ed.undo()
        assert outline() == empty
        bl.ops.ed.redo()
        bl.ops.ed.redo()
        assert outline() == with_cutter
        study = next(o for o in bl.context.scene.objects if o.type == "VOLUME")
        assert Study(study).tree["type"] == "product"          # the cut is back in the tree


def test_preview_shows_the_study_rendered_in_the_3d_view_and_back(scene, bl):
    """Preview: the 3D view in rendered shading through the scene camera (framed when the
    scene has none; a user's camera stays where it is), EEVEE standing in for Volumina's own
    engines; pressed again, solid shading."""
    window = bl.context.window_manager.windows[0]
    view = next(a for a in window.screen.areas if a.type == "VIEW_3D")
    assert not bl.ops.volumina.preview_study.poll()                    # not outside a 3D view
    phantom(bl)
    s = bl.context.scene.volumina_render
    s.renderer = "volumina-gpu"
    with bl.context.temp_override(window=window, screen=window.screen, area=view):
        space = view.spaces.active
        assert bl.ops.volumina.preview_study() == {"FINISHED"}
        assert space.shading.type == "RENDERED" and space.region_3d.view_perspective == "CAMERA"
        assert bl.context.scene.camera.name == CAMERA_NAME and bl.context.scene.render.engine == "BLENDER_EEVEE"
        assert bl.ops.volumina.preview_study() == {"FINISHED"}
        assert space.shading.type == "SOLID"
        cam, light = users_scene(bl)
        before = state(bl, cam, light)
        s.renderer = "cycles"
        assert bl.ops.volumina.preview_study() == {"FINISHED"}
        assert bl.context.scene.render.engine == "CYCLES" and space.shading.type == "RENDERED"
        after = state(bl, cam, light)
        assert after[:5] == before[:5] and after[8] == before[8]      # the user's camera, light, world
        layout = draw_panel(VOLUMINA_PT_render, bl.context)
        assert "volumina.preview_study" in [n for n, _ in layout.ops]
        space.shading.type = "SOLID"
