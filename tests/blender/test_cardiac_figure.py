"""Patient-education figures (services/cardiac_figure.py): the data's colors as drawn, the
lit LV keeping their hue, segment values equal to the report's, legends labelled at their
class edges, text in points at the printed size and legible on black and on transparent
paper, the AHA layout, print resolution, the report beside them, a video whose frames
carry their phase, clear errors for what a study cannot give, and the user's scene left as
it was."""
import json
import os
import shutil
import struct
import subprocess
import zlib

import numpy as np
import pytest
from helpers.cli import run_cli
from helpers.images import blender_pixels
from helpers.paths import sunnybrook_case
from PIL import Image

from volumina.core.assess.compare import to_lab
from volumina.core.cardiac import colormap
from volumina.core.colour_science import colour
from volumina.core.ticks import edge_label
from volumina.services.cardiac import CardiacSource
from volumina.services.cardiac_figure import (
    BULL_R,
    BULL_X,
    BULL_Z,
    LEGEND_W,
    LEGEND_X,
    LEGEND_Z0,
    LEGEND_Z1,
    LV_H,
    LV_W,
    LV_X,
    LV_Z,
    FigureOptions,
    cardiac_figure,
)
from volumina.services.cardiac_figure_layout import contrast_ratio, phase_label, segment_places, value_text

WIDTH, DPI = 600, 75            # 8 inches wide, as the default 1200 px at 150 dpi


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
                          points=64, engine=engine, size=WIDTH, dpi=DPI, samples=8, aha_grid=False)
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
    o = FigureOptions(points=32, size=520, dpi=80, samples=4)
    cardiac_figure(bl.context, CardiacSource("phantom", phases=4, slices=4), str(path), o)
    assert set(bl.data.scenes.keys()) == before                      # the figure's own scene is gone
    data = path.read_bytes()
    i = data.find(b"pHYs")
    ppx, ppy, unit = struct.unpack(">IIB", data[i + 4:i + 13])
    assert unit == 1 and abs(ppx - 80 / 0.0254) < 2 and zlib.crc32(data[i:i + 13]) & 0xFFFFFFFF
    assert struct.unpack(">II", data[16:24]) == (520, 260)
    with pytest.raises(Exception, match=r"prints 1\.1 in .* at least 6\.5 in at 9 pt"):
        cardiac_figure(bl.context, CardiacSource("phantom", phases=4, slices=4), str(tmp_path / "x.png"),
                       FigureOptions(points=32, size=320, dpi=300))


def test_the_cycle_as_a_video(bl, tmp_path):
    path = tmp_path / "lv.mp4"
    o = FigureOptions(points=32, size=200, dpi=30, samples=2, animate=str(path), cycles=1)
    cardiac_figure(bl.context, CardiacSource("phantom", phases=6, slices=4), str(path), o)
    assert not [n for n in os.listdir(tmp_path) if n.startswith(".")]      # its frames are gone
    clip = bl.data.movieclips.load(str(path))
    try:
        assert clip.frame_duration == 6 and tuple(clip.size) == (200, 100)
    finally:
        bl.data.movieclips.remove(clip)


@pytest.mark.parametrize("case", ["SC-HF-I-2", "SC-HF-I-4", "SC-HF-I-5"])
def test_every_sunnybrook_case_gives_a_figure_with_nothing_but_its_folder(bl, tmp_path, case):
    folder = sunnybrook_case(case)
    out, report = tmp_path / "sb.png", tmp_path / "sb.json"
    run = run_cli("cardiac-figure", "--sunnybrook", folder, "--size", "400", "--dpi", "60", "--out", out,
                  "--report", report)
    assert run.returncode == 0, run.stderr[-2000:]
    assert "showing end-diastolic wall thickness" in run.stdout   # the default says what it chose
    doc = json.loads(report.read_text())
    assert doc["phases"]["ed"] == 20 and doc["overall"]["ed_thickness_mm"] > 5
    assert doc["legend"]["ticks"][0] < doc["legend"]["ticks"][-1]
    assert blender_pixels(bl, out).shape == (200, 400, 4)
    table = run_cli("cardiac-report", "--sunnybrook", folder)
    assert table.returncode == 0 and "ED = phase 20" in table.stdout and "slice" in table.stdout


