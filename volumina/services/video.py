"""Animations as files: PNG frames named ``frame_0001.png``... in a folder, or an H.264 MP4
written whole (beside the target, then renamed) and cancellable with Ctrl-C. The turntable,
the beating cardiac figure and the batch runner's assembly of frames rendered on several
workers all come through here, so a video made in one process and one assembled from
frames are made the same way."""
from __future__ import annotations

import glob
import os

import bpy

from ..core.errors import VoluminaError
from ..core.io.atomic import write_atomically
from ..core.io.mp4 import mp4_complete
from ..core.io.png import check_frames as check_frame_files
from . import cancel
from .blender_data import blender_filepath

MAX_FRAMES = 3600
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
        r = scene.render
        r.resolution_x, r.resolution_y = width + width % 2, height + height % 2    # (H.264 4:2:0: even sizes)
        r.resolution_percentage, r.fps = 100, int(fps)
        return write_mp4(scene, path)
    finally:
        bpy.data.scenes.remove(scene)
