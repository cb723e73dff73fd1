"""Cardiac wall parameters (thesis 4.2) against known answers: analytic walls, the phantom's
regions, hand-made sequences, and the real Sunnybrook study."""
import os
import re

import numpy as np
import pytest
from helpers.paths import SHARED, sunnybrook_case

from volumina.core.cardiac import aha, colormap
from volumina.core.cardiac import contours as contour_math
from volumina.core.cardiac import parameters as wall_params
from volumina.core.cardiac.geometry import bullseye_mesh, wall_mesh
from volumina.core.cardiac.phantom import PhantomSpec, lv_phantom
from volumina.core.cardiac.study import CardiacStudy
from volumina.core.errors import ParameterError

PLANE = np.array([[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]])
SUNNYBROOK = os.path.join(SHARED, "data", "sunnybrook", "SC-HF-I-2")


def circle(r, c=(0.0, 0.0), n=90):
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.stack([c[0] + r * np.cos(t), c[1] + r * np.sin(t)], axis=1)


def one(endo, epi, points=128):
    st = CardiacStudy(endo=[[[endo]]], epi=[[[epi]]], planes=PLANE).validate()
    return wall_params.wall_parameters(st, points=points)


def test_concentric_circles_give_r2_minus_r1_everywhere():
    p = one(circle(20), circle(28))
    t = p.thickness[0, 0, 0]
    assert np.all(np.abs(t - 8.0) < 0.08)                 # 1 %
    assert np.all(np.abs(p.thickness_nearest[0, 0, 0] - 8.0) < 0.08)
    assert 1 <= p.iterations[0, 0, 0] <= 5


def test_offset_circles_and_ellipse_match_the_analytic_normal_thickness():
    # offset circles: the centerline is near-circular, the normal thickness is the radial gap
    # between the two circles along the (near-radial) normal: 8 + d cos(theta) to first order
    p = one(circle(20, (1.0, 0.0), n=200), circle(28, n=200), points=256)
    t = p.thickness[0, 0, 0]
    assert t.min() == pytest.approx(7.0, abs=0.1) and t.max() == pytest.approx(9.0, abs=0.1)
    # an ellipse and its exact outward offset by 5 mm: thickness 5 everywhere
    a = np.linspace(0, 2 * np.pi, 400, endpoint=False)
    ell = np.stack([30 * np.cos(a), 18 * np.sin(a)], axis=1)
    epi = ell + 5 * contour_math.outward_normals(contour_math.counter_clockwise(ell))
    t = one(ell, epi, points=256).thickness[0, 0, 0]
    assert np.abs(t - 5.0).max() < 0.05


def kidney(n=400):
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    r = 26 - 8 * np.exp(-np.angle(np.exp(1j * (a - np.pi / 2))) ** 2 / 0.3)
    epi = contour_math.counter_clockwise(np.stack([r * np.cos(a), r * np.sin(a)], axis=1))
    return epi - 6 * contour_math.outward_normals(epi), epi


def test_concave_wall_index_matching_fails_but_the_centerline_is_right():
    endo, epi = kidney()
    p = one(endo, epi, points=128)
    assert np.abs(p.thickness[0, 0, 0] - 6.0).max() < 0.03
    centre = contour_math.counter_clockwise(endo).mean(axis=0)
    naive = wall_params.index_thickness(contour_math.resample(epi, 128, centre),
                                        contour_math.resample(endo, 128, centre))
    assert np.abs(naive - 6.0).max() > 0.5                # points of equal index are not opposite


def test_equations_4_1_and_4_2_on_hand_made_sequences():
    thick = np.array([5.0, 6.5, 9.0, 7.0])[None, :, None, None]        # (L, P, S, N)
    assert wall_params.wall_thickening(thick)[0, 0, 0] == pytest.approx(4.0)
    # a point going round a unit square's corners: 4 sides of 1 mm over 4 phases, closed
    square = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)[None, :, None, None, :]
    assert wall_params.wall_speed(square)[0, 0, 0] == pytest.approx(1.0)
    back_and_forth = np.array([[0, 0, 0], [3, 0, 0]], float)[None, :, None, None, :]
    assert wall_params.wall_speed(back_and_forth)[0, 0, 0] == pytest.approx(3.0)   # 3 there, 3 back, /2
    seq = np.array([[1, 3, 2, 1], [1, 1, 1, 5], [2, 4, 1, 0]], float).T[None, :, None, :]  # (1, 4, 1, 3)
    phase, dev = wall_params.moment_of_maximum_thickness(seq)
    assert list(phase[0, 0]) == [1, 3, 1] and list(dev[0, 0]) == [0, 2, 0]
    # round the cycle: most points peak in the last of 10 phases, one in the first
    ten = np.zeros((1, 10, 1, 5))
    ten[0, 9, 0, :4] = 1.0
    ten[0, 0, 0, 4] = 1.0
    _, dev = wall_params.moment_of_maximum_thickness(ten)
    assert list(dev[0, 0]) == [0, 0, 0, 0, 1]                # one phase late, not nine early