def test_an_impossible_request_stays_a_clear_error(tmp_path):
    folder = sunnybrook_case("SC-HF-I-2")
    for args, said in ((("--parameter", "thickening"), "--parameter thickening: wall thickening cannot be computed"),
                       (("--lens", "percent"), "--lens percent: systolic wall thickening cannot be computed"),
                       (("--steps", "7"), "--steps 7 sets the colors of the discrete mapping"),
                       (("--phase", "99"), "--phase 99: the study has 20 phase(s)"),
                       (("--size", "600"), "prints 4.0 in")):
        run = run_cli("cardiac-figure", "--sunnybrook", folder, *args, "--out", tmp_path / "x.png")
        assert run.returncode == 2 and said in run.stderr, (args, run.stderr[-400:])
        assert len(run.stderr.strip().splitlines()) == 1 and not (tmp_path / "x.png").exists()


def test_the_segment_grid_and_its_numbers_are_drawn(bl, tmp_path):
    """With the grid (the default): dark lines along the six basal spokes, white discs
    under the numbers, nothing of the kind without it."""
    def render(grid):
        o = FigureOptions(points=32, size=WIDTH, dpi=DPI, samples=4, aha_grid=grid, segments=False)
        res = cardiac_figure(bl.context, CardiacSource("phantom", phases=4, slices=6), str(tmp_path / f"{grid}.png"), o)
        return blender_pixels(bl, res.path)[..., :3]
    with_grid, without = render(True), render(False)
    spoke = [pixel(BULL_X + r * np.cos(np.radians(60)), BULL_Z + r * np.sin(np.radians(60)))
             for r in np.linspace(0.8, 0.95, 6) * BULL_R]
    # (a line 1.2 px wide: its pixels are the data color darkened by at least half)
    darker = [with_grid[r - 1:r + 2, c - 1:c + 2].max(axis=2).min() < 0.6 * without[r, c].max() for r, c in spoke]
    assert np.mean(darker) > 0.6, darker
    row, col = pixel(BULL_X, BULL_Z + (7 / 8) * BULL_R)        # segment 1's number disc (mid basal ring, top: AHA's
    #                                                            rings are equal bands, the basal one R to 3/4 R)
    assert with_grid[row - 3:row + 4, col - 5:col - 2].min() > 230   # white beside the digit


def test_the_panel_renders_the_same_figure_from_the_scene(scene, bl, tmp_path):
    """The UI's road: Build LV (with a septum direction), the panel's choices, Render Figure."""
    assert bl.ops.volumina.build_lv(phases=6, slices=5, points=32, use_septum_angle=True, septum_angle=90.0) == \
        {"FINISHED"}
    s = bl.context.scene.volumina_cardiac
    assert s.parameter == "percent" and s.phase == 1             # what the study gave, phases from 1
    s.mapping, s.steps = "discrete", 4
    before = set(bl.data.objects.keys()), set(bl.data.materials.keys()), set(bl.data.scenes.keys())
    path = tmp_path / "panel.png"
    try:
        assert bl.ops.volumina.render_cardiac_figure(filepath=str(path), size=320, dpi=40) == {"FINISHED"}
    finally:
        s.mapping, s.steps = "linear", 5
    px = blender_pixels(bl, path)
    assert px.shape == (160, 320, 4)
    row, col = pixel(LEGEND_X + LEGEND_W / 2, LEGEND_Z0 + 0.5 / 4 * (LEGEND_Z1 - LEGEND_Z0), 320)
    assert px[row, col, 2] > 60 and px[row, col, 1] < 40         # viridis: the lowest band is dark purple
    after = set(bl.data.objects.keys()), set(bl.data.materials.keys()), set(bl.data.scenes.keys())
    assert after[0] == before[0] and after[2] == before[2]       # the scene is as it was
    assert bl.data.objects["LV epicardium"].matrix_world == bl.data.objects["LV epicardium"].matrix_world.Identity(4)


def _linear(px):
    return colour.cctf_decoding(np.clip(px / 255.0, 0, 1), "sRGB")


@pytest.fixture(scope="module")
def default_figure(bl, tmp_path_factory):
    """The phantom's default figure (percent thickening, segment values, viridis, Cycles)."""
    folder = tmp_path_factory.mktemp("default")
    res = cardiac_figure(bl.context, CardiacSource("phantom", phases=8, slices=6), str(folder / "lv.png"),
                         FigureOptions(points=64, size=WIDTH, dpi=DPI, samples=8))
    return blender_pixels(bl, res.path)[..., :3], res


