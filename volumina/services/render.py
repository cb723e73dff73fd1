"""Rendering a study to an image file in any engine (core/engines.py names them): Cycles and
EEVEE through Blender's renderer with the quality presets, outlines and compositor
post-processing; Volumina's ray casters through services/volumina_engines.py."""
from __future__ import annotations

import math
import os
import shutil
import tempfile
from contextlib import ExitStack

import bpy
from mathutils import Matrix, Vector

from ..core.engines import BLENDER_ENGINES, ENGINES
from ..core.errors import VoluminaError, as_user_error
from ..core.io.atomic import check_path_limits, commit, discard, incomplete_write, remove_stale_writes, temporary_beside
from ..core.io.png import png_complete, write_png
from ..shaders.compositor import post_compositor
from ..shaders.gpu_common import TILE_LIMIT
from ..shaders.outline_nodes import apply_outline, remove_outline
from ..shaders.render_presets import apply_quality, fit_eevee_range
from . import cancel
from .blender_data import blender_filepath
from .classification import attach_fields, check_live_empties
from .framing import frame_study, set_world_background, world_bounds
from .looks import apply_look, place_lights
from .study import Study
from .video import MAX_FRAMES, check_frames, frame_name, frames_to_video
from .volumina_engines import post_spec, render_volumina

MIN_SIZE, MAX_SIZE = 8, 8192
TURNTABLE_FPS = 24


RENDER_NAME = "volumina.png"     # Render Study's file name from the panel


def ui_output_path(scene, name: str = RENDER_NAME) -> str:
    """Where the panel's renders write: the Render panel's output (a folder gets ``name``; a
    file is Render Study's, and the figure or turntable goes beside it as
    ``<file>_figure.png``), else next to the .blend file (``<file>_volumina.png``), else the
    home folder while the file is unsaved (never Blender's working directory)."""
    chosen = scene.volumina_render.output_path
    if chosen:
        path = bpy.path.abspath(chosen)
        if chosen.endswith(("/", "\\")) or os.path.isdir(path):
            return os.path.join(path, name)
        if name == RENDER_NAME:
            return path
        stem = os.path.splitext(path)[0]
        return f"{stem}_{name}"
    if bpy.data.filepath:
        stem = os.path.splitext(os.path.basename(bpy.data.filepath))[0]
        return os.path.join(os.path.dirname(bpy.data.filepath), f"{stem}_{name}")
    return os.path.join(os.path.expanduser("~"), name)


def check_size(engine: str, size: int) -> None:
    """An image size the engine renders (refused with the range, never clamped)."""
    if not MIN_SIZE <= size <= MAX_SIZE:
        raise VoluminaError(f"image size {size} is out of range ({MIN_SIZE} to {MAX_SIZE} pixels)")
    if engine == "volumina-gpu" and size > TILE_LIMIT:
        raise VoluminaError(f"image size {size}: the volumina-gpu engine renders at most {TILE_LIMIT} pixels per "
                            "side; render smaller, or with --engine cycles or eevee")


def check_output(path: str, extensions=(".png",), folder_ok: bool = False) -> str:
    """The absolute output path, checked before anything renders: not an existing folder
    (unless ``folder_ok``), ending with one of ``extensions`` (the format is the
    extension: never silently changed), in a folder that exists (a folder of frames may be
    made, in a folder that exists)."""
    path = os.path.abspath(os.path.expanduser(path))
    if path.startswith("//"):          # (POSIX keeps two leading slashes; Blender reads them as "beside the .blend")
        path = os.sep + path.lstrip("/")
    check_path_limits(path)
    if os.path.isdir(path) and not folder_ok:
        raise VoluminaError(f"'{path}' is a folder; give a file name ending with {' or '.join(extensions)}")
    if extensions and not path.lower().endswith(tuple(extensions)) and not folder_ok:
        raise VoluminaError(f"'{os.path.basename(path)}': Volumina writes {' or '.join(extensions)} here; "
                            f"name the output with that extension")
    folder = folder_ok and not path.lower().endswith(tuple(extensions))      # a folder of frames, made here
    parent = path if folder else os.path.dirname(path)
    if not os.path.isdir(os.path.dirname(parent) if folder else parent):
        missing = os.path.dirname(parent) if folder else parent
        raise VoluminaError(f"the folder '{missing}' does not exist: make it first, or write somewhere that exists "
                            "(Volumina does not make folders on its own, so a typing slip cannot scatter files)")
    try:
        os.makedirs(parent, exist_ok=True)
    except OSError as err:
        raise VoluminaError(f"cannot make the folder '{parent}' for the output: {err.strerror}; choose a place "
                            "you may write to") from err
    try:                       # (os.access says yes to root where a file system still refuses)
        with tempfile.TemporaryFile(dir=parent):
            pass
    except OSError as err:
        raise VoluminaError(f"cannot write into '{parent}': {err.strerror}; choose a place you may write "
                            "to") from err
    remove_stale_writes(parent)
    return path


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


