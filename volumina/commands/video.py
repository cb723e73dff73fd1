"""``volumina video``: a folder of PNG frames (frame_0001.png, ..., as --turntable and
--animate write them) as one MP4. It reads and writes files only: no study, no scene."""
from __future__ import annotations

import os

from ..core.errors import VoluminaError
from ..services.render import check_output
from ..services.video import frame_files, frames_to_video
from .common import Outcome, whole

HELP = "PNG frames (frame_0001.png, ... in a folder, as --turntable and --animate write them) as one MP4"


def add_arguments(p):
    p.add_argument("--frames", required=True, metavar="FOLDER", help="the folder of frames")
    p.add_argument("--fps", type=whole(1, 240), default=24, help="frames per second (default 24)")
    p.add_argument("--out", default="video.mp4", help="output .mp4")


def run(args) -> Outcome:
    if not os.path.isdir(args.frames):
        raise VoluminaError(f"'{args.frames}' {'is not a folder' if os.path.exists(args.frames) else 'does not exist'}"
                            "; --frames takes the folder of frame_0001.png, ...")
    frames = frame_files(os.path.abspath(args.frames))
    if not frames:
        raise VoluminaError(f"'{args.frames}' holds no frames (frame_0001.png, ...)")
    path = frames_to_video(frames, check_output(args.out, (".mp4",)), args.fps)
    print(f"volumina: video of {len(frames)} frames at {args.fps} fps -> {path}", flush=True)
    return Outcome([path])
