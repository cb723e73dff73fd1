"""Patient-education figures (services/cardiac_figure.py): the data's colors as drawn, the
legend's ticks, the AHA layout, print resolution, the report beside them, a video, and
the user's scene left as it was."""
import json
import os
import struct
import zlib

import numpy as np
import pytest
from helpers.cli import run_cli
from helpers.images import blender_pixels
from helpers.paths import SUNNYBROOK_CASES

from volumina.core.assess.compare import to_lab
from volumina.core.colour_science import colour
from volumina.services.cardiac import CardiacSource
from volumina.services.cardiac_figure import (
    BULL_R,
    BULL_X,
    BULL_Z,
    LEGEND_W,
    LEGEND_X,
    LEGEND_Z0,
    LEGEND_Z1,
    FigureOptions,
    cardiac_figure,
)

WIDTH = 600


def pixel(x, z, width=WIDTH):
    """(row, column) of figure coordinates (the frame is 2 x 1 units)."""
    return int(round((0.5 - z) * width / 2)), int(round((x + 1.0) / 2 * width))


def delta_e(a, b):
    """CIE 1976 dE*ab of sRGB 8-bit colors (..., 3)."""
    return colour.delta_E(to_lab(np.asarray(a, float) / 255, encoded=True),
                          to_lab(np.asarray(b, float) / 255, encoded=True), method="CIE 1976")


@pytest.fixture(scope="module")
def discrete_figures(bl, tmp_path_factory):
    """The phantom's thickening, 5 discrete blue-white-red colors, in both engines (the
    segment grid off, so every pixel of the plot is data)."""
    out = {}
    folder = tmp_path_factory.mktemp("figures")
    for engine in ("BLENDER_EEVEE", "CYCLES"):
        o = FigureOptions(parameter="thickening", mapping="discrete", steps=5, color_range="blue-white-red",
                          points=64, engine=engine, size=WIDTH, samples=8, aha_grid=False)
        res = cardiac_figure(bl.context, CardiacSource("phantom", phases=8, slices=6), str(folder / f"{engine}.png"), o)
        out[engine] = (blender_pixels(bl, res.path)[..., :3], res)
    return out


@pytest.mark.parametrize("engine", ["BLENDER_EEVEE", "CYCLES"])
def test_a_discrete_figure_shows_exactly_its_legend_colors(discrete_figures, engine):
    img, res = discrete_figures[engine]
    legend = np.array(res.report["legend"]["colors"], float)
    assert legend.shape == (5, 3)
    pairs = [delta_e(legend[i], legend[j]) for i in range(5) for j in range(i + 1, 5)]
    assert min(pairs) >= 10, pairs                                    # every band tells apart
    # the legend strip, band by band, is the color map's color (unlit)
    for i in range(5):
        row, col = pixel(LEGEND_X + LEGEND_W / 2, LEGEND_Z0 + (i + 0.5) / 5 * (LEGEND_Z1 - LEGEND_Z0))
        assert delta_e(img[row, col], legend[i]) < 2, (i, img[row, col], legend[i])
    # the bull's-eye is made of those five colors (the edges between bands aside)
    rows, cols = np.mgrid[:img.shape[0], :img.shape[1]]
    xs, zs = cols / WIDTH * 2 - 1, 0.5 - rows / (WIDTH / 2)
    disc = np.hypot(xs - BULL_X, zs - BULL_Z) < 0.97 * BULL_R
    d = np.stack([delta_e(img[disc], c) for c in legend])            # (5, pixels)
    assert (d.min(axis=0) < 2).mean() > 0.95, (d.min(axis=0) < 2).mean()
    shown = {int(k) for k in np.unique(d.argmin(axis=0)[d.min(axis=0) < 2])}
    assert len(shown) >= 3                                            # the map uses several bands


def test_the_report_and_legend_of_a_figure(discrete_figures):
    _, res = discrete_figures["BLENDER_EEVEE"]
    doc = res.report
    assert doc["phases"] == {"ed": 1, "es": 5}
    assert {"study", "phases", "slices", "aha", "overall", "notes", "legend"} <= set(doc)
    ticks = doc["legend"]["ticks"]
    step = ticks[1] - ticks[0]
    assert len(ticks) == 6 and all(t == pytest.approx(ticks[0] + i * step) for i, t in enumerate(ticks))
    assert doc["overall"]["thickening_percent"] > 0 and len(doc["slices"]) == 6


def test_figures_have_the_print_resolution_and_leave_the_scene(bl, tmp_path):
    before = set(bl.data.scenes.keys())
    path = tmp_path / "print.png"
    o = FigureOptions(points=32, size=320, dpi=300, samples=4)
    cardiac_figure(bl.context, CardiacSource("phantom", phases=4, slices=4), str(path), o)
    assert set(bl.data.scenes.keys()) == before                      # the figure's own scene is gone
    data = path.read_bytes()
    i = data.find(b"pHYs")
    ppx, ppy, unit = struct.unpack(">IIB", data[i + 4:i + 13])
    assert unit == 1 and abs(ppx - 300 / 0.0254) < 2 and zlib.crc32(data[i:i + 13]) & 0xFFFFFFFF
    assert struct.unpack(">II", data[16:24]) == (320, 160)