# What a render sets on the scene for its own image and puts back afterwards when it renders
# the user's scene as it is (render_study's stage=False: the UI's road)
_KEPT_RENDER_SETTINGS = (("render", ("engine", "resolution_x", "resolution_y", "resolution_percentage", "filepath",
                                     "film_transparent")),
                         ("render.image_settings", ("file_format", "color_depth")),
                         ("cycles", ("samples",)), ("eevee", ("taa_render_samples",)))


class kept_render_settings:
    """Context manager: the scene's output settings a render changes, put back after it."""

    def __init__(self, scene):
        self.scene, self.saved = scene, []

    def _owner(self, path):
        owner = self.scene
        for part in path.split("."):
            owner = getattr(owner, part)
        return owner

    def __enter__(self):
        for path, names in _KEPT_RENDER_SETTINGS:
            owner = self._owner(path)
            self.saved += [(owner, n, getattr(owner, n)) for n in names if hasattr(owner, n)]
        return self

    def __exit__(self, *exc):
        for owner, name, value in self.saved:
            setattr(owner, name, value)
        return False


def render_study(context, filepath: str, engine: str = "cycles", size: int = 512,
                 samples: int = 0, quality: str = "preview", frame: bool = True, study: Study | None = None,
                 stage: bool = True) -> str:
    """Render the active study (or ``study``) with ``engine`` (core.engines.ENGINES) into a
    ``size`` x ``size`` PNG at ``filepath``; returns the absolute path written.

    ``stage`` (the command line, figures and turntables, which build their scene): aim the
    Volumina camera at the study first (``frame``), light it by the scene's look, set the
    world's background and transparency. Without it (the UI's road) the scene renders as the
    user made it, with its own camera (framed only when the scene has none), lights and
    world, and the output settings the render needs are put back afterwards."""
    scene = context.scene
    study = study or Study.require(context)
    if study.tree is not None:
        check_live_empties(study.tree)
    if engine not in ENGINES:
        ENGINES[engine]   # the error that lists the engines
    check_size(engine, size)
    path = check_output(filepath)
    if (stage and frame) or scene.camera is None:
        context.view_layer.update()   # a study created by a script has no world matrix yet
        _, (near, far) = frame_study(scene, study.obj)
        fit_eevee_range(scene, near, far)
    context.view_layer.update()       # the camera's world matrix follows its new placement
    settings = scene.volumina_render
    if engine not in BLENDER_ENGINES:
        if stage:
            place_lights(scene, settings.look)
            context.view_layer.update()   # the lights' world matrices follow their placement
        return write_png(path, render_volumina(context, study, engine, int(size)))
    job = BlenderRender(context, study, path, engine, size, samples, quality, stage)
    job.begin()
    try:
        cancel.render(write_still=True)
    except BaseException:
        job.end(False)
        raise
    return job.end(True)


def blender_render(context, study: Study, filepath: str, engine: str, size: int, samples: int = 0,
                   quality: str = "preview") -> BlenderRender:
    """The UI's Cycles/EEVEE render of ``study`` as the scene shows it (render_study's
    checks and camera rule, stage=False), ready to begin."""
    if study.tree is not None:
        check_live_empties(study.tree)
    check_size(engine, size)
    path = check_output(filepath)
    if context.scene.camera is None:
        context.view_layer.update()
        _, (near, far) = frame_study(context.scene, study.obj)
        fit_eevee_range(context.scene, near, far)
    context.view_layer.update()
    return BlenderRender(context, study, path, engine, size, samples, quality, stage=False)


