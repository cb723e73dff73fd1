"""Rendering a study with Volumina's own ray casters (GPU: GLSL offscreen; reference: NumPy)
from the scene's camera, with the same framing, transfer function and opacity scale the
Cycles/EEVEE material uses; outlines and post-processing from the scene's settings.

The Blender camera becomes a core.camera.Camera in the study's own frame (its grids' world
millimetres: the object's local space), so the image matches a Cycles/EEVEE render of the
same view. Perspective cameras use ``angle`` along the larger image side (sensor fit Auto).
"""
from __future__ import annotations

import json

import bpy
import numpy as np

from ..core import raycast as R
from ..core import transfer_tree as tt
from ..core.camera import Camera
from ..core.distance import distance_to_plane, distance_to_point
from ..core.enhance import post_process
from ..core.errors import VoluminaError
from ..core.io.png import write_png
from ..core.transfer import preset as tf_preset
from .study_read import study_fields, study_grids, study_volume

VOLUMINA_ENGINES = ("VOLUMINA_GPU", "VOLUMINA_REF")


def study_camera(scene, obj) -> Camera:
    """The scene camera as seen from the study's own frame (mm)."""
    cam = scene.camera
    if cam is None or cam.type != "CAMERA":
        raise VoluminaError("the scene has no camera; add one or let Volumina frame the study")
    m = np.array(obj.matrix_world.inverted() @ cam.matrix_world)
    rot = m[:3, :3] / np.linalg.norm(m[:3, :3], axis=0)[None, :]
    c2w = np.eye(4)
    c2w[:3, :3], c2w[:3, 3] = rot, m[:3, 3]
    scale = np.array(obj.matrix_world.to_scale())
    if np.ptp(scale) > 1e-6 * np.max(scale):
        raise VoluminaError("the study object is scaled unevenly; Volumina's renderers need a "
                            "uniform scale (apply or reset it)")
    mm_per_unit = 1.0 / float(scale[0])
    view = np.linalg.inv(c2w)
    if cam.data.type == "ORTHO":
        return Camera(view=view, projection="ortho", scale_mm=cam.data.ortho_scale * mm_per_unit)
    if cam.data.type == "PERSP":
        return Camera(view=view, projection="perspective", fov=cam.data.angle)
    raise VoluminaError(f"Volumina's renderers support perspective and orthographic cameras, "
                        f"not '{cam.data.type}'")


def _study_light(scene, obj):
    """Direction towards the 'Volumina Key Light' sun in the study frame (None: headlight)."""
    sun = bpy.data.objects.get("Volumina Key Light")
    if sun is None or sun.type != "LIGHT" or sun.name not in scene.objects:
        return None
    towards = np.array(obj.matrix_world.inverted().to_3x3() @ (sun.matrix_world.to_3x3().col[2]))
    return tuple(towards / np.linalg.norm(towards))


def _background(scene):
    world = scene.world
    node = world.node_tree.nodes.get("Background") if world and world.node_tree else None
    if node is None:
        return (0.0, 0.0, 0.0)
    c = node.inputs["Color"].default_value
    k = node.inputs["Strength"].default_value
    return (c[0] * k, c[1] * k, c[2] * k)


def _live_distance(tree, volume):
    """Live Empty distances (computed by Cycles/EEVEE in the shader) as a field, once."""
    live = [n["live"] for n in tt._nodes(tree) if n.get("live")]
    if not live:
        return None
    if len({(d["empty"], d.get("kind", "point")) for d in live}) > 1:
        raise VoluminaError("Volumina's renderers follow one live Empty per transfer function")
    d = live[0]
    empty = bpy.data.objects.get(d["empty"])
    if empty is None:
        raise VoluminaError(f"the Empty '{d['empty']}' that drives a distance cut or lens no longer "
                            "exists; add it back or load another transfer function")
    return d, empty


def _dense_vector(grid, shape):
    """A vector grid read by core.vdb.read_grids as a full (z, y, x, 3) array."""
    full = np.zeros((*shape, 3), np.float32)
    z0, y0, x0 = grid["origin_index"]
    a = np.moveaxis(grid["array"], 0, -1)
    full[z0:z0 + a.shape[0], y0:y0 + a.shape[1], x0:x0 + a.shape[2]] = a
    return full


