"""Surfaces out (issue 40): structures and iso-surfaces as meshes in the scene and as files
(STL, OBJ, PLY, glTF), the colored LV as a model, and the web pages that show them; checked
against analytic shapes, trimesh and nibabel (independent readers), the Khronos glTF
validator and headless Chromium."""
import json
import os
import shutil
import struct
import subprocess

import nibabel as nib
import numpy as np
import pytest
import trimesh
from helpers.cli import run_cli
from helpers.paths import ROOT
from PIL import Image

from volumina.core.cardiac import colormap
from volumina.core.io.mesh_files import srgb8
from volumina.core.surfaces import SurfaceOptions
from volumina.services.ingest import ImportOptions, import_study
from volumina.services.study import Study
from volumina.services.surfaces import add_surface_objects, study_surfaces

JS = os.path.join(ROOT, "tools", "js")
VALIDATOR = os.path.join(JS, "node_modules", "gltf-validator")
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")
SPACING = (0.9, 0.8, 1.3)          # odd, anisotropic voxels: placement must follow them
SPHERE_MM = (40.0, 36.0, 52.0), 11.0     # centre (voxel-grid mm from the first voxel), radius


def _grid(shape=(96, 90, 80)):
    idx = np.indices(shape, dtype=float)
    return [idx[a] * SPACING[a] for a in range(3)]


def _label_study(tmp_path, with_table=True):
    """A CT-like image, a label map of a sphere (1) and a box (2) beside it (NIfTI, an
    affine with the spacing and an offset origin), and its names table (JSON)."""
    x, y, z = _grid()
    (cx, cy, cz), r = SPHERE_MM
    labels = np.zeros(x.shape, np.uint8)
    labels[(x - cx) ** 2 + (y - cy) ** 2 + (z - cz) ** 2 <= r * r] = 1
    labels[60:80, 10:30, 10:30] = 2
    affine = np.diag([*SPACING, 1.0])
    affine[:3, 3] = (-30.0, 12.0, 5.0)
    image = np.where(labels > 0, 200, -800).astype(np.int16)
    nib.save(nib.Nifti1Image(image, affine), str(tmp_path / "ct.nii.gz"))
    nib.save(nib.Nifti1Image(labels, affine), str(tmp_path / "seg.nii.gz"))
    if with_table:
        (tmp_path / "seg.json").write_text(json.dumps({"1": "tumour", "2": "kidney"}))
    return tmp_path / "ct.nii.gz", tmp_path / "seg.nii.gz", affine


def _ras_to_lps(points):
    return np.asarray(points) * [-1.0, -1.0, 1.0]


def test_sphere_surface_is_accurate_closed_and_keeps_its_volume(bl, scene, tmp_path):
    ct, seg, affine = _label_study(tmp_path)
    obj, _ = import_study(bl.context, str(ct), ImportOptions(label_map=str(seg), label_names=str(tmp_path / "seg.json"),
                                                              max_voxels=10 ** 7))
    study = Study(obj)
    surfaces = study_surfaces(bl.context, study, ["tumour"], None, SurfaceOptions(smooth=10))
    assert [s.name for s in surfaces] == ["tumour"]
    s = surfaces[0]
    # the analytic sphere in patient LPS mm: nibabel's affine (RAS) of the voxel centre
    centre_vox = np.asarray(SPHERE_MM[0]) / SPACING
    centre = _ras_to_lps(nib.affines.apply_affine(affine, centre_vox))
    mesh = trimesh.Trimesh(s.vertices, s.faces, process=True)
    assert mesh.is_watertight and mesh.is_winding_consistent
    distance = np.abs(np.linalg.norm(mesh.vertices - centre, axis=1) - SPHERE_MM[1])
    assert distance.mean() < 0.25 * min(SPACING), distance.mean()
    sphere = 4.0 / 3.0 * np.pi * SPHERE_MM[1] ** 3
    assert abs(s.volume_mm3 - sphere) / sphere < 0.02, (s.volume_mm3, sphere)
    assert abs(mesh.volume - sphere) / sphere < 0.02
    # smoothing keeps the enclosed volume (Taubin, rescaled): within 2 % of the unsmoothed
    rough = study_surfaces(bl.context, study, ["tumour"], None, SurfaceOptions(smooth=0))[0]
    assert abs(s.volume_mm3 - rough.volume_mm3) / rough.volume_mm3 < 0.02


