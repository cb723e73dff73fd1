"""Writing images from Volumina's own renderers as 8-bit RGBA PNG files.

None of the project's dependencies writes PNG without Blender (trimesh would pull in
Pillow), and the format needs only zlib and CRCs from the standard library, so this is
written here; it only writes. Linear radiance is encoded with the sRGB transfer function
(colour-science), as Blender's 'Standard' view transform does for Cycles/EEVEE output.
"""
from __future__ import annotations

import struct
import zlib

import numpy as np
from PIL import Image

from ..colour_science import colour
from ..errors import ParameterError
from .atomic import write_atomically

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
PNG_END = struct.pack(">I", 0) + b"IEND" + struct.pack(">I", zlib.crc32(b"IEND") & 0xFFFFFFFF)


def srgb_to_linear(rgb) -> np.ndarray:
    """Display sRGB (0-1) -> linear RGB (colour-science's sRGB decoding)."""
    return colour.cctf_decoding(np.clip(np.asarray(rgb, float), 0.0, 1.0), function="sRGB")


def to_srgb8(image: np.ndarray, linear: bool = True) -> np.ndarray:
    """(h, w, 3|4) float in [0, 1] -> uint8, RGB sRGB-encoded when ``linear``, alpha kept."""
    img = np.clip(np.nan_to_num(np.asarray(image, np.float64)), 0.0, 1.0)
    if img.ndim != 3 or img.shape[2] not in (3, 4):
        raise ParameterError(f"an image must be (height, width, 3 or 4), got {img.shape}")
    if linear:
        img = img.copy()
        img[..., :3] = colour.cctf_encoding(img[..., :3], function="sRGB")
    return np.rint(img * 255).astype(np.uint8)


def write_png(path: str, image: np.ndarray, linear: bool = True) -> str:
    """Write ``image`` (h, w, 3|4; float in [0, 1], row 0 at the top) atomically."""
    px = to_srgb8(image, linear) if image.dtype != np.uint8 else image
    h, w, c = px.shape
    raw = b"".join(b"\x00" + px[row].tobytes() for row in range(h))

    def chunk(tag, data):
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    color_type = 6 if c == 4 else 2
    data = (PNG_SIGNATURE + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, color_type, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b""))
    def write(tmp):
        with open(tmp, "wb") as f:
            f.write(data)
    return write_atomically(path, write, ".png.tmp")


def png_complete(path: str) -> bool:
    """Whether the file at ``path`` is a PNG written to its end: its signature first and its
    IEND chunk last. A write cut short by a full disk or a quota (Blender's own image save
    reports success then) fails this, so the image is not put in place of the old one."""
    try:
        with open(path, "rb") as f:
            head = f.read(8)
            f.seek(0, 2)
            if f.tell() < 8 + 25 + len(PNG_END):          # signature, IHDR, IEND at the least
                return False
            f.seek(-len(PNG_END), 2)
            return head == PNG_SIGNATURE and f.read() == PNG_END
    except OSError:
        return False


def read_png(path: str) -> np.ndarray:
    """Read back a PNG written by :func:`write_png` (8-bit RGB/RGBA, no interlace), uint8."""
    with open(path, "rb") as f:
        data = f.read()
    if data[:8] != PNG_SIGNATURE:
        raise ParameterError(f"{path} is not a PNG file")
    pos, idat, w = 8, b"", None
    while pos < len(data):
        n, = struct.unpack(">I", data[pos:pos + 4])
        tag, body = data[pos + 4:pos + 8], data[pos + 8:pos + 8 + n]
        if tag == b"IHDR":
            w, h, depth, ctype = struct.unpack(">IIBB", body[:10])
            if depth != 8 or ctype not in (2, 6):
                raise ParameterError(f"{path}: only 8-bit RGB/RGBA PNG is read here")
            c = 4 if ctype == 6 else 3
        elif tag == b"IDAT":
            idat += body
        pos += 12 + n
    rows = np.frombuffer(zlib.decompress(idat), np.uint8).reshape(h, 1 + w * c)
    if np.any(rows[:, 0]):
        raise ParameterError(f"{path}: filtered PNG rows are not read here")
    return rows[:, 1:].reshape(h, w, c)


def png_size(path: str) -> tuple[int, int]:
    """(width, height) from a PNG's header (IHDR), read before any pixel is."""
    try:
        with open(path, "rb") as f:
            head = f.read(24)
    except OSError as err:
        raise ParameterError(f"cannot read the frame '{path}': {err.strerror}") from err
    if len(head) < 24 or head[:8] != PNG_SIGNATURE or head[12:16] != b"IHDR":
        raise ParameterError(f"'{path}' is not a PNG frame")
    return struct.unpack(">II", head[16:24])


def check_frames(frames, max_side: int) -> tuple[int, int]:
    """(width, height) of video frames, each checked from its header before it is decoded
    (every side 1 to ``max_side``, all one size), then decoded once (Pillow) so a damaged
    frame is one line naming it, not a crash in the video writer."""
    width, height = png_size(frames[0])
    for f in frames:
        w, h = png_size(f)
        if not (1 <= w <= max_side and 1 <= h <= max_side):
            raise ParameterError(f"'{f}' declares {w} x {h} pixels; a video frame is 1 to {max_side} pixels a side")
        if (w, h) != (width, height):
            raise ParameterError(f"'{f}' is {w}x{h}, the first frame {width}x{height}: a video's frames must be "
                                 "one size")
    for f in frames:
        try:
            with Image.open(f) as image:
                image.load()
        except Exception as err:            # Pillow raises many types for damaged image data
            raise ParameterError(f"the frame '{f}' cannot be decoded: its image data is damaged or truncated "
                                 f"({' '.join(str(err).split())[:160]})") from err
    return width, height