@pytest.fixture(scope="module")
def phantom():
    study, truth = lv_phantom(PhantomSpec(phases=20, slices=10, levels=2, points=256))
    return study.validate(), truth, wall_params.wall_parameters(study, points=128)


def test_phantom_abnormal_regions_are_recovered(phantom):
    study, truth, p = phantom
    tr = {k: v[..., ::2] for k, v in truth.items()}          # 128 of the 256 drawn points
    assert not p.notes and np.all(p.iterations >= 1)
    # measured: thickening mean error 0.011 mm (max 0.26 at region edges), speed 0.027 mm
    # per phase (max 0.19), moment of maximum thickness exact in region cores
    assert np.nanmean(np.abs(p.thickening - tr["thickening"])) < 0.05
    assert np.nanmax(np.abs(p.thickening - tr["thickening"])) < 0.5
    assert np.nanmean(np.abs(p.speed - tr["speed"])) < 0.06
    assert np.nanmean(np.abs(p.mmt - tr["delay"])) < 0.1
    normal = (tr["hypokinetic"] == 0) & (tr["dyssynchronous"] == 0) & (tr["fast"] == 0)
    for lv in range(2):
        n_, h = normal[lv], tr["hypokinetic"][lv] > 0.9
        assert p.thickening[lv][h].max() < 0.5 * p.thickening[lv][n_].min()   # hypokinetic
    core = tr["dyssynchronous"] > 0.9
    assert np.all(p.mmt[core] == 4) and np.all(p.mmt[normal] == 0)          # 4 phases late
    fast = tr["fast"] > 0.9
    assert p.speed[fast].min() > 1.5 * p.speed[normal].max()
    # stress: normal thickening grows at level 2, the hypokinetic region loses more
    assert p.thickening[1][normal[1]].mean() > p.thickening[0][normal[0]].mean() + 0.5


def test_sunnybrook_end_diastolic_thickness_is_plausible():
    """Real contours (heart failure with infarction). Measured, centerline / nearest (mm):
    slices 3-11 means 7.64 8.10 7.30 7.81 7.98 7.65 6.36 5.99 7.26; overall 7.34 / 7.22
    (before the local normal search and the symmetric nearest-point thickness: 7.35 / 7.30;
    slice 11 changed most, 7.30 -> 7.26). Published healthy end-diastolic range roughly
    5-8 mm."""
    from volumina.core.cardiac.io_sunnybrook import read_sunnybrook
    sunnybrook_case("SC-HF-I-2")
    st = read_sunnybrook(SUNNYBROOK)
    assert (st.levels, st.phases, st.slices) == (1, 20, 13)
    p = wall_params.wall_parameters(st, points=128)
    ed = 19                                   # the epicardia are drawn at this phase only
    drawn = np.isfinite(p.thickness[0, ed]).any(axis=1)
    assert drawn.sum() == 9
    per_slice = np.nanmean(p.thickness[0, ed][drawn], axis=1)
    assert np.all((per_slice > 4.5) & (per_slice < 10.0))
    overall, nearest = np.nanmean(p.thickness[0, ed]), np.nanmean(p.thickness_nearest[0, ed])
    assert 6.0 < overall < 9.0 and abs(overall - nearest) < 0.3
    assert overall == pytest.approx(7.34, abs=0.05)       # regression of the measured value
    # end-systole has endocardia only: thickness there, and thickening, are not computed
    assert np.isnan(p.thickness[0, 6]).all() and np.isnan(p.thickening).all()
    assert any("every phase" in n for n in p.notes)


def test_aha_segments_and_means():
    seg = aha.segments(10, 360, rings=aha.slice_rings(10, apex_cap=True))
    assert set(np.unique(seg)) == set(range(1, 18))
    assert seg[0, 359] == 1 and seg[0, 1] == 2 and seg[0, 61] == 3     # 1 ends at the reference
    assert seg[4, 1] == 8 and seg[7, 0] == 13 and seg[7, 60] == 14 and seg[9, 0] == 17
    assert 17 not in aha.segments(10, 360)                             # no cap: no apex segment
    # thirds by position: slices crowded at the base stay basal
    assert list(aha.slice_rings(6, positions=[0, 2, 4, 6, 30, 60])) == [0, 0, 0, 0, 1, 2]
    vals = np.broadcast_to(np.arange(10.0)[:, None], (10, 360))
    means = aha.segment_means(vals, seg)
    assert means[16] == 9 and means[0] < means[6] < means[12]