def test_triangle_budget_and_filled_cavities(bl, scene, tmp_path):
    """--max-triangles coarsens a surface to its budget and keeps it closed; --fill-holes
    fills a hollow structure's cavity (a shell becomes a ball)."""
    x, y, z = _grid((64, 64, 64))
    r = np.sqrt((x - 28) ** 2 + (y - 25) ** 2 + (z - 40) ** 2)
    shell = ((r <= 16) & (r >= 10)).astype(np.uint8)
    affine = np.diag([*SPACING, 1.0])
    nib.save(nib.Nifti1Image(shell * 100, affine), str(tmp_path / "img.nii.gz"))
    nib.save(nib.Nifti1Image(shell, affine), str(tmp_path / "shell.nii.gz"))
    obj, _ = import_study(bl.context, str(tmp_path / "img.nii.gz"),
                          ImportOptions(label_map=str(tmp_path / "shell.nii.gz")))
    study = Study(obj)
    full = study_surfaces(bl.context, study, None, None, SurfaceOptions())[0]
    small = study_surfaces(bl.context, study, None, None, SurfaceOptions(max_triangles=3000))[0]
    assert len(small.faces) <= 3000 < len(full.faces)
    assert trimesh.Trimesh(small.vertices, small.faces).is_watertight
    assert abs(small.volume_mm3 - full.volume_mm3) / full.volume_mm3 < 0.05
    shell_volume = 4 / 3 * np.pi * (16 ** 3 - 10 ** 3)
    assert abs(full.volume_mm3 - shell_volume) / shell_volume < 0.03          # the cavity's surface faces inwards
    filled = study_surfaces(bl.context, study, None, None, SurfaceOptions(fill_holes=True))[0]
    ball = 4 / 3 * np.pi * 16 ** 3
    assert abs(filled.volume_mm3 - ball) / ball < 0.03
    assert any("cavities filled" in n for n in filled.notes)


def test_two_structures_become_named_colored_objects_and_glb_nodes(bl, scene, tmp_path):
    ct, seg, _ = _label_study(tmp_path)
    obj, _ = import_study(bl.context, str(ct), ImportOptions(label_map=str(seg), label_names=str(tmp_path / "seg.json"),
                                                              max_voxels=10 ** 7))
    study = Study(obj)
    before = set(bl.data.objects.keys())
    assert bl.ops.volumina.make_surfaces() == {"FINISHED"}
    made = [bl.data.objects[n] for n in set(bl.data.objects.keys()) - before]
    assert sorted(o.name for o in made) == ["kidney", "tumour"]
    table = study.volume().atlas.table
    for o in made:
        assert o.type == "MESH" and o.parent == obj and len(o.data.polygons) > 100
        assert o.users_collection[0].name == f"{study.name} surfaces"
        color = o.data.materials[0].diffuse_color[:3]
        number = next(n for n, e in table.items() if e.name == o.name)
        want = table[number].color if table[number].color is not None else _structure_color(o.name)
        np.testing.assert_allclose(color, want, atol=1e-3)
    # made again, it replaces its objects (no "tumour.001")
    assert bl.ops.volumina.make_surfaces() == {"FINISHED"}
    assert not any(n.endswith(".001") for n in bl.data.objects.keys())
    out = tmp_path / "both.glb"
    assert bl.ops.volumina.export_surfaces(filepath=str(out), web_page=True) == {"FINISHED"}
    glb = trimesh.load(str(out))
    assert sorted(glb.graph.nodes_geometry) == ["kidney", "tumour"]
    # metres, +Y up: the sphere's height (superior-inferior, glTF Y) is its diameter in metres
    tumour = glb.geometry["tumour"]
    assert abs(np.ptp(tumour.vertices[:, 1]) - 2 * SPHERE_MM[1] / 1000) < 0.002
    assert (tmp_path / "both.html").stat().st_size > 100_000


