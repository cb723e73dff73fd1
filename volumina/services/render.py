"""Rendering a study to an image file in any engine (core/engines.py names them): Cycles and
EEVEE through Blender's renderer with the quality presets, outlines and compositor
post-processing; Volumina's ray casters through services/volumina_engines.py."""
from __future__ import annotations

import os

import bpy

from ..core.engines import BLENDER_ENGINES, ENGINES
from ..core.errors import VoluminaError
from ..core.io.png import write_png
from ..shaders.compositor import post_compositor
from ..shaders.outline_nodes import apply_outline, remove_outline
from ..shaders.render_presets import apply_quality, fit_eevee_range
from .classification import attach_fields, check_live_empties
from .framing import frame_study, set_world_background
from .looks import apply_look, place_lights
from .study import Study
from .volumina_engines import post_spec, render_volumina

MIN_SIZE, MAX_SIZE = 8, 8192


class outlined:
    """Context manager: the study's material draws outlines (shaders/outline_nodes.py) for
    one render when the scene asks for them, and is put back afterwards. The 'normal' and
    'curvature' fields they read are computed (and kept, cached) when missing."""

    def __init__(self, context, study: Study, settings):
        self.context, self.study, self.settings = context, study, settings
        self.mat = None

    def __enter__(self):
        if not self.settings.use_outline:
            return self
        need = [f for f in ("normal", "curvature") if f not in self.study.ranges()]
        if need:
            attach_fields(self.context, self.study, need)
        self.mat = self.study.material
        s = self.settings
        apply_outline(self.mat, self.context.scene.camera, s.outline_thickness, s.outline_mode == "SHARP",
                      tuple(s.outline_color))
        return self

    def __exit__(self, *exc):
        if self.mat is not None:
            remove_outline(self.mat)
        return False


def render_study(context, filepath: str, engine: str = "cycles", size: int = 512,
                 samples: int = 0, quality: str = "preview", frame: bool = True, study: Study | None = None) -> str:
    """Render the active study (or ``study``) with ``engine`` (core.engines.ENGINES) into a
    ``size`` x ``size`` PNG at ``filepath``; ``frame`` aims a Volumina camera at it first
    (always when the scene has no camera). Returns the absolute path written."""
    scene = context.scene
    study = study or Study.require(context)
    if study.tree is not None:
        check_live_empties(study.tree)
    if engine not in ENGINES:
        ENGINES[engine]   # the error that lists the engines
    if not MIN_SIZE <= size <= MAX_SIZE:
        raise VoluminaError(f"image size {size} is out of range ({MIN_SIZE} to {MAX_SIZE} pixels)")
    path = os.path.abspath(filepath)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    if frame or scene.camera is None:
        context.view_layer.update()   # a study created by a script has no world matrix yet
        _, (near, far) = frame_study(scene, study.obj)
        fit_eevee_range(scene, near, far)
    context.view_layer.update()       # the camera's world matrix follows its new placement
    settings = scene.volumina_render
    if engine not in BLENDER_ENGINES:
        place_lights(scene, settings.look)
        context.view_layer.update()   # the lights' world matrices follow their placement
        return write_png(path, render_volumina(context, study, engine, int(size)))
    scene.render.engine = ENGINES.value(engine)
    apply_quality(scene, quality, samples or None)
    apply_look(context, study, settings.look)
    set_world_background(scene, tuple(settings.background), 1.0)
    scene.render.film_transparent = settings.transparent
    scene.volumina_quality = quality
    scene.render.resolution_x = scene.render.resolution_y = int(size)
    scene.render.resolution_percentage = 100
    scene.render.image_settings.file_format = "PNG"
    scene.render.filepath = path
    with post_compositor(scene, post_spec(settings)), outlined(context, study, settings):
        bpy.ops.render.render(write_still=True)
    return path
