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
