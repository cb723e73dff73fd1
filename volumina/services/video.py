"""Animations as files: PNG frames named ``frame_0001.png``... in a folder, an H.264 MP4
written whole (beside the target, then renamed) and cancellable with Ctrl-C, or a looping
GIF or APNG (Pillow; an APNG keeps every color exactly, a GIF has 256 of them). The turntable,
the beating cardiac figure and the batch runner's assembly of frames rendered on several
workers all come through here, so a video made in one process and one assembled from
frames are made the same way."""
from __future__ import annotations

import glob
import math
import os

import bpy

from ..core.errors import VoluminaError
from ..core.io.atomic import write_atomically
from ..core.io.mp4 import mp4_complete
from ..core.io.png import check_frames as check_frame_files
from ..core.lazy import lazy_module
from . import cancel
from .blender_data import blender_filepath

Image = lazy_module("PIL.Image")

MAX_FRAMES = 3600
ANIMATION_KINDS = {".mp4": "an H.264 video", ".gif": "a looping GIF", ".apng": "a looping animated PNG",
                   ".png": "a looping animated PNG"}
MIN_SECONDS = 2.0            # an animation's default length: whole cycles lasting at least this long
MAX_FRAME_SIDE = 8192        # pixels a side of a video frame (the render size's own limit)


def frame_name(index: int) -> str:
    """The file name of frame ``index`` (from 1) in a frame folder."""
    return f"frame_{int(index):04d}.png"


def check_frames(only, total: int) -> list[int]:
    """The frames to render (from 1): all ``total`` of them, or ``only`` when it is given,
    refused when it names a frame the animation does not have."""
    if not only:
        return list(range(1, total + 1))
    beyond = [k for k in only if not 1 <= k <= total]
    if beyond:
        raise VoluminaError(f"frame {beyond[0]} does not exist: the animation has frames 1 to {total}")
    return sorted(set(only))


def frame_files(folder: str) -> list[str]:
    """A frame folder's frames in order."""
    return sorted(glob.glob(os.path.join(glob.escape(folder), "frame_[0-9]*.png")))


def write_mp4(scene, path: str) -> str:
    """Render ``scene``'s frame range at its resolution and fps into the MP4 ``path``; it
    replaces an older file only when it is whole (core/io/mp4.py: FFmpeg says success over
    a full disk)."""
    r = scene.render
    r.image_settings.media_type = "VIDEO"     # (Blender 5: video formats are a media type)
    r.image_settings.file_format = "FFMPEG"
    r.ffmpeg.format, r.ffmpeg.codec = "MPEG4", "H264"

    def write(tmp):
        r.filepath = blender_filepath(tmp)
        with bpy.context.temp_override(scene=scene):
            cancel.render(animation=True, scene=scene.name)
    frames = len(range(scene.frame_start, scene.frame_end + 1, max(1, scene.frame_step)))
    return write_atomically(path, write, ".mp4", complete=lambda tmp: mp4_complete(tmp, frames))


def animation_kind(path: str) -> str:
    """'folder' for a path without an extension, else its extension when Volumina writes
    animations of that kind (ANIMATION_KINDS); an error names the kinds."""
    ext = os.path.splitext(path)[1].lower()
    if not ext or os.path.isdir(path):
        return "folder"
    if ext not in ANIMATION_KINDS:
        raise VoluminaError(f"'{os.path.basename(path)}': an animation is written as .mp4 (video), .gif, .apng "
                            "(animated PNG) or a folder of PNG frames (a name without an extension)")
    return ext


def cycles_for(frames: int, fps: int, cycles: int | None) -> int:
    """``cycles`` when given, else the fewest whole cycles lasting MIN_SECONDS."""
    if cycles is not None:
        if not 1 <= int(cycles) <= 100:
            raise VoluminaError(f"--cycles {cycles}: choose 1 to 100")
        return int(cycles)
    return max(1, math.ceil(MIN_SECONDS * fps / max(frames, 1) - 1e-9))


def frames_to_animation(frames, path: str, fps: int, cycles: int = 1) -> str:
    """The PNG ``frames`` of one cycle as the animation ``path`` (by its extension: an MP4
    of ``cycles`` cycles, or a GIF or APNG looping forever)."""
    kind = animation_kind(path)
    if kind == ".mp4":
        return frames_to_video(list(frames) * int(cycles), path, fps)
    return _image_animation(list(frames), path, fps, kind)


def _image_animation(frames, path: str, fps: int, kind: str) -> str:
    """A looping GIF (one palette for all frames, no dithering: flat colors stay flat) or
    APNG of ``frames`` (Pillow)."""
    if not frames:
        raise VoluminaError("no frames to put in an animation")
    check_frame_files(frames, MAX_FRAME_SIDE)
    images = [Image.open(f).convert("RGB") for f in frames]
    duration = int(round(1000.0 / int(fps)))
    if kind == ".gif":
        palette = images[0].quantize(256, method=Image.Quantize.MEDIANCUT)
        images = [im.quantize(palette=palette, dither=Image.Dither.NONE) for im in images]
        fmt = "GIF"
    else:
        fmt = "PNG"
    return write_atomically(path, lambda tmp: images[0].save(tmp, format=fmt, save_all=True, append_images=images[1:],
                                                            duration=duration, loop=0), kind)


def frames_to_video(frames, path: str, fps: int) -> str:
    """The PNG ``frames`` (one size) as an H.264 MP4 at ``path``, through Blender's
    sequencer in a scene of its own (removed after)."""
    frames = list(frames)
    if not frames:
        raise VoluminaError("no frames to put in a video")
    if len(frames) > MAX_FRAMES:
        raise VoluminaError(f"{len(frames)} frames: a video takes up to {MAX_FRAMES}")
    if not 1 <= int(fps) <= 240:
        raise VoluminaError(f"{fps} frames per second: choose 1 to 240")
    folder = os.path.dirname(os.path.abspath(frames[0]))
    if any(os.path.dirname(os.path.abspath(f)) != folder for f in frames):
        raise VoluminaError("a video's frames must lie in one folder")
    width, height = check_frame_files(frames, MAX_FRAME_SIDE)
    scene = bpy.data.scenes.new("Volumina video")
    try:
        strips = scene.sequence_editor_create().strips
        scene.tool_settings.sequencer_tool_settings.fit_method = "ORIGINAL"   # pixel for pixel (new strips take it)
        strip = strips.new_image("frames", frames[0], 1, 1)
        strip.transform.filter = "NEAREST"   # an odd size gets a border to the even one, not a resampling
        for f in frames[1:]:
            strip.elements.append(os.path.basename(f))
        scene.frame_start, scene.frame_end = 1, len(frames)
        # the frames' own colors: a new scene views through AgX, which made the paper 196 of 255
        scene.view_settings.view_transform, scene.view_settings.look = "Standard", "None"
        scene.sequencer_colorspace_settings.name = "sRGB"
        r = scene.render
        r.resolution_x, r.resolution_y = width + width % 2, height + height % 2    # (H.264 4:2:0: even sizes)
        r.resolution_percentage, r.fps = 100, int(fps)
        return write_mp4(scene, path)
    finally:
        bpy.data.scenes.remove(scene)