class BlenderRender:
    """One Cycles or EEVEE render of a study into a PNG, in two halves around the render
    itself, so that the UI can run it as Blender's own render job (render window, progress,
    Esc) and finish when the job ends: ``begin`` sets the scene up (for ``stage=False`` the
    settings it changes are kept to put back) and points the output at a temporary file
    beside ``path``; ``end(True)`` moves the written image into place (Blender truncates its
    target while writing), ``end(False)`` drops it; either way the scene is put back."""

    def __init__(self, context, study: Study, path: str, engine: str, size: int, samples: int, quality: str,
                 stage: bool):
        self.context, self.study, self.path, self.engine = context, study, path, engine
        self.size, self.samples, self.quality, self.stage = int(size), samples, quality, stage
        self.scene = context.scene
        self.stack, self.tmp = ExitStack(), None

    def begin(self) -> str:
        scene, settings = self.scene, self.scene.volumina_render
        if not self.stage:
            self.stack.enter_context(kept_render_settings(scene))
        try:
            scene.render.engine = ENGINES.value(self.engine)
            apply_quality(scene, self.quality, self.samples or None)
            if self.stage:
                apply_look(self.context, self.study, settings.look)
                set_world_background(scene, tuple(settings.background), 1.0)
                scene.render.film_transparent = settings.transparent
            scene.volumina_quality = self.quality
            scene.render.resolution_x = scene.render.resolution_y = self.size
            scene.render.resolution_percentage = 100
            scene.render.image_settings.file_format = "PNG"
            scene.render.image_settings.color_depth = "8"     # (an earlier EXR or 16-bit setting would stay)
            self.tmp = temporary_beside(self.path, ".png")
            scene.render.filepath = blender_filepath(self.tmp)
            self.stack.enter_context(post_compositor(scene, post_spec(settings)))
            self.stack.enter_context(outlined(self.context, self.study, settings))
        except BaseException:
            self.end(False)
            raise
        return self.tmp

    def end(self, written: bool) -> str | None:
        try:
            self.stack.close()
        except BaseException:
            written = False
            raise
        finally:
            kept = self.tmp is not None and written and os.path.getsize(self.tmp) > 0
            whole = kept and png_complete(self.tmp)      # (Blender's save says nothing of a full disk)
            if whole:
                commit(self.tmp, self.path)
            elif self.tmp is not None:
                discard(self.tmp)
        if kept and not whole:
            raise VoluminaError(incomplete_write(self.path))
        if kept and self.stage:
            self.scene.render.filepath = self.path
        return self.path if kept else None


