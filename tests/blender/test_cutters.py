"""Cutters from the panel, in every engine: a plane cutter at the study's centre clears the
side opposite its arrow, a sphere cutter clears its inside, two cut at once, moving the
Empty moves the cut, and removing the cutters gives back the picture as it was."""
import numpy as np
import pytest
from helpers.images import blender_pixels

from volumina.services.cutters import cutters
from volumina.services.render import render_study
from volumina.services.study import Study

SIZE = 48


def alpha(bl, tmp_path, engine, name):
    path = str(tmp_path / f"{name}_{engine}.png")
    render_study(bl.context, path, engine, SIZE, 4, "preview")
    return blender_pixels(bl, path)[..., 3] / 255.0          # row 0 at the top


@pytest.mark.parametrize("engine", ["cycles", "volumina-gpu"])
def test_cutters_cut_the_study_in_every_engine(scene, bl, tmp_path, engine):
    assert bl.ops.volumina.load_sample(sample="phantom", phantom_size=40, preset="ct-skin-bone") == {"FINISHED"}
    study = Study(bl.context.view_layer.objects.active)
    s = bl.context.scene.volumina_render
    s.transparent = True
    bl.ops.volumina.frame_study()
    whole = alpha(bl, tmp_path, engine, "whole")
    rows = np.nonzero(whole.max(axis=1) > 0.5)[0]
    top, bottom = slice(rows.min(), (rows.min() + rows.max()) // 2 - 2), slice((rows.min() + rows.max()) // 2 + 3,
                                                                          rows.max() + 1)
    assert whole[top].mean() > 0.2 and whole[bottom].mean() > 0.2

    assert bl.ops.volumina.add_cutter(kind="plane") == {"FINISHED"}       # the arrow points up (+Z): keep the top
    plane = cutters(study)[0]
    cut = alpha(bl, tmp_path, engine, "plane")
    assert cut[top].mean() > 0.8 * whole[top].mean() and cut[bottom].mean() < 0.2 * whole[bottom].mean()

    plane.rotation_euler = (np.pi, 0.0, 0.0)                             # arrow down: keep the bottom
    flipped = alpha(bl, tmp_path, engine, "flipped")
    assert flipped[bottom].mean() > 0.8 * whole[bottom].mean() and flipped[top].mean() < 0.2 * whole[top].mean()
    plane.rotation_euler = (0.0, 0.0, 0.0)

    assert bl.ops.volumina.add_cutter(kind="sphere") == {"FINISHED"}     # and a sphere on the crown
    assert len(cutters(study)) == 2
    plane, ball = cutters(study)
    plane.location.z -= 1.0                                              # the plane far below: only the sphere
    ball.location.z += (whole.shape[0] and 0.5 * ball.empty_display_size * 2)     # its centre on the top
    sphere = alpha(bl, tmp_path, engine, "sphere")
    crown = slice(rows.min(), rows.min() + max(2, (rows.max() - rows.min()) // 8))
    assert sphere[crown].mean() < 0.5 * whole[crown].mean()
    assert np.abs(sphere[bottom] - whole[bottom]).max() < 0.02

    assert bl.ops.volumina.remove_cutters() == {"FINISHED"}
    assert cutters(study) == [] and study.tree is None                      # the 1D preset again
    assert not [o for o in bl.data.objects if "cutter" in o.name]
    back = alpha(bl, tmp_path, engine, "back")
    assert np.abs(back - whole).max() < 0.02


@pytest.mark.parametrize("engine", ["eevee", "volumina-gpu"])
def test_a_box_cutter_clears_its_inside_and_takes_the_shape_of_its_empty(scene, bl, tmp_path, engine):
    assert bl.ops.volumina.load_sample(sample="phantom", phantom_size=40, preset="ct-skin-bone") == {"FINISHED"}
    study = Study(bl.context.view_layer.objects.active)
    bl.context.scene.volumina_render.transparent = True
    bl.ops.volumina.frame_study()
    whole = alpha(bl, tmp_path, engine, "whole")
    assert bl.ops.volumina.add_cutter(kind="box") == {"FINISHED"}
    box = cutters(study)[0]
    assert box.empty_display_type == "CUBE"
    rows = np.nonzero(whole.max(axis=1) > 0.5)[0]
    cols = np.nonzero(whole.max(axis=0) > 0.5)[0]
    mid_r, mid_c = (rows.min() + rows.max()) // 2, (cols.min() + cols.max()) // 2
    # the box turned as the camera (its local z along the view, y up the image), then
    # stretched along the view through the whole study: a hole through the middle
    box.rotation_mode = "QUATERNION"
    box.rotation_quaternion = bl.context.scene.camera.matrix_world.to_quaternion()
    box.scale = (1.0, 1.0, 8.0)
    hole = alpha(bl, tmp_path, engine, "hole")
    centre = (slice(mid_r - 2, mid_r + 3), slice(mid_c - 2, mid_c + 3))
    assert hole[centre].mean() < 0.2 * whole[centre].mean()
    edge = (slice(rows.min(), rows.min() + 3), slice(mid_c - 2, mid_c + 3))   # the crown stays
    side = (slice(mid_r - 2, mid_r + 3), slice(cols.min(), cols.min() + 3))   # and the sides
    for kept in (edge, side):
        assert np.abs(hole[kept] - whole[kept]).max() < 0.05
    box.scale = (0.5, 4.0, 8.0)                # narrower, and taller than the study: a slit
    slit = alpha(bl, tmp_path, engine, "slit")
    assert slit[edge].mean() < 0.2 * whole[edge].mean()               # the crown is cut now
    assert np.abs(slit[side] - whole[side]).max() < 0.05              # the sides stay
