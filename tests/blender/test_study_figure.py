"""Study figures for teaching: views on the correct sides with the correct letters, one
scale that the scale bar states, and turntables that turn."""
import numpy as np
import pytest
from helpers.images import blender_pixels

from volumina.core.volume import Volume
from volumina.services.render import render_turntable
from volumina.services.study_figure import StudyFigureOptions, study_figure
from volumina.services.study_object import create_study_object

SIZE = 64


def marked_study(bl):
    """A 100 mm box of soft bone with a dense marker at the patient's left, anterior and
    superior corner (LPS: +x, -y, +z; direction identity, so high x index, low y, high z)."""
    data = np.full((50, 50, 50), -1000.0, np.float32)
    data[:, :, :] = -1000.0
    data[5:45, 5:45, 5:45] = 250.0
    data[30:45, 5:20, 30:45] = 1500.0           # z (superior), y (anterior), x (left)
    obj = create_study_object(bl.context, Volume(data, spacing=(2.0, 2.0, 2.0)), "ct-bone")
    bl.context.view_layer.objects.active = obj
    return obj


def marker_side(img, box):
    """Where the brightest tenth of the view's pixels lie, as (column, row) from its centre
    (+column: image right, +row: image top), in view pixels."""
    x0, y0, x1, y1 = box
    view = img[y0 + 3:y1 - 3, x0 + 3:x1 - 3, :3].mean(axis=2)       # inside the view's frame line
    dark = view < view.max() * 0.98                # not the paper
    lum = np.where(dark, view, 0)
    inside = lum[dark]
    rows, cols = np.nonzero(dark & (lum >= np.percentile(inside, 90)))
    return cols.mean() - (x1 - x0) / 2, (y1 - y0) / 2 - rows.mean()


@pytest.mark.parametrize("engine", ("volumina-gpu", "cycles"))
def test_views_show_the_patient_where_their_letters_say(scene, bl, tmp_path, engine):
    marked_study(bl)
    views = ("front", "left", "top") if engine == "volumina-gpu" else ("front",)
    fig = study_figure(bl.context, str(tmp_path / "fig.png"),
                       StudyFigureOptions(views=views, engine=engine, size=SIZE, samples=8, look="unshaded",
                                          color_bar=False), )
    img = blender_pixels(bl, fig.path).astype(float)
    where = {"L": None}
    for v in fig.views:
        col, row = marker_side(img, v["box"])
        letters = v["letters"]
        # the marker is left, anterior and superior: find those letters' edges
        horizontal = letters["right"] if col > 0 else letters["left"]
        vertical = letters["top"] if row > 0 else letters["bottom"]
        where[v["view"]] = (horizontal, vertical)
        # the letter itself is drawn in ink just outside that edge
        x0, y0, x1, y1 = v["box"]
        band = img[y0:y1, x1 + 2:x1 + 30, :3] if col > 0 else img[y0:y1, max(0, x0 - 30):x0 - 2, :3]
        assert band.min() < 150, v["view"]
    assert where["front"] == ("L", "S")
    if engine == "volumina-gpu":
        assert where["left"] == ("A", "S")
        assert where["top"] == ("L", "A")


def test_scale_bar_states_the_views_scale(scene, bl, tmp_path):
    """The 80 mm box spans 80 mm / (mm per pixel) view pixels; the bar is a nice length."""
    marked_study(bl)
    fig = study_figure(bl.context, str(tmp_path / "fig.png"),
                       StudyFigureOptions(views=("front",), engine="volumina-gpu", size=96, look="unshaded"))
    img = blender_pixels(bl, fig.path).astype(float)
    x0, y0, x1, y1 = fig.views[0]["box"]
    view = img[y0 + 3:y1 - 3, x0 + 3:x1 - 3, :3].mean(axis=2)       # inside the view's frame line
    cols = np.nonzero((view < 240).any(axis=0))[0]
    width_px = cols.max() - cols.min() + 1
    assert width_px * fig.mm_per_px == pytest.approx(80.0, abs=2 * fig.mm_per_px)
    assert fig.scale_bar_mm in (10.0, 20.0, 50.0)
    # the bar under the view: a dark run of scale_bar_mm / mm_per_px pixels
    below = img[y1 + 5:y1 + 60, x0:x1 + 60, :3].mean(axis=2) < 60
    run = max(np.count_nonzero(r) for r in below)
    assert run == pytest.approx(fig.scale_bar_mm / fig.mm_per_px, abs=2.5)


@pytest.mark.parametrize("engine", ("volumina-gpu", "eevee"))
def test_turntable_writes_n_different_frames(scene, bl, tmp_path, engine):
    marked_study(bl)
    out = render_turntable(bl.context, str(tmp_path / "turn"), 4, engine, 48, 4)
    frames = [blender_pixels(bl, str(tmp_path / "turn" / f"frame_{i:04d}.png")).astype(float) for i in (1, 2, 3, 4)]
    assert out == str(tmp_path / "turn")
    for i in range(4):
        for j in range(i + 1, 4):
            assert np.abs(frames[i] - frames[j]).mean() > 0.2, (i, j)
    assert frames[0].shape == (48, 48, 4)


def test_turntable_video(scene, bl, tmp_path):
    marked_study(bl)
    path = render_turntable(bl.context, str(tmp_path / "turn.mp4"), 5, "volumina-gpu", 48)
    movie = bl.data.images.load(path)
    assert movie.source == "MOVIE" and movie.frame_duration == 5
    assert not list(tmp_path.glob("volumina-turntable-*")) and not list(tmp_path.glob(".*part*"))


def test_ui_figure_and_turntable_leave_the_scenes_camera(scene, bl, tmp_path):
    marked_study(bl)
    cam = bl.data.objects.new("My camera", bl.data.cameras.new("My camera"))
    scene.collection.objects.link(cam)
    scene.camera = cam
    assert bl.ops.volumina.render_study_figure(filepath=str(tmp_path / "ui.png"), views={"front", "top"},
                                               engine="volumina-gpu", size=48, color_bar=False) == {"FINISHED"}
    img = blender_pixels(bl, str(tmp_path / "ui.png"))
    assert img.shape[1] > 2 * 48 and scene.camera == cam
    assert "Volumina Figure Camera" not in bl.data.objects
    assert bl.ops.volumina.render_turntable(filepath=str(tmp_path / "ui_turn"), frames=2, engine="volumina-gpu",
                                            size=32) == {"FINISHED"}
    assert len(list((tmp_path / "ui_turn").glob("frame_*.png"))) == 2 and scene.camera == cam