def test_the_lit_lv_keeps_each_colors_hue(default_figure):
    """Every pixel of the shaded 3D LV is a color of the map times one light factor: its
    chromaticity (r, g, b) / (r + g + b) in linear RGB is the map's, while the light varies
    across the surface (the shape reads)."""
    img, res = default_figure
    rows, cols = np.mgrid[:img.shape[0], :img.shape[1]]
    xs, zs = cols / WIDTH * 2 - 1, 0.5 - rows / (WIDTH / 2)
    box = (np.abs(xs - LV_X) < LV_W / 2) & (np.abs(zs - LV_Z) < LV_H / 2)
    lin = _linear(img)
    total = lin.sum(axis=2)
    neutral = np.linalg.norm(lin / np.maximum(total, 1e-9)[..., None] - 1 / 3, axis=2) < 0.05
    wall = box & (total > 0.05) & ~neutral                 # not the paper, the septum line or a label
    inner = wall.copy()                                    # away from edges (antialiased with paper or ink)
    for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (-1, -1), (1, -1), (-1, 1)):
        inner &= np.roll(np.roll(wall, dr, axis=0), dc, axis=1)
    chroma = lin[inner] / total[inner, None]
    ref = colormap.colors(np.linspace(0, 1, 1024), 0, 1, colormap.DEFAULT_RANGE)
    ref_chroma = ref / ref.sum(axis=1, keepdims=True)
    nearest = np.linalg.norm(chroma[:, None] - ref_chroma[None], axis=2)
    d = nearest.min(axis=1)
    assert inner.sum() > 2000 and np.mean(d < 0.01) > 0.98, np.mean(d < 0.01)
    light = (lin[inner] / ref[nearest.argmin(axis=1)]).max(axis=1)       # the light factor of each pixel
    lo, hi = np.percentile(light, [5, 99])
    assert lo <= 0.5 and hi >= 0.97, (lo, hi)                 # lit for shape: from 0.5 or less to the color itself


def test_segment_values_are_the_reports(default_figure):
    """The numbers printed in the segments are the report's segment values (percent
    thickening as the ratio of the segment's means), written as the legend's range needs."""
    _, res = default_figure
    doc = res.report
    lo, hi = doc["legend"]["ticks"][0], doc["legend"]["ticks"][-1]
    printed = doc["legend"]["segments"]
    want = {str(n): value_text(doc["aha"][str(n)]["thickening_percent"], lo, hi) for n in range(1, 17)}
    assert {n: printed[n] for n in want} == want
    assert len({printed[n] for n in want}) >= 3                          # the phantom's regions differ


def test_values_on_class_edges_take_the_class_of_the_number_printed(bl, tmp_path):
    """The phantom's normal wall thickens by 50 %, on a class edge of --edges 0,10,...,60:
    every segment printing '50' is drawn in one color, the class of 50 (above the edge),
    whatever float its mean came out as; and the colormap says the same for 49.96 (printed
    '50') as for 50.001. The legend's edges are the ones given."""
    edges = tuple(range(0, 70, 10))
    res = cardiac_figure(bl.context, CardiacSource("phantom", phases=8, slices=6), str(tmp_path / "edges.png"),
                         FigureOptions(points=32, size=WIDTH, dpi=DPI, samples=2, edges=edges))
    doc = res.report
    assert [float(t) for t in doc["legend"]["ticks"]] == list(map(float, edges))
    printed = doc["legend"]["segments"]
    on_edge = [int(n) for n, t in printed.items() if t == "50"]
    assert len(on_edge) >= 4, printed
    want = colormap.colors(np.array([55.0]), 0, 60, colormap.DEFAULT_RANGE, "discrete", 6)[0]
    for v in (49.96, 50.0, 50.001):
        np.testing.assert_allclose(colormap.colors(np.array([v]), 0, 60, colormap.DEFAULT_RANGE, "discrete", 6)[0],
                                   want, atol=1e-9)
    img = blender_pixels(bl, res.path)[..., :3]
    colors = [c for c in (_segment_patch(img, n) for n in on_edge) if c is not None]
    assert len(colors) >= 2
    assert np.ptp(np.asarray(colors), axis=0).max() <= 3, colors
    drawn = np.asarray(colors).mean(axis=0)
    assert delta_e(drawn, colormap_srgb8(want)) < 3