def test_cli_writes_every_format_checked_closed_in_millimetres(tmp_path):
    ct, seg, _ = _label_study(tmp_path)
    out = tmp_path / "out"
    done = run_cli("surfaces", "--input", ct, "--labels", seg, "--label-names", tmp_path / "seg.json", "--out", out,
                   "--max-voxels", "10000000")
    assert done.returncode == 0, done.stderr[-3000:]
    names = sorted(os.listdir(out))
    assert names == ["kidney.stl", "surfaces.glb", "surfaces.mtl", "surfaces.obj", "surfaces.ply", "tumour.stl"]
    stl = trimesh.load(str(out / "tumour.stl"))
    assert stl.is_watertight
    assert abs(stl.extents.max() - 2 * SPHERE_MM[1]) < 1.0          # millimetres
    box = trimesh.load(str(out / "kidney.stl"))
    assert box.is_watertight
    np.testing.assert_allclose(sorted(box.extents), sorted(np.array([20, 20, 20]) * SPACING), atol=1.5)
    obj = (out / "surfaces.obj").read_text()
    assert "o tumour" in obj and "usemtl kidney" in obj
    ply = trimesh.load(str(out / "surfaces.ply"))
    assert len(np.unique(ply.visual.vertex_colors[:, :3], axis=0)) == 2
    bad = run_cli("surfaces", "--input", ct, "--labels", seg, "--label-names", tmp_path / "seg.json", "--structures",
                  "liver", "--out", tmp_path / "x.stl")
    assert bad.returncode == 2 and "liver" in bad.stderr and "tumour" in bad.stderr
    assert not (tmp_path / "x.stl").exists()


def test_largest_part_drops_the_table(bl, scene, tmp_path):
    """A CT of a 'head' (a ball of bone) lying on a 'table' (a slab of the same density
    apart from it): the largest part alone is the head."""
    shape = (80, 80, 60)
    idx = np.indices(shape, dtype=float)
    head = (idx[0] - 40) ** 2 + (idx[1] - 35) ** 2 + (idx[2] - 30) ** 2 <= 20 ** 2
    data = np.where(head, 700, -1000).astype(np.int16)
    data[:, 66:70, :] = 700                               # the table, below the head (posterior, +y)
    nib.save(nib.Nifti1Image(data, np.eye(4)), str(tmp_path / "head.nii.gz"))
    obj, _ = import_study(bl.context, str(tmp_path / "head.nii.gz"), ImportOptions(max_voxels=10 ** 7))
    study = Study(obj)
    # halfway between the values: the surface lies halfway between inside and outside voxels
    both = study_surfaces(bl.context, study, None, -150.0, SurfaceOptions(smooth=0))[0]
    alone = study_surfaces(bl.context, study, None, -150.0, SurfaceOptions(smooth=0, largest=True))
    s = alone[0]
    assert any("largest part kept" in n for n in s.notes)
    ball = 4.0 / 3.0 * np.pi * 20 ** 3
    assert abs(s.volume_mm3 - ball) / ball < 0.03
    assert both.volume_mm3 > 1.5 * ball                  # the table was there before
    objects = add_surface_objects(bl.context, study, alone)
    assert len(objects) == 1


def _phantom_lv(tmp_path, *extra):
    return run_cli("cardiac-figure", "--phantom", "--parameter", "thickening", "--bullseye", "points",
                   "--size", "400", "--dpi", "60", "--points", "48", "--report", tmp_path / "report.json",
                   "--out", tmp_path / "fig.png", *extra)


def test_lv_model_ply_colors_are_the_figures(tmp_path):
    done = _phantom_lv(tmp_path, "--export-mesh", tmp_path / "lv.ply")
    assert done.returncode == 0, done.stderr[-3000:]
    mesh = trimesh.load(str(tmp_path / "lv.ply"), process=False)
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0
    colors = mesh.visual.vertex_colors[:, :3].astype(int)
    report = json.loads((tmp_path / "report.json").read_text())
    legend = report["legend"]
    # every vertex color lies on the figure's color map (its legend's colors at the ticks
    # among them): the model shows the same mapping as the figure
    lo, hi = legend["ticks"][0], legend["ticks"][-1]
    ramp = srgb8(colormap.colors(np.linspace(lo, hi, 512), lo, hi, colormap.DEFAULT_RANGE)).astype(int)
    nearest = np.abs(colors[:, None, :] - ramp[None]).max(axis=2).min(axis=1)
    assert nearest.max() <= 2
    drawn = np.asarray(legend["colors"], int)
    at_ticks = srgb8(colormap.colors(np.asarray(legend["ticks"]), lo, hi, colormap.DEFAULT_RANGE)).astype(int)
    assert np.abs(drawn - at_ticks).max() <= 2
    assert len(np.unique(colors, axis=0)) > 20             # values point by point, not one color
    legend_png = np.asarray(Image.open(tmp_path / "lv_legend.png").convert("RGB"))
    assert legend_png.shape[1] >= 800