def test_color_mappings():
    v = np.array([0.0, 2.5, 5.0, 7.5, 10.0])
    assert np.allclose(colormap.position(v, 0, 10), [0, 0.25, 0.5, 0.75, 1])
    assert np.allclose(colormap.position(v, 0, 10, "discrete", steps=3), [0, 0, 0.5, 1, 1])
    s = colormap.position(v, 0, 10, "smoothstep", p_left=2.5, p_right=7.5)
    assert np.allclose(s, [0, 0, 0.5, 1, 1])
    assert np.allclose(colormap.position(v, 0, 10, "smoothstep", p_left=5, p_right=5), [0, 0, 1, 1, 1])
    rb = colormap.colors(v, 0, 10, "red-blue")
    assert np.allclose(rb[0], [0, 0, 1]) and np.allclose(rb[-1], [1, 0, 0])
    # the perceptual range: lightness rises steadily (Oklab L), colors stay in gamut
    stops = colormap.color_range("dark-yellow")
    import colour
    lab = colour.XYZ_to_Oklab(colour.RGB_to_XYZ(stops, colour.RGB_COLOURSPACES["sRGB"],
                                                apply_cctf_encoding=False))
    assert np.all(np.diff(lab[:, 0]) > 0) and stops.min() >= 0 and stops.max() <= 1
    with pytest.raises(ParameterError, match="color range"):
        colormap.color_range("rainbow")


def test_the_default_color_map_is_ordered_for_everyone():
    """The default range: L* rises monotonically (it prints in grayscale), and simulated
    protanopia and deuteranopia (Machado et al. 2009, severity 1) still tell its ends apart
    by dE2000 >= 10; the thesis's red-blue stays available."""
    from volumina.core.colour_science import colour
    assert colormap.DEFAULT_RANGE == "viridis" and "red-blue" in colormap.RANGES
    lin = colormap.colors(np.linspace(0, 1, 101), 0, 1, colormap.DEFAULT_RANGE)
    sRGB = colour.RGB_COLOURSPACES["sRGB"]

    def lab(rgb):
        return colour.XYZ_to_Lab(colour.RGB_to_XYZ(rgb, sRGB, apply_cctf_encoding=False))
    L = lab(lin)[:, 0]
    assert np.all(np.diff(L) > 0) and L[-1] - L[0] > 60
    for kind in ("Protanomaly", "Deuteranomaly"):
        sim = np.clip(lin @ colour.matrix_cvd_Machado2009(kind, 1.0).T, 0, 1)
        assert colour.delta_E(lab(sim[0]), lab(sim[-1]), method="CIE 2000") >= 10, kind
        steps = colour.delta_E(lab(sim[:-10]), lab(sim[10:]), method="CIE 2000")
        assert steps.min() > 2, kind                     # every tenth of the range still a visible step


def test_legend_ranges_and_class_edges():
    from volumina.core.ticks import data_range, edge_label
    lo, hi, ticks = data_range(np.linspace(1.8, 10.5, 200), 0, 100)
    assert (lo, hi) == (0.0, 12.0) and ticks == [0.0, 2.0, 4.0, 6.0, 8.0, 10.0, 12.0]     # not 0-15
    edges = [0, 3.75, 7.5, 11.25, 15]
    assert [edge_label(e, edges) for e in edges] == ["0", "3.75", "7.5", "11.25", "15"]
    sevenths = [12 / 7 * k for k in range(8)]
    assert [edge_label(e, sevenths) for e in sevenths][-1] == "12" and edge_label(sevenths[1], sevenths) == "1.71"


def test_percent_thickening_per_segment_is_the_ratio_of_its_means():
    """Segment values are (mean ES - mean ED) / mean ED, not the mean of point ratios: a
    point of 1 mm thickening to 3 mm weighs no more than its millimetres."""
    seg = np.ones((1, 4), int)
    ed, es = np.array([[1.0, 4.0, 4.0, 4.0]]), np.array([[3.0, 5.0, 5.0, 5.0]])
    out = aha.segment_percent_change(ed, es, seg)
    assert out[0] == pytest.approx((np.mean(es) - np.mean(ed)) / np.mean(ed) * 100) and np.isnan(out[1:]).all()
    assert out[0] != pytest.approx(np.mean((es - ed) / ed) * 100)


