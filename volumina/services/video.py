"""MP4 output: a scene's animation rendered as H.264 video, written whole (beside the
target, then renamed) and cancellable with Ctrl-C; the turntable and the beating cardiac
figure both come through here."""
from __future__ import annotations

import bpy

from ..core.io.atomic import write_atomically
from . import cancel


def write_mp4(scene, path: str) -> str:
    """Render ``scene``'s frame range at its resolution and fps into the MP4 ``path``."""
    r = scene.render
    r.image_settings.media_type = "VIDEO"     # (Blender 5: video formats are a media type)
    r.image_settings.file_format = "FFMPEG"
    r.ffmpeg.format, r.ffmpeg.codec = "MPEG4", "H264"

    def write(tmp):
        r.filepath = tmp
        with bpy.context.temp_override(scene=scene):
            cancel.render(animation=True, scene=scene.name)
    return write_atomically(path, write, ".mp4")