def _glb_json(path):
    data = open(path, "rb").read()
    length = struct.unpack("<I", data[12:16])[0]
    return json.loads(data[20:20 + length])


@pytest.mark.skipif(not os.path.isdir(VALIDATOR) or shutil.which("node") is None,
                    reason="the Khronos glTF validator is installed by './volumina.sh test' when Node.js (npm) is "
                           "on the machine; this one has none")
def test_glb_files_pass_the_khronos_validator(tmp_path):
    done = _phantom_lv(tmp_path, "--export-mesh", tmp_path / "lv.glb")
    assert done.returncode == 0, done.stderr[-3000:]
    ct, seg, _ = _label_study(tmp_path)
    surf = run_cli("surfaces", "--input", ct, "--labels", seg, "--out", tmp_path / "s.glb", "--max-voxels", "10000000")
    assert surf.returncode == 0, surf.stderr[-3000:]
    for glb in (tmp_path / "lv.glb", tmp_path / "s.glb"):
        check = subprocess.run(["node", os.path.join(JS, "validate_gltf.js"), str(glb)], capture_output=True,
                               text=True, timeout=120)
        report = json.loads(check.stdout)
        assert check.returncode == 0 and report["numErrors"] == 0 and report["numWarnings"] == 0, check.stdout
    doc = _glb_json(tmp_path / "lv.glb")
    prim = doc["meshes"][0]["primitives"][0]
    assert "COLOR_0" in prim["attributes"] and len(prim["targets"]) == 20      # the phantom's 20 phases
    assert doc["animations"][0]["channels"][0]["target"]["path"] == "weights"


def _chromium(html, png, tmp_path):
    args = [CHROMIUM, "--headless=new", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
            f"--user-data-dir={tmp_path / 'chrome'}", "--window-size=640,520", "--virtual-time-budget=8000"]
    subprocess.run(args + [f"--screenshot={png}", f"file://{html}"], capture_output=True, timeout=180)
    dom = subprocess.run(args + ["--dump-dom", f"file://{html}"], capture_output=True, text=True, timeout=180)
    return np.asarray(Image.open(png).convert("RGB")).astype(int), dom.stdout


@pytest.mark.skipif(CHROMIUM is None, reason="headless Chromium shows the pages; this machine has none "
                    "(apt install chromium)")
def test_pages_draw_the_models_in_their_colors(tmp_path):
    ct, seg, _ = _label_study(tmp_path)
    surf = run_cli("surfaces", "--input", ct, "--labels", seg, "--label-names", tmp_path / "seg.json",
                   "--structures", "tumour", "--out", tmp_path / "t.glb",
                   "--html", tmp_path / "t.html", "--max-voxels", "10000000")
    assert surf.returncode == 0, surf.stderr[-3000:]
    lv = _phantom_lv(tmp_path, "--html", tmp_path / "lv.html")
    assert lv.returncode == 0, lv.stderr[-3000:]
    for page, name in ((tmp_path / "t.html", "tumour"), (tmp_path / "lv.html", None)):
        text = page.read_text()
        assert "http://" not in text.split("<script>")[0] and "src=\"http" not in text     # nothing from the network
        shot, dom = _chromium(page, tmp_path / f"{page.stem}.png", tmp_path)
        assert 'data-loaded="yes"' in dom and "data-error" not in dom, dom[-2000:]
        h, w, _ = shot.shape
        middle = shot[int(h * 0.45):int(h * 0.85), int(w * 0.3):int(w * 0.7)].reshape(-1, 3)
        background = np.array([0xf4, 0xf4, 0xf2])
        drawn = middle[np.abs(middle - background).max(axis=1) > 20]
        assert len(drawn) > 0.2 * len(middle)                     # the model fills the middle
        if name:       # lit, a structure's pixels keep its hue: the sRGB channels in the color's order
            want = np.argsort(srgb8(_structure_color(name)))
            assert (np.argsort(np.median(drawn, axis=0)) == want).all()
            assert f">{name}</li>" in text
        else:          # the LV: colors of its map (viridis greens/blues), not grey
            assert np.median(np.ptp(drawn, axis=1)) > 40


def _structure_color(name):
    from volumina.core.labels import default_color
    return default_color({"tumour": 1, "kidney": 2}[name])