def test_phantom_with_an_odd_number_of_phases():
    study, truth = lv_phantom(PhantomSpec(phases=15, slices=6, points=128))
    p = wall_params.wall_parameters(study.validate(), points=64)
    tr = {k: v[..., ::2] for k, v in truth.items()}
    assert study.phases == 15 and not p.notes
    # with an odd count end-systole falls between two phases of (nearly) equal thickness:
    # the measured peak (and so the median) may take either; the 4-phase delay of the
    # dyssynchronous core still shows against the normal wall, to within that phase
    core, normal = tr["dyssynchronous"] > 0.9, tr["dyssynchronous"] == 0
    assert abs((p.mmt[core].mean() - p.mmt[normal].mean()) - 4) <= 1
    assert np.abs(p.mmt - tr["peak_deviation"]).max() <= 2
    assert np.nanmean(np.abs(p.thickening - tr["thickening"])) < 0.05


def test_meshes_and_bullseye(phantom):
    study, _, p = phantom
    verts, faces = wall_mesh(p.epi_points[0, 0])
    assert verts.shape == (10 * 128 + 1, 3) and faces.shape == (9 * 128 + 128, 4)
    from volumina.core.cardiac.geometry import to_trimesh
    closed = to_trimesh(*wall_mesh(p.epi_points[0, 0], apex_cap=True, base_cap=True))
    assert closed.is_watertight and closed.is_winding_consistent
    # the closed epicardium encloses about the volume of its slices' areas times spacing
    area = np.mean([abs(contour_math.signed_area(contour_math.resample(study.epi[0][0][s], 256))) for s in range(10)])
    assert closed.volume == pytest.approx(area * 9 * 8.0, rel=0.15)
    assert not to_trimesh(verts, faces).is_watertight                    # open at the base
    v, f, fs, fl, fk = bullseye_mesh(10, 128, levels=2)
    assert f.shape == (10 * 2 * 128, 4) and fs.max() == 9 and fl.max() == 1
    r = np.linalg.norm(v[:, :2], axis=1)
    assert r.max() == pytest.approx(1.0) and r.min() == pytest.approx(0.0)


@pytest.mark.parametrize("endo, epi, message", [
    (circle(20, n=6), circle(28), "at least 8"),
    (circle(20, n=90)[:60], circle(28), "looks open"),          # two thirds of the way round
    (np.array([[0, 0], [10, 10], [10, 0], [0, 10], [5, -3], [12, 4], [3, 12], [-2, 5]], float),
     circle(40), "crosses itself"),
    (np.where(np.arange(90)[:, None] == 3, np.nan, circle(20)), circle(28), "finite"),
])
def test_bad_contours_are_clear_errors(endo, epi, message):
    with pytest.raises(ParameterError, match=message):
        CardiacStudy(endo=[[[endo]]], epi=[[[epi]]], planes=PLANE).validate()


def test_differing_slice_counts_are_refused():
    with pytest.raises(ParameterError, match="slice counts"):
        CardiacStudy(endo=[[[circle(20)], [circle(20), circle(20)]]],
                     epi=[[[circle(28)], [circle(28), circle(28)]]], planes=PLANE)


def test_volumina_json_and_npz_round_trip(tmp_path, phantom):
    from volumina.core.cardiac.io_volumina import read_study, write_study
    study, _, _ = phantom
    small = CardiacStudy(endo=[[ph[:3] for ph in lev[:4]] for lev in study.endo],
                         epi=[[ph[:3] for ph in lev[:4]] for lev in study.epi],
                         planes=study.planes[:3], times=study.times[:4], name="small")
    small.epi[0][1][2] = None                                  # a missing contour survives too
    for ext in ("json", "npz"):
        back = read_study(write_study(small, str(tmp_path / f"lv.{ext}")))
        assert (back.levels, back.phases, back.slices) == (2, 4, 3) and back.name == "small"
        assert back.epi[0][1][2] is None
        np.testing.assert_allclose(back.endo[1][3][2], small.endo[1][3][2])
        np.testing.assert_allclose(back.planes, small.planes)
    assert not [p for p in tmp_path.iterdir() if p.suffix == ".tmp"]
    (tmp_path / "bad.json").write_text('{"format": "other"}')
    from volumina.core.errors import VolumeReadError
    with pytest.raises(VolumeReadError, match="not a Volumina cardiac file"):
        read_study(str(tmp_path / "bad.json"))


def annulus_labels(r_in=20.0, r_out=30.0, n=96, slices=3, frames=2, lv=3, myo=2, empty_slice=None):
    y, x = np.mgrid[:n, :n]
    r = np.hypot(y - (n - 1) / 2, x - (n - 1) / 2)
    lab = np.zeros((n, n, slices, frames), np.int16)        # NIfTI order x, y, z, t
    lab[(r < r_out)] = myo
    lab[(r < r_in)] = lv
    if empty_slice is not None:
        lab[:, :, empty_slice] = 0
    return lab


