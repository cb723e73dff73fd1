"""The lens of Fig. 3.16 rendered and measured: an opaque white shell hides a red core;
inside the lens (a sphere around the Empty 'Lens') the shell fades and the core shows;
moving the Empty away restores the shell, with no recompute; deleting it is an error.

Used by tests/blender/test_classification_render.py."""
import json
import os

import numpy as np
from mathutils import Vector

from volumina.core import transfer_tree as tt
from volumina.core.errors import VoluminaError
from volumina.core.transfer import TransferFunction1D
from volumina.core.volume import Volume
from volumina.services.classification import apply_tree
from volumina.services.render import render_study
from volumina.services.study import Study
from volumina.services.study_object import create_study_object


def measure(bpy, engine: str, folder: str, study_scale: float = 0.001) -> dict:
    """Render the lens study with ``engine`` (a core.engines name), the study object scaled
    by the user (after it was built and classified) to ``study_scale`` units per mm."""
    n = 40
    z, y, x = np.mgrid[:n, :n, :n] - (n - 1) / 2
    r = np.sqrt(z * z + y * y + x * x)
    data = np.where(r < 8, 500.0, np.where(r < 18, 100.0, 0.0)).astype(np.float32)
    obj = create_study_object(bpy.context, Volume(data=data, spacing=(1.0, 1.0, 1.0), name="lens study"),
                              "ct-bone")
    shell = tt.component("scalar", TransferFunction1D([(0, 0), (50, 0), (60, 0.6), (150, 0.6), (160, 0), (600, 0)],
                                                      [(0, (1, 1, 1)), (600, (1, 1, 1))]))
    core = tt.component("scalar", TransferFunction1D([(0, 0), (300, 0), (400, 0.9), (600, 0.9)],
                                                     [(0, (1, 0, 0)), (600, (1, 0, 0))]))
    empty = bpy.data.objects.new("Lens", None)
    bpy.context.scene.collection.objects.link(empty)
    apply_tree(bpy.context, Study(obj), tt.lens(shell, core, radius_mm=30.0, context_scale=0.02, empty="Lens"),
               opacity_scale=1.0)
    baked = "distance" in json.loads(obj.get("volumina_fields", "{}"))
    obj.scale = (study_scale,) * 3          # as a user scales the study in the scene
    bpy.context.scene.volumina_render.transparent = True

    def redness(location, tag):
        empty.location = location
        path = os.path.join(folder, f"lens_{engine}_{tag}.png")
        render_study(bpy.context, path, engine, 48, 16, "preview")
        img = bpy.data.images.load(path)
        px = np.array(img.pixels[:], np.float32).reshape(48, 48, 4)
        bpy.data.images.remove(img)
        middle = px[18:30, 18:30]
        return float(middle[..., 0].mean() - middle[..., 1:3].mean()), float(middle[..., 3].mean())

    bpy.context.view_layer.update()
    centre = obj.matrix_world @ Vector(((n - 1) / 2,) * 3)     # the study's centre voxel
    red_in, alpha_in = redness(tuple(centre), "in")
    red_out, alpha_out = redness((centre.x + 1000 * study_scale, centre.y, centre.z), "away")   # a metre of mm away
    bpy.data.objects.remove(empty)
    deleted_error = None
    try:
        render_study(bpy.context, os.path.join(folder, "gone.png"), engine, 48, 4, "preview")
    except VoluminaError as err:
        deleted_error = str(err)
    return {"red_in": red_in, "alpha_in": alpha_in, "red_out": red_out, "alpha_out": alpha_out,
            "baked": baked, "deleted_error": deleted_error}