def render_turntable(context, out: str, frames: int, engine: str = "cycles", size: int = 512, samples: int = 0,
                     quality: str = "preview", study: Study | None = None, fps: int = TURNTABLE_FPS,
                     only=None, stage: bool = True) -> str:
    """``frames`` images orbiting the study once about its superior axis (the framing
    camera turned about the study's centre), in any engine: a folder of PNG frames at
    ``out``, or an MP4 when ``out`` ends with .mp4 (assembled by Blender's sequencer and
    FFmpeg, written whole). ``only`` (frame numbers from 1) renders just those frames into
    the folder ``out``: the same images the whole turntable has there, so frames rendered
    apart (the batch runner's) make the same video. ``stage`` as in render_study (False:
    the scene's lights and world as the user made them). The scene's own camera is put back
    afterwards."""
    if not 2 <= int(frames) <= MAX_FRAMES:
        raise VoluminaError(f"a turntable takes 2 to {MAX_FRAMES} frames, not {frames}")
    wanted = check_frames(only, int(frames))
    study = study or Study.require(context)
    scene = context.scene
    own_camera = scene.camera
    context.view_layer.update()
    cam, (near, far) = frame_study(scene, study.obj)
    lo, hi = world_bounds(study.obj)
    centre = (lo + hi) / 2
    axis = (study.obj.matrix_world.to_3x3() @ Vector((0.0, 0.0, 1.0))).normalized()   # superior (LPS +z)
    start = cam.matrix_world.copy()
    video = out.lower().endswith(".mp4")
    if video and only:
        raise VoluminaError("rendering only some frames writes them into a folder: give a folder, not an .mp4")
    path = check_output(out, (".mp4",), folder_ok=not video)
    folder = tempfile.mkdtemp(prefix="volumina-turntable-", dir=os.path.dirname(path)) if video else path
    os.makedirs(folder, exist_ok=True)
    try:
        names = []
        for k in wanted:
            turn = Matrix.Rotation(2 * math.pi * (k - 1) / int(frames), 4, axis)
            cam.matrix_world = Matrix.Translation(centre) @ turn @ Matrix.Translation(-centre) @ start
            fit_eevee_range(scene, near, far)
            names.append(render_study(context, os.path.join(folder, frame_name(k)), engine, size,
                                      samples, quality, frame=False, study=study, stage=stage))
        cam.matrix_world = start
        if not video:
            return path
        return frames_to_video(names, path, fps)
    finally:
        scene.camera = own_camera or cam
        if video:
            shutil.rmtree(folder, ignore_errors=True)


class RenderJob:
    """A BlenderRender run as Blender's own render job from the UI: the render window with
    its progress, Esc to stop, the UI responsive meanwhile. Blender calls the render
    handlers from its render thread, so they only note how the job ended; a main-thread
    timer then saves the Render Result through the temporary file into place and puts the
    scene back (``finish``)."""

    def __init__(self, render: BlenderRender):
        self.render, self.state, self.path, self.error = render, "running", None, None

    def start(self) -> None:
        self.render.begin()
        handlers = bpy.app.handlers
        handlers.render_complete.append(self._complete)
        handlers.render_cancel.append(self._cancelled)
        try:
            started = bpy.ops.render.render("INVOKE_DEFAULT")
        except BaseException:
            self._cancelled()
            self.finish()
            raise
        if not started & {"RUNNING_MODAL", "FINISHED"}:
            self._cancelled()
        bpy.app.timers.register(self._poll, first_interval=0.2)

    def _complete(self, *args) -> None:
        self.state = "complete"

    def _cancelled(self, *args) -> None:
        self.state = "cancelled"

    def _poll(self):
        if self.state == "running":
            return 0.2
        try:
            self.finish()
        except (VoluminaError, OSError, RuntimeError) as err:   # a timer has no operator to report through
            self.error = str(as_user_error(err) or err)
            print(f"Volumina: error: {self.error}", flush=True)
            _tell_user(self.error)
        return None

    def finish(self) -> str | None:
        """On the main thread once the job ended: the image into place (or dropped), the
        scene as it was. Returns the path written, or None."""
        handlers = bpy.app.handlers
        for lst, fn in ((handlers.render_complete, self._complete), (handlers.render_cancel, self._cancelled)):
            if fn in lst:
                lst.remove(fn)
        saved, failed = False, None
        if self.state == "complete":
            result = bpy.data.images.get("Render Result")
            if result is not None:
                try:
                    result.save_render(self.render.tmp, scene=self.render.scene)
                    saved = True
                except RuntimeError as err:          # (Blender's own write failed: the scene is still put back)
                    failed = VoluminaError(f"could not write '{self.render.path}': {' '.join(str(err).split())}; "
                                           "the old file is kept")
        self.path = self.render.end(saved)
        if failed is not None:
            raise failed
        print(f"Volumina: {'rendered ' + self.path if self.path else 'render stopped; nothing written'}",
              flush=True)
        return self.path


def _tell_user(text: str) -> None:
    """An error popup where no operator can report (a render job's end, in a timer)."""
    wm = bpy.context.window_manager
    if wm is None or not wm.windows:
        return

    def draw(menu, _context):
        menu.layout.label(text=text)
    wm.popup_menu(draw, title="Volumina could not write the image", icon="ERROR")