def colormap_srgb8(linear):
    return np.round(colour.cctf_encoding(np.clip(linear, 0, 1), function="sRGB") * 255)


def _segment_patch(img, number):
    """The median color of a small patch of segment ``number`` off its label (the
    bull's-eye's outer edge for the basal ring)."""
    if number > 6:
        return None
    deg = 90 + 60 * (number - 1)
    r = BULL_R * 0.97
    row, col = pixel(BULL_X + r * np.cos(np.radians(deg + 12)), BULL_Z + r * np.sin(np.radians(deg + 12)))
    return np.median(img[row - 1:row + 2, col - 1:col + 2].reshape(-1, 3), axis=0)


def test_text_is_set_in_points_at_the_printed_size(bl, tmp_path):
    """At 8 inches (600 px at 75 dpi, 1200 px at 150): the title 14 pt, nothing under 9 pt,
    the same printed height at both resolutions."""
    heights = []
    for size, dpi in ((WIDTH, DPI), (2 * WIDTH, 2 * DPI)):
        res = cardiac_figure(bl.context, CardiacSource("phantom", phases=4, slices=4), str(tmp_path / f"{dpi}.png"),
                             FigureOptions(points=32, size=size, dpi=dpi, samples=4))
        sizes = [pt for _, pt, _ in res.report["legend"]["text"]]
        assert max(sizes) == pytest.approx(14.0) and min(sizes) >= 9.0 - 1e-9
        img = blender_pixels(bl, res.path)[..., :3]
        band = img[: int(0.1 * img.shape[0])]                           # the title's rows
        ink = np.nonzero((band.max(axis=2) < 100).any(axis=1))[0]
        heights.append((ink.max() - ink.min() + 1) / dpi * 72.0)      # points
    assert heights[0] == pytest.approx(heights[1], rel=0.15) and heights[1] > 9.0, heights


def test_numbers_and_labels_are_legible_on_any_paper(bl, tmp_path):
    """Every label and value at least 4.5:1 against what lies under it (WCAG AA) on white,
    black, a slide's near-black (given as sRGB, as users give colors), mid grey, a saturated
    blue, and transparent paper; the paper is the sRGB color given."""
    for kw in ({"background": (0.0, 0.0, 0.0)}, {"transparent": True}, {"background": (0.08, 0.08, 0.1)},
               {"background": (0.46, 0.46, 0.46)}, {"background": (0.2, 0.4, 0.8)}, {}):
        res = cardiac_figure(bl.context, CardiacSource("phantom", phases=4, slices=6), str(tmp_path / "f.png"),
                             FigureOptions(points=32, size=WIDTH, dpi=DPI, samples=4, **kw))
        ratios = [c for _, _, c in res.report["legend"]["text"] if c is not None]
        assert ratios and min(ratios) >= 4.5, (kw, min(ratios))
        if "background" in kw:             # the paper's pixels: the sRGB color given
            corner = blender_pixels(bl, res.path)[2:6, 2:6, :3].reshape(-1, 3).mean(axis=0)
            np.testing.assert_allclose(corner, np.asarray(kw["background"]) * 255, atol=1.5)
        if "background" in kw:             # the pixels: segment 8's value, light or dark on its color
            img = _linear(blender_pixels(bl, res.path)[..., :3])
            x, z = segment_places([0, 0, 1, 1, 2, 2])[0][8][:2]
            r, c = pixel(x, z + 0.55 * 10.5 * 2 / 72 / 8)
            patch = img[r - 4:r + 5, c - 8:c + 9]
            lum = patch @ [0.2126, 0.7152, 0.0722]
            assert contrast_ratio([lum.max()] * 3, [lum.min()] * 3) >= 4.5