def test_label_masks_give_contours_and_thickness(tmp_path):
    import nibabel as nib

    from volumina.core.cardiac.io_masks import read_label_nifti
    path = str(tmp_path / "seg.nii.gz")
    affine = np.diag([1.25, 1.25, 8.0, 1.0])
    nib.save(nib.Nifti1Image(annulus_labels(empty_slice=2), affine), path)
    st = read_label_nifti(path, "acdc")
    assert (st.phases, st.slices) == (2, 3)
    assert st.meta["missing"] == [(0, 2), (1, 2)]           # the slice without myocardium
    p = wall_params.wall_parameters(st, points=128)
    t = p.thickness[0, :, :2]
    # 10 pixels of 1.25 mm; the traced boundary is the mask's, within half a pixel
    assert abs(np.mean(t) - 12.5) < 0.4 and np.abs(t - 12.5).max() < 1.0
    assert np.isnan(p.thickness[0, :, 2]).all() and p.notes
    # the other convention finds no LV cavity with these labels... and says which to try
    nib.save(nib.Nifti1Image(annulus_labels(lv=3, myo=5), affine), path)
    with pytest.raises(ParameterError, match="convention"):
        read_label_nifti(path, "mnms")


def polar(radii):
    t = 2 * np.pi * np.arange(len(radii)) / len(radii)
    return np.stack([radii * np.cos(t), radii * np.sin(t)], axis=1)


def test_touching_contours_give_zero_there_and_the_truth_elsewhere():
    """Concentric circles of 20 and 28 mm whose endocardium bulges onto the epicardium over
    20 degrees (real at the base): thickness 0 on the touching arc (never the far wall,
    56 mm across), 8 mm where the wall is concentric."""
    deg = np.arange(720) / 2.0
    d = np.abs(np.angle(np.exp(1j * np.radians(deg - 90.0)), deg=True))       # from 90 degrees
    r = np.where(d < 10, 28.0, np.where(d < 30, 28.0 - 8.0 * (d - 10) / 20, 20.0))
    st = CardiacStudy(endo=[[[polar(r)]]], epi=[[[circle(28, n=720)]]], planes=PLANE).validate()
    p = wall_params.wall_parameters(st, points=360, reference_angle=0.0)
    t = p.thickness[0, 0, 0]
    k = np.arange(360)                                   # point k at about k degrees
    assert np.abs(t[np.abs(k - 90) < 6]).max() < 0.3
    far = np.abs(np.angle(np.exp(1j * np.radians(k - 90.0)), deg=True)) > 50    # 20 degrees past the bulge
    assert np.abs(t[far] - 8.0).max() < 0.01
    assert t.max() < 9.0 and p.fallback[0, 0, 0] > 0      # fell back on the arc, and said so
    assert any("nearest-point thickness" in n for n in p.notes)


def test_slight_crossings_touch_and_real_crossings_leave_the_slice_out():
    epi = circle(28, n=180)
    ok = polar(np.where(np.abs(np.arange(180) - 45) < 4, 28.6, 20.0))   # 0.6 mm out on 7 points
    swapped = circle(30)                                                # wholly outside
    st = CardiacStudy(endo=[[[ok, swapped]]], epi=[[[epi, circle(28)]]], planes=np.repeat(PLANE, 2, axis=0),
                      sources={("endo", 0, 0, 1): "b.txt", ("epi", 0, 0, 1): "b-epi.txt"}).validate()
    assert st.endo[0][0][1] is None and st.epi[0][0][1] is None          # the crossing pair is out
    assert any("left out phase 1, slice 2 (b.txt, b-epi.txt)" in n for n in st.notes)
    assert any("taken as touching" in n for n in st.notes)
    assert np.all(np.linalg.norm(st.endo[0][0][0], axis=1) <= 28.0 + 1e-6)  # moved onto the epicardium
    p = wall_params.wall_parameters(st, points=90, reference_angle=0.0)
    assert np.isfinite(p.thickness[0, 0, 0]).all() and np.isnan(p.thickness[0, 0, 1]).all()


def test_self_touching_and_empty_contours_are_refused(tmp_path):
    """A lobed contour pinched so that two parts meet (no crossing) is not a wall."""
    t = np.linspace(0, 2 * np.pi, 200, endpoint=False)
    x, y = 20 * np.cos(t), 12 * np.sin(2 * t)                 # a figure-eight meets itself at the centre
    eight = np.stack([x, np.abs(y) * np.sign(np.sin(t))], axis=1)
    with pytest.raises(ParameterError, match="touches itself|crosses itself"):
        CardiacStudy(endo=[[[eight]]], epi=[[[circle(40)]]], planes=PLANE).validate()
    from volumina.core.cardiac.io_sunnybrook import read_contour_file
    from volumina.core.errors import VoluminaError
    empty = tmp_path / "IM-0001-0001-icontour-manual.txt"
    empty.write_text("\n")
    with pytest.raises(VoluminaError, match="is empty"):
        read_contour_file(str(empty))