def test_the_cycle_as_a_video(bl, tmp_path):
    path = tmp_path / "lv.mp4"
    o = FigureOptions(points=32, size=160, samples=2, animate=str(path))
    cardiac_figure(bl.context, CardiacSource("phantom", phases=6, slices=4), str(path), o)
    clip = bl.data.movieclips.load(str(path))
    try:
        assert clip.frame_duration == 6 and tuple(clip.size) == (160, 80)
    finally:
        bl.data.movieclips.remove(clip)


@pytest.mark.parametrize("case", ["SC-HF-I-2", "SC-HF-I-4", "SC-HF-I-5"])
def test_every_sunnybrook_case_gives_a_figure_with_nothing_but_its_folder(bl, tmp_path, case):
    folder = os.path.join(SUNNYBROOK_CASES, case)
    if not os.path.isdir(folder):
        pytest.skip("the Sunnybrook studies are not beside the repository (../shared/data/sunnybrook)")
    out, report = tmp_path / "sb.png", tmp_path / "sb.json"
    run = run_cli("cardiac-figure", "--sunnybrook", folder, "--size", "400", "--out", out, "--report", report)
    assert run.returncode == 0, run.stderr[-2000:]
    assert "showing wall thickness" in run.stdout                 # the default says what it chose
    doc = json.loads(report.read_text())
    assert doc["phases"]["ed"] == 20 and doc["overall"]["ed_thickness_mm"] > 5
    assert doc["legend"]["ticks"][0] < doc["legend"]["ticks"][-1]
    assert blender_pixels(bl, out).shape == (200, 400, 4)
    table = run_cli("cardiac-report", "--sunnybrook", folder)
    assert table.returncode == 0 and "ED = phase 20" in table.stdout and "slice" in table.stdout


def test_an_impossible_request_stays_a_clear_error(tmp_path):
    folder = os.path.join(SUNNYBROOK_CASES, "SC-HF-I-2")
    if not os.path.isdir(folder):
        pytest.skip("the Sunnybrook studies are not beside the repository (../shared/data/sunnybrook)")
    run = run_cli("cardiac-figure", "--sunnybrook", folder, "--parameter", "thickening", "--out", tmp_path / "x.png")
    assert run.returncode == 2 and "thickening could not be computed" in run.stderr
    assert len(run.stderr.strip().splitlines()) == 1 and not (tmp_path / "x.png").exists()


def test_the_segment_grid_and_its_numbers_are_drawn(bl, tmp_path):
    """With the grid (the default): dark lines along the six basal spokes, white discs
    under the numbers, nothing of the kind without it."""
    def render(grid):
        o = FigureOptions(points=32, size=WIDTH, samples=4, aha_grid=grid)
        res = cardiac_figure(bl.context, CardiacSource("phantom", phases=4, slices=6), str(tmp_path / f"{grid}.png"), o)
        return blender_pixels(bl, res.path)[..., :3]
    with_grid, without = render(True), render(False)
    spoke = [pixel(BULL_X + r * np.cos(np.radians(60)), BULL_Z + r * np.sin(np.radians(60)))
             for r in np.linspace(0.8, 0.95, 6) * BULL_R]
    # (a line 1.2 px wide: its pixels are the data color darkened by at least half)
    darker = [with_grid[r - 1:r + 2, c - 1:c + 2].max(axis=2).min() < 0.6 * without[r, c].max() for r, c in spoke]
    assert np.mean(darker) > 0.6, darker
    row, col = pixel(BULL_X, BULL_Z + (5 / 6) * BULL_R)        # segment 1's number disc (mid basal ring, top)
    assert with_grid[row - 3:row + 4, col - 5:col - 2].min() > 230   # white beside the digit


def test_the_panel_renders_the_same_figure_from_the_scene(scene, bl, tmp_path):
    """The UI's road: Build LV (with a septum direction), the panel's choices, Render Figure."""
    assert bl.ops.volumina.build_lv(phases=6, slices=5, points=32, use_septum_angle=True, septum_angle=90.0) == \
        {"FINISHED"}
    s = bl.context.scene.volumina_cardiac
    assert s.parameter == "thickening" and s.phase == 1          # what the study gave, phases from 1
    s.mapping, s.steps = "discrete", 4
    before = set(bl.data.objects.keys()), set(bl.data.materials.keys()), set(bl.data.scenes.keys())
    path = tmp_path / "panel.png"
    try:
        assert bl.ops.volumina.render_cardiac_figure(filepath=str(path), size=320) == {"FINISHED"}
    finally:
        s.mapping, s.steps = "linear", 5
    px = blender_pixels(bl, path)
    assert px.shape == (160, 320, 4)
    row, col = pixel(LEGEND_X + LEGEND_W / 2, LEGEND_Z0 + 0.5 / 4 * (LEGEND_Z1 - LEGEND_Z0), 320)
    assert px[row, col, 2] > 200 and px[row, col, 0] < 60        # red-blue: the lowest band is blue
    after = set(bl.data.objects.keys()), set(bl.data.materials.keys()), set(bl.data.scenes.keys())
    assert after[0] == before[0] and after[2] == before[2]       # the scene is as it was
    assert bl.data.objects["LV epicardium"].matrix_world == bl.data.objects["LV epicardium"].matrix_world.Identity(4)