def test_animation_frames_change_and_say_their_phase(bl, tmp_path):
    folder = tmp_path / "frames"
    res = cardiac_figure(bl.context, CardiacSource("phantom", phases=6, slices=4), str(folder),
                         FigureOptions(points=32, size=WIDTH, dpi=DPI, samples=2, parameter="thickness",
                                       animate=str(folder), only_frames=(1, 4)))
    a, b = (blender_pixels(bl, folder / f"frame_{k:04d}.png")[..., :3] for k in (1, 4))
    lv = (slice(*sorted(pixel(LV_X, LV_Z + LV_H / 2)[0:1] + pixel(LV_X, LV_Z - LV_H / 2)[0:1])),
          slice(*sorted(pixel(LV_X - LV_W / 2, 0)[1:2] + pixel(LV_X + LV_W / 2, 0)[1:2])))
    assert np.abs(a[lv] - b[lv]).mean() > 1.0                           # the wall moved and changed color
    label = (slice(pixel(0, -0.43)[0], pixel(0, -0.49)[0]), slice(0, WIDTH // 3))
    assert np.abs(a[label] - b[label]).max() > 100                      # its phase label differs
    assert phase_label({"phases": 6, "ed": 0, "times_ms": [0, 50, 100, 150, 200, 250]}, 3) == "phase 4 of 6  ·  150 ms"
    assert not any("identical" in n for n in res.notes)


def _outside_the_lv(img):
    """``img`` with the LV's box and the phase label's strip (what moves) blanked."""
    out = img.astype(float).copy()
    top, bottom = sorted(pixel(LV_X, LV_Z + LV_H / 2 + 0.04)[0:1] + pixel(LV_X, LV_Z - LV_H / 2 - 0.04)[0:1])
    left, right = sorted(pixel(LV_X - LV_W / 2 - 0.04, 0)[1:2] + pixel(LV_X + LV_W / 2 + 0.04, 0)[1:2])
    out[top:bottom, left:right] = 0
    out[pixel(0, -0.42)[0]:, :WIDTH // 2] = 0
    return out


FFMPEG = shutil.which("ffmpeg")


def test_every_frame_is_the_whole_figure_and_every_kind_keeps_its_colors(bl, tmp_path):
    """A frame is the still (title, legend and its numbers, segment values, labels) with the
    wall of its phase and its phase label; the MP4 decodes to the still's colors (dE2000 < 2
    on the paper, the legend and the segments), lasts its cycles at its rate; GIF and APNG
    loop over the phases."""
    src = CardiacSource("phantom", phases=6, slices=4)
    kw = dict(points=32, size=WIDTH, dpi=DPI, samples=2)
    still = cardiac_figure(bl.context, src, str(tmp_path / "still.png"), FigureOptions(**kw))
    frames = tmp_path / "frames"
    cardiac_figure(bl.context, src, str(frames), FigureOptions(**kw, animate=str(frames), only_frames=(1,)))
    a = blender_pixels(bl, still.path)[..., :3]
    b = blender_pixels(bl, frames / "frame_0001.png")[..., :3]
    assert np.abs(_outside_the_lv(a) - _outside_the_lv(b)).mean() < 0.5          # the same figure around the LV
    assert (np.abs(_outside_the_lv(a) - 255).max(axis=-1) > 60).mean() > 0.05   # ... and that figure has ink
    video = tmp_path / "beat.mp4"
    res = cardiac_figure(bl.context, src, str(video), FigureOptions(**kw, animate=str(video), fps=12, cycles=2))
    assert res.frames == 6 and res.fps == 12
    if FFMPEG:
        probe = subprocess.run([shutil.which("ffprobe"), "-v", "error", "-select_streams", "v", "-count_frames",
                                "-show_entries", "stream=nb_read_frames,r_frame_rate,color_primaries", "-of", "json",
                                str(video)], capture_output=True, text=True)
        stream = json.loads(probe.stdout)["streams"][0]
        assert int(stream["nb_read_frames"]) == 12 and stream["r_frame_rate"] == "12/1"
        assert stream["color_primaries"] == "bt709"
        decoded = tmp_path / "decoded.png"
        subprocess.run([FFMPEG, "-v", "error", "-i", str(video), "-frames:v", "1", str(decoded)], check=True)
        c = np.asarray(Image.open(decoded).convert("RGB"))
        first = blender_pixels(bl, _frame_one(bl, src, kw, tmp_path))[..., :3]
        patches = [pixel(-0.95, 0.35), pixel(LEGEND_X + LEGEND_W / 2, (LEGEND_Z0 + LEGEND_Z1) / 2),
                   pixel(BULL_X, BULL_Z + BULL_R * 0.83), pixel(BULL_X + BULL_R * 0.55, BULL_Z - BULL_R * 0.2)]
        for r, col in patches:
            want, got = (np.median(img[r - 2:r + 3, col - 2:col + 3].reshape(-1, 3), 0) for img in (first, c))
            d = colour.delta_E(to_lab(want / 255, encoded=True), to_lab(got / 255, encoded=True), method="CIE 2000")
            assert d < 2.0, ((r, col), want, got)
    for kind in ("gif", "apng"):
        path = tmp_path / f"beat.{kind}"
        cardiac_figure(bl.context, src, str(path), FigureOptions(**kw, animate=str(path), fps=10))
        with Image.open(path) as im:
            assert im.n_frames == 6 and im.info.get("loop") == 0 and im.info.get("duration") == 100
    with pytest.raises(Exception, match=r"\.mp4 \(video\), \.gif, \.apng"):
        cardiac_figure(bl.context, src, str(tmp_path / "x.avi"), FigureOptions(**kw, animate=str(tmp_path / "x.avi")))
    assert not (tmp_path / "x.avi").exists()


def _frame_one(bl, src, kw, tmp_path):
    folder = tmp_path / "one"
    cardiac_figure(bl.context, src, str(folder), FigureOptions(**kw, animate=str(folder), only_frames=(1,)))
    return folder / "frame_0001.png"


def test_a_one_phase_animation_says_its_frames_are_identical(bl, tmp_path):
    folder = sunnybrook_case("SC-HF-I-4")
    res = cardiac_figure(bl.context, CardiacSource("sunnybrook", folder), str(tmp_path / "f"),
                         FigureOptions(points=32, size=WIDTH, dpi=DPI, samples=2, animate=str(tmp_path / "f"),
                                       only_frames=(1,)))
    assert any("frames are identical" in n for n in res.notes)


@pytest.mark.parametrize("steps", [4, 7])
def test_a_discrete_legend_is_labelled_at_its_class_edges(bl, tmp_path, steps):
    res = cardiac_figure(bl.context, CardiacSource("phantom", phases=4, slices=4), str(tmp_path / "d.png"),
                         FigureOptions(points=32, size=WIDTH, dpi=DPI, samples=2, mapping="discrete", steps=steps))
    legend = res.report["legend"]
    lo, hi = legend["ticks"][0], legend["ticks"][-1]
    edges = [lo + (hi - lo) * i / steps for i in range(steps + 1)]
    assert legend["labels"] == [edge_label(e, edges) for e in edges] and len(legend["labels"]) == steps + 1


@pytest.mark.parametrize("kw", [
    {}, {"lens": "mmt"}, {"lens": "speed", "segments": False}, {"aha_grid": False}, {"transparent": True},
    {"mapping": "discrete", "steps": 7}, {"parameter": "mmt"}, {"stress_bands": True, "levels": 3},
    {"parameter": "strain", "lens": "thickening"},
], ids=["default", "lens", "lens-points", "no-grid", "transparent", "7-classes", "mmt", "bands", "strain-lens"])
def test_no_text_collides_and_all_of_it_is_inside(bl, tmp_path, kw):
    """Every label's box (as Blender lays its font out) inside the frame and clear of every
    other, with or without lens, bands, segments, grid."""
    kw = dict(kw)
    levels = kw.pop("levels", 1)
    res = cardiac_figure(bl.context, CardiacSource("phantom", phases=8, slices=6, levels=levels),
                         str(tmp_path / "f.png"), FigureOptions(points=32, size=WIDTH, dpi=DPI, samples=1, **kw))
    boxes = res.report["legend"]["boxes"]
    for t, (x0, z0, x1, z1) in boxes:
        assert -1.0 <= x0 and x1 <= 1.0 and -0.5 <= z0 and z1 <= 0.5, (t, (x0, z0, x1, z1))
    for i, (a, (ax0, az0, ax1, az1)) in enumerate(boxes):
        for b, (bx0, bz0, bx1, bz1) in boxes[i + 1:]:
            overlap_x = min(ax1, bx1) - max(ax0, bx0)
            overlap_z = min(az1, bz1) - max(az0, bz0)
            assert overlap_x <= 0.002 or overlap_z <= 0.002, (a, b)