def test_truncated_and_empty_volumina_files_are_one_line_errors(tmp_path):
    from volumina.core.cardiac.io_volumina import read_study, write_study
    from volumina.core.errors import VoluminaError
    study, _ = lv_phantom(PhantomSpec(phases=2, slices=3, points=16))
    good = tmp_path / "lv.npz"
    write_study(study, str(good))
    cut = tmp_path / "cut.npz"
    cut.write_bytes(good.read_bytes()[:200])
    for path, message in ((cut, "not a valid Volumina cardiac file"), (tmp_path / "none.json", "no such file")):
        with pytest.raises(VoluminaError, match=message) as err:
            read_study(str(path))
        assert "\n" not in str(err.value)
    (tmp_path / "e.json").write_text("")
    with pytest.raises(VoluminaError, match="is empty"):
        read_study(str(tmp_path / "e.json"))
    back = read_study(str(good))
    assert back.sources[("endo", 0, 1, 2)] == "lv.npz:endo_0_1_2"


def test_rv_insertion_from_a_label_map_places_segment_1():
    """A label map with the RV wrapped round the septum at the image's left (screen 180
    degrees, so its insertions at 120 and 240; image up is anterior): point 0 lands on the
    anterior insertion, and the septum follows clockwise on screen (sign -1 in x-y)."""
    from volumina.core.cardiac.io_masks import study_from_labels
    n = 96
    yy, xx = np.mgrid[:n, :n].astype(float)
    cx = cy = 48.0
    r = np.hypot(xx - cx, yy - cy)
    screen = np.degrees(np.arctan2(-(yy - cy), xx - cx)) % 360
    lab = np.zeros((n, n), int)
    lab[r < 26] = 2                                         # myocardium (ACDC 2)
    lab[r < 18] = 3                                         # LV cavity (ACDC 3)
    lab[(r >= 26) & (r < 36) & (np.abs(screen - 180) < 60)] = 1     # the RV round the septum
    planes = np.array([[[0.0, 0.0, -8.0 * z], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]] for z in range(3)])
    st = study_from_labels(np.stack([lab] * 3)[None], (1.0, 1.0), planes)
    o = st.meta["orientation"]
    assert "RV insertion" in o.source and o.septum_sign == -1
    np.testing.assert_allclose(np.degrees(o.reference) % 360, 360 - 120, atol=6)   # screen 120 = x-y -120
    p = wall_params.wall_parameters(st, points=72)
    seg = aha.segments(3, 72, p.septum_sign, aha.slice_rings_of(st))
    centre = np.stack([np.cos(p.reference[0]), np.sin(p.reference[0])])
    assert seg[0, 0] == 2 and seg[0, -1] == 2 and seg[0, 1] == 1   # point 0 on the 1|2 boundary, septum clockwise
    assert np.degrees(np.arctan2(-centre[1], centre[0])) % 360 == pytest.approx(120, abs=6)


def test_percent_thickening_is_exact_on_the_phantom():
    """Concentric walls (the phantom without its special regions): WT_ED = thickness,
    WT_ES = thickness + thickening, so the percent is 100 x thickening / thickness."""
    from volumina.core.cardiac import report as report_module
    spec = PhantomSpec(phases=12, slices=4, points=64, hypokinetic=None, dyssynchronous=None, fast=None)
    study, _ = lv_phantom(spec)
    p = wall_params.wall_parameters(study, points=64)
    ed, es, _ = report_module.ed_es(study)
    assert (ed, es) == (0, 6)                               # relaxed at phase 1, contracted at 7
    want = 100.0 * spec.thickening_mm / spec.thickness_mm
    np.testing.assert_allclose(p.percent[0], want, atol=0.2)            # computed once, in parameters.py
    doc = report_module.report(study, p)
    assert doc["phases"] == {"ed": 1, "es": 7} and set(doc) == set(report_module.SCHEMA_KEYS)
    assert doc["overall"]["thickening_percent"] == pytest.approx(want, abs=0.2)


