"""Rendering a study with Volumina's own ray casters (GPU: GLSL offscreen; reference: NumPy)
from the scene's camera, with the same framing, transfer function and opacity scale the
Cycles/EEVEE material uses; outlines and post-processing from the scene's settings.

The Blender camera becomes a core.camera.Camera in the study's own frame (its grids' world
millimetres: the object's local space), so the image matches a Cycles/EEVEE render of the
same view. Perspective cameras use ``angle`` along the larger image side (sensor fit Auto).
"""
from __future__ import annotations

from dataclasses import dataclass

import bpy
import numpy as np

from ..core import raycast
from ..core.camera import Camera
from ..core.cast_settings import Outline, Shading
from ..core.enhance import parse_post, post_process
from ..core.errors import VoluminaError
from ..core.transfer import TransferFunction1D
from ..shaders.gpu_raycast import GPURayCaster
from ..shaders.gpu_slices import GPUSliceRenderer
from .classification import Classification, for_renderers
from .framing import LIGHT_NAME
from .looks import surface_threshold
from .study import Study


def study_camera(scene, study: Study) -> Camera:
    """The scene camera as seen from the study's own frame (mm)."""
    cam = scene.camera
    if cam is None or cam.type != "CAMERA":
        raise VoluminaError("the scene has no camera; add one or let Volumina frame the study")
    m = np.array(study.obj.matrix_world.inverted() @ cam.matrix_world)
    rot = m[:3, :3] / np.linalg.norm(m[:3, :3], axis=0)[None, :]
    c2w = np.eye(4)
    c2w[:3, :3], c2w[:3, 3] = rot, m[:3, 3]
    mm_per_unit = 1.0 / study.units_per_mm
    view = np.linalg.inv(c2w)
    if cam.data.type == "ORTHO":
        return Camera(view=view, projection="ortho", scale_mm=cam.data.ortho_scale * mm_per_unit)
    if cam.data.type == "PERSP":
        return Camera(view=view, projection="perspective", fov=cam.data.angle)
    raise VoluminaError(f"Volumina's renderers support perspective and orthographic cameras, "
                        f"not '{cam.data.type}'")


def study_light(scene, study: Study):
    """Direction towards the 'Volumina Key Light' sun in the study frame (None: headlight)."""
    sun = bpy.data.objects.get(LIGHT_NAME)
    if sun is None or sun.type != "LIGHT" or sun.name not in scene.objects:
        return None
    towards = np.array(study.obj.matrix_world.inverted().to_3x3() @ (sun.matrix_world.to_3x3().col[2]))
    return tuple(towards / np.linalg.norm(towards))


def post_spec(settings) -> str | None:
    """The scene's post-processing as a core.enhance spec ('highpass:m=0.5'), or None."""
    if settings.post == "NONE":
        return None
    name = settings.post.lower()
    return f"highpass:m={settings.post_m:g}" if name == "highpass" else name


def set_post(settings, spec: str | None) -> None:
    """Scene settings from a 'highpass:m=0.5' style spec (None: no post-processing)."""
    if not spec:
        settings.post = "NONE"
        return
    name, params = parse_post(spec)
    settings.post = name.upper()
    if "m" in params:
        settings.post_m = params["m"]


@dataclass
class CasterSetup:
    """Everything a Volumina ray caster needs for one study and scene."""
    volume: object
    classification: Classification
    camera: Camera
    shading: Shading
    outline: Outline | None
    model: str
    step_voxels: float
    opacity_scale: float
    background: tuple
    transparent: bool = False