def classification_of(obj, volume, grids):
    """(tf, tree, fields, preclassified) the study's material renders with (one of tf,
    tree, preclassified is set)."""
    mat = obj.data.materials[0] if obj.data.materials else None
    if mat is None or "volumina_tree" not in obj:
        return tf_preset(obj.volumina.preset), None, {}, None
    if "volumina_tunables" not in mat:       # pre-classified: the baked grids themselves
        if "pre_color" not in grids or "pre_sigma" not in grids:
            raise VoluminaError("this pre-classified study lacks its 'pre_color'/'pre_sigma' grids; "
                                "classify it again")
        from .study_read import _dense
        color = _dense_vector(grids["pre_color"], volume.shape)
        sigma = _dense(grids["pre_sigma"], volume.shape)
        return None, None, {}, R.Preclassified.from_extinction(color, sigma)
    from ..shaders.tree_material import tree_with_current_values
    tree = tree_with_current_values(mat, json.loads(obj["volumina_tree"]))
    names = [f for f in tt.fields_used(tree) if f != "distance" or not _live_distance(tree, volume)]
    fields = study_fields(obj, [n for n in names if n in tt.grid_fields(tree)], grids)
    live = _live_distance(tree, volume)
    if live:
        d, empty = live
        m = obj.matrix_world.inverted() @ empty.matrix_world
        point = np.array(m.translation)
        if d.get("kind", "point") == "plane":
            fields["distance"] = distance_to_plane(volume, point, np.array(m.to_3x3().col[2]))
        else:
            fields["distance"] = distance_to_point(volume, point)
    return None, tree, fields, None


def render_volumina(context, obj, engine: str, filepath: str, size: int) -> str:
    """Render ``obj`` from the scene camera with a Volumina engine and write a PNG."""
    scene = context.scene
    settings = scene.volumina_render
    grids = study_grids(obj)
    volume = study_volume(obj, grids)
    tf, tree, fields, pre = classification_of(obj, volume, grids)
    camera = study_camera(scene, obj)
    shading_src = (tf.shading if tf is not None else {}) or {}
    shading = R.Shading(ambient=shading_src.get("ambient", 0.1), diffuse=shading_src.get("diffuse", 0.9),
                        specular=shading_src.get("specular", 0.2), light=_study_light(scene, obj))
    outline = (R.Outline(settings.outline_thickness, settings.outline_mode.lower(),
                         tuple(settings.outline_color)) if settings.use_outline else None)
    model = "shaded" if settings.shaded else "emission-absorption"
    kw = dict(step_voxels=settings.step_voxels, opacity_scale=obj.volumina.opacity_scale,
              background=_background(scene))
    if engine == "VOLUMINA_GPU" and settings.slice_mode != "NONE":
        if tf is None:    # trees and pre-classified studies
            raise VoluminaError("slice stacks draw 1D transfer functions; choose a preset or ray casting")
        from ..shaders.gpu_slices import GPUSliceRenderer
        image = GPUSliceRenderer(volume, tf).render(
            camera, size, size, slices=settings.slice_count, mode=settings.slice_mode.lower(),
            opacity_scale=kw["opacity_scale"], background=kw["background"])
    elif engine == "VOLUMINA_GPU":
        from ..shaders.gpu_raycast import GPURayCaster
        caster = GPURayCaster(volume, tf=tf, tree=tree, fields=fields, model=model, shading=shading,
                              outline=outline, preclassified=pre)
        image = caster.render(camera, size, size, **kw)
    elif engine == "VOLUMINA_REF":
        image = R.render(volume, camera, size, size, tf=tf, tree=tree, fields=fields, model=model,
                         shading=shading, outline=outline, preclassified=pre, **kw).image
    else:
        raise VoluminaError(f"'{engine}' is not a Volumina renderer ({', '.join(VOLUMINA_ENGINES)})")
    image = image.copy()
    image[..., 3] = 1.0          # composited over the world color, like the engines' output
    if settings.post != "NONE":
        image = post_process(image, [post_spec(settings)])
    return write_png(filepath, image)


def post_spec(settings) -> str:
    name = settings.post.lower()
    return f"highpass:m={settings.post_m:g}" if name == "highpass" else name


def set_post(settings, spec: str | None) -> None:
    """Scene settings from a 'highpass:m=0.5' style spec (None: no post-processing)."""
    from ..core.enhance import parse_post
    if not spec:
        settings.post = "NONE"
        return
    name, params = parse_post(spec)
    settings.post = name.upper()
    if "m" in params:
        settings.post_m = params["m"]