@pytest.mark.parametrize("case", ["SC-HF-I-2", "SC-HF-I-4", "SC-HF-I-5"])
def test_every_sunnybrook_case_reads_whole_and_stays_local(case):
    """The three real cases (SC-HF-I-5's basal endocardium crosses its epicardium by up to
    about 1 mm): each reads, each slice's thickest point is a wall the nearest-point method
    sees too (not a far-wall run), and the report has ED/ES and per-slice values.
    Measured: per-slice max / median at most 2.03 (SC-HF-I-2 slice 8: 14.1 mm where the
    nearest-point thickness is 13.8 mm: a thick wall)."""
    from volumina.core.cardiac.io_sunnybrook import read_sunnybrook
    from volumina.core.cardiac.report import report
    folder = sunnybrook_case(case)
    st = read_sunnybrook(folder)
    p = wall_params.wall_parameters(st, points=128)
    doc = report(st, p)
    ed = doc["phases"]["ed"] - 1
    t, near = p.thickness[0, ed], p.thickness_nearest[0, ed]
    drawn = np.isfinite(t).all(axis=1)
    assert drawn.sum() >= 8
    assert np.all(np.nanmax(t[drawn], axis=1) <= 1.15 * np.nanmax(near[drawn], axis=1) + 0.5)
    assert np.all(np.nanmax(t[drawn], axis=1) < 2.1 * np.nanmedian(t[drawn], axis=1))
    assert 6.0 < doc["overall"]["ed_thickness_mm"] < 8.5
    assert doc["overall"]["thickening_percent"] is None and any("end-systole" in n for n in doc["notes"])


def test_the_text_report_lines_up_its_columns_and_names_its_units():
    """The table a reader sees in a terminal: each slice row ends every column where its
    heading ends, the numbers are the report's (positions to 0.1 mm, thicknesses to 0.01),
    '-' where nothing is measured, and the overall line says its units."""
    from volumina.core.cardiac.report import format_table, report
    study, _ = lv_phantom(PhantomSpec(phases=6, slices=5, points=64))
    study.epi[0][2][1] = None                             # one image with its epicardium missing
    doc = report(study, wall_params.wall_parameters(study, points=64))
    lines = format_table(doc).splitlines()
    head, rows = lines[1], lines[2:2 + len(doc["slices"])]
    ends = [m.end() for m in re.finditer(r"\S+(?: \S+)*", head)]    # headings are one or two words
    assert len(ends) == 8
    for line, r in zip(rows, doc["slices"]):
        assert len(line) == len(head)
        assert [m.end() for m in re.finditer(r"\S+", line)] == ends
        fields = line.split()
        assert float(fields[1]) == pytest.approx(r["position_mm"], abs=0.05)
        assert float(fields[2]) == pytest.approx(r["ed_thickness_mm"], abs=0.005)
    overall = next(line for line in lines if line.startswith("overall: "))
    assert f"ED thickness {doc['overall']['ed_thickness_mm']:.2f} mm" in overall
    assert "percent thickening" in overall and " %" in overall
    assert any("both contours are drawn in 29 of the 30" in line for line in lines)
    # the 17 AHA segments, one line each, their means as the report has them
    at = lines.index(next(line for line in lines if line.startswith("AHA segments")))
    seg_lines = lines[at + 2:at + 19]
    assert [int(line.split()[0]) for line in seg_lines] == list(range(1, 18))
    for line in seg_lines:
        n = line.split()[0]
        want = doc["aha"][n]["ed_thickness_mm"]
        assert (want is None and "-" in line) or f"{want:.2f}" in line


def test_the_wall_at_an_angle_is_the_segment_there():
    """The wall named under a figure's LV (the side turned to the viewer) is the mid-ring
    segment the points at that angle belong to, for either septum side."""
    for sign in (1, -1):
        seg = aha.segments(3, 360, sign)[1]                   # mid ring: segments 7-12, one point per degree
        for deg in range(0, 360, 7):
            assert aha.wall_at(deg, sign) == aha.NAMES[seg[deg] - 1].split(" ", 1)[1]
    assert aha.wall_at(-30) == "anterior" and aha.wall_at(30) == "anteroseptal" and aha.wall_at(30, -1) == "anterior"
    assert aha.wall_at(150) == "inferior" and aha.wall_at(270) == "anterolateral"


def test_a_mean_shape_whose_contours_repeat_points_reads_whole():
    """A mean LV shape sliced into contours (a shape atlas's mesh cut by planes) repeats some
    points three times within 1e-18 mm: they are one point, not a pinch, and every slice's
    thickness comes out as its concentric walls give (12 - 8 = 4 mm)."""
    def repeating(r, k0):
        c = circle(r, n=60)
        return np.concatenate([c[:k0], c[k0:k0 + 1] + 1e-18, c[k0:k0 + 1] + 2e-18, c[k0:], c[:1]])
    planes = np.array([[[0.0, 0.0, -10.0 * s], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]] for s in range(4)])
    study = CardiacStudy(endo=[[[repeating(8.0, 7 + s) for s in range(4)]]],
                         epi=[[[repeating(12.0, 20 + s) for s in range(4)]]], planes=planes).validate()
    params = wall_params.wall_parameters(study, points=64)
    assert np.isfinite(params.thickness).all()
    np.testing.assert_allclose(params.thickness, 4.0, atol=0.05)
    near = np.array([[0.0, 0.0], [1.0, 0.0], [1.0 + 1e-18, 0.0], [1.0, 1.0]])
    assert contour_math.merge_near_points(near).shape == (3, 2)