def caster_setup(scene, study: Study, outline_always: bool = False) -> CasterSetup:
    """The study, its classification, camera, light, outlines and steps as the scene has
    them (``outline_always``: outlines even when the scene has none, for assessing them)."""
    settings = scene.volumina_render
    frame = study.frame_at(scene)          # a time series: the frame the scene shows
    volume = study.volume(frame)
    cls = for_renderers(study, volume, frame)
    shading_src = (cls.tf.shading if cls.tf is not None else {}) or {}
    shading = Shading(ambient=shading_src.get("ambient", 0.1), diffuse=shading_src.get("diffuse", 0.9),
                        specular=shading_src.get("specular", 0.2), light=study_light(scene, study))
    outline = (Outline(settings.outline_thickness, settings.outline_mode.lower(), tuple(settings.outline_color))
               if settings.use_outline or outline_always else None)
    if settings.look == "surface" and cls.tf is not None:
        cls = Classification(tf=surface_function(cls.tf))
    return CasterSetup(volume=volume, classification=cls, camera=study_camera(scene, study), shading=shading,
                       outline=outline, model="emission-absorption" if settings.look == "unshaded" else "shaded",
                       step_voxels=settings.step_voxels, opacity_scale=study.settings.opacity_scale,
                       background=tuple(settings.background), transparent=settings.transparent)


def surface_function(tf: TransferFunction1D) -> TransferFunction1D:
    """The surface look in a ray caster: opaque from the look's threshold on, in the
    surface's color (a shaded iso-surface, as near as sampling gets)."""
    threshold, color = surface_threshold(tf)
    xs = [x for x, _ in tf.opacity_points]
    lo, hi = min(xs), max(xs)
    eps = 1e-3 * (hi - lo)
    pts = sorted({(lo, 0.0), (threshold - eps, 0.0), (threshold + eps, 1.0), (hi, 1.0)})
    return TransferFunction1D(pts, [(lo, color), (hi, color)], name=f"{tf.name} surface")


def gpu_caster(setup: CasterSetup) -> GPURayCaster:
    c = setup.classification
    return GPURayCaster(setup.volume, tf=c.tf, tree=c.tree, fields=c.fields, model=setup.model,
                        shading=setup.shading, outline=setup.outline, preclassified=c.preclassified)


def render_volumina(context, study: Study, engine: str, size: int) -> np.ndarray:
    """Render ``study`` from the scene camera with 'volumina-gpu' or 'volumina-ref' into a
    (size, size, 4) linear image (alpha 1: composited over the world color)."""
    scene = context.scene
    settings = scene.volumina_render
    setup = caster_setup(scene, study)
    c = setup.classification
    kw = dict(step_voxels=setup.step_voxels, opacity_scale=setup.opacity_scale, background=setup.background)
    if engine == "volumina-gpu" and settings.slice_mode != "NONE":
        if c.tf is None:    # trees and pre-classified studies
            raise VoluminaError("slice stacks draw 1D transfer functions; choose a preset or ray casting")
        image = GPUSliceRenderer(setup.volume, c.tf).render(
            setup.camera, size, size, slices=settings.slice_count, mode=settings.slice_mode.lower(),
            opacity_scale=setup.opacity_scale, background=setup.background)
    elif engine == "volumina-gpu":
        image = gpu_caster(setup).render(setup.camera, size, size, **kw)
    elif engine == "volumina-ref":
        image = raycast.render(setup.volume, setup.camera, size, size, tf=c.tf, tree=c.tree, fields=c.fields,
                         model=setup.model, shading=setup.shading, outline=setup.outline,
                         preclassified=c.preclassified, **kw).image
    else:
        raise VoluminaError(f"'{engine}' is not one of Volumina's renderers (volumina-gpu, volumina-ref)")
    image = image.copy()
    if not setup.transparent:
        image[..., 3] = 1.0      # composited over the world color, like the engines' output
    else:                        # the study alone (straight alpha = 1 - T), no background
        a = image[..., 3:4]
        image[..., :3] = (image[..., :3] - (1.0 - a) * np.asarray(setup.background, np.float32)) / np.maximum(a, 1e-6)
    spec = post_spec(settings)
    if spec:
        image = post_process(image, [spec])
    return image