def test_round_class_edges_scales_and_their_refusals():
    from volumina.core.cardiac.colormap import display_range, round_classes, uniform_edges
    assert round_classes(10, 60, 5) == (10.0, 60.0)
    assert round_classes(2.1, 13.7, 5) == (0.0, 15.0)           # edges 0, 3, 6, ... (not 2.1, 4.42, ...)
    lo, hi = round_classes(11.3, 57.9, 7)
    step = (hi - lo) / 7
    assert lo <= 11.3 and hi >= 57.9 and step in (10.0, 20.0) and lo % step == 0
    assert display_range((3.2, 17.9), "linear", 5) == (3.2, 17.9)            # a continuous map keeps the data's
    assert display_range((3.2, 17.9), "discrete", 5, scale=(0, 20)) == (0.0, 20.0)
    assert uniform_edges((0, 5, 10, 15)) == (0.0, 15.0, 3)
    for bad in ((0, 5, 12), (0, 5), (5, 0, -5)):
        with pytest.raises(Exception, match="class edges"):
            uniform_edges(bad)


def test_the_default_classes_stay_apart_for_every_reader():
    """5 viridis classes (the default): neighbours at least dE2000 10 apart for normal
    vision, protan, deutan and tritan readers (Machado 2009, simulated here with
    colour-science's matrices directly) and in grayscale; 7 do not, and the figure says so."""
    import colour

    from volumina.core.cardiac.colormap import colors, separation_note
    lin = np.clip(colors((np.arange(5) + 0.5) / 5, 0, 1, "viridis", "discrete", 5), 0, 1)
    views = [lin, np.repeat((lin @ [0.2126, 0.7152, 0.0722])[:, None], 3, 1)]
    views += [np.clip(lin @ colour.blindness.matrix_cvd_Machado2009(k, 1.0).T, 0, 1)
              for k in ("Protanomaly", "Deuteranomaly", "Tritanomaly")]
    for v in views:
        lab = colour.XYZ_to_Lab(colour.sRGB_to_XYZ(colour.cctf_encoding(v, function="sRGB")))
        assert min(colour.delta_E(lab[i], lab[i + 1], method="CIE 2000") for i in range(4)) >= 10
    assert separation_note("viridis", 5) is None
    note = separation_note("viridis", 7)
    assert note and "protan" in note and "5 or fewer" in note


def test_strain_of_a_phantom_with_known_shortening():
    """A phantom without special regions: its endocardium shrinks to 70 % of its radius at
    end-systole (phase P/2) and its wall thickens from T0 to T0 + dT everywhere, so the
    endocardial circumferential strain is -30 % and the mid-wall's is the change of r + T/2,
    on every slice: within 1 % of the analytic values, per point, per segment and globally;
    radial strain is the thickening, dT / T0."""
    from volumina.core.cardiac.report import report
    sp = PhantomSpec(phases=10, slices=6, points=128, hypokinetic=None, dyssynchronous=None, fast=None)
    study, _ = lv_phantom(sp)
    p = wall_params.wall_parameters(study, points=64)
    doc = report(study, p)
    assert doc["phases"] == {"ed": 1, "es": 6}
    depth = np.arange(sp.slices) / (sp.slices - 1)
    r0 = sp.base_radius_mm * np.sqrt(1 - 0.75 * depth ** 2)
    mid_ed, mid_es = r0 + sp.thickness_mm / 2, 0.7 * r0 + (sp.thickness_mm + sp.thickening_mm) / 2
    want = (mid_es - mid_ed) / mid_ed * 100                            # per slice (circles: length ~ radius)
    got = np.nanmean(p.strain[0], axis=1)
    np.testing.assert_allclose(got, want, rtol=0.01)
    assert np.nanstd(p.strain[0], axis=1).max() < 0.01 * np.abs(want).min()     # uniform round each slice
    length_ed, length_es = (2 * np.pi * mid_ed).sum(), (2 * np.pi * mid_es).sum()
    overall = doc["overall"]
    assert overall["global_circumferential_strain_percent"] == pytest.approx(
        (length_es - length_ed) / length_ed * 100, rel=0.01)
    assert overall["global_endocardial_strain_percent"] == pytest.approx(-30.0, rel=0.01)
    assert overall["radial_strain_percent"] == pytest.approx(sp.thickening_mm / sp.thickness_mm * 100, rel=0.01)
    segs = [doc["aha"][str(k)]["circumferential_strain_percent"] for k in range(1, 17)]
    assert all(s is not None and -40 < s < -10 for s in segs[:16])
