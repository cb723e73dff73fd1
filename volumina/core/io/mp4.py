"""Whether an MP4 file is whole, read from its box structure (ISO/IEC 14496-12): its
top-level boxes tile the file exactly, it has its movie box ('moov'), and its video track's
sample table holds every frame, each sample's chunk inside the file. FFmpeg reports success
over a full disk ("Error writing delayed frame: Success"), so a video is checked here before it
replaces an older one (core/io/atomic.py write_atomically's ``complete``)."""
from __future__ import annotations

import os
import struct

MAX_MOOV = 64 << 20          # a movie box this large is not one Volumina wrote


def _boxes(data: bytes, start: int, end: int):
    """(type, payload start, box end) of the boxes in ``data[start:end]``; None at a box that
    runs past ``end`` or has an impossible size."""
    pos = start
    while pos + 8 <= end:
        size, kind = struct.unpack(">I4s", data[pos:pos + 8])
        head = 8
        if size == 1:
            if pos + 16 > end:
                yield None
                return
            size = struct.unpack(">Q", data[pos + 8:pos + 16])[0]
            head = 16
        elif size == 0:
            size = end - pos
        if size < head or pos + size > end:
            yield None
            return
        yield kind.decode("latin-1"), pos + head, pos + size
        pos += size


def _top_level(f, length: int):
    """(type, payload offset, end) of the file's top-level boxes, read from their headers
    only; None when they do not tile the file."""
    out, pos = [], 0
    while pos < length:
        f.seek(pos)
        head = f.read(16)
        if len(head) < 8:
            return None
        size, kind = struct.unpack(">I4s", head[:8])
        skip = 8
        if size == 1:
            if len(head) < 16:
                return None
            size, skip = struct.unpack(">Q", head[8:16])[0], 16
        elif size == 0:
            size = length - pos
        if size < skip or pos + size > length:
            return None
        out.append((kind.decode("latin-1"), pos + skip, pos + size))
        pos += size
    return out


def _child(data: bytes, start: int, end: int, path: tuple):
    """The payload span of the first box along ``path`` (types) under ``data[start:end]``."""
    for kind, a, b in (x for x in _boxes(data, start, end) if x is not None):
        if kind == path[0]:
            return (a, b) if len(path) == 1 else _child(data, a, b, path[1:])
    return None


def _tracks(moov: bytes):
    for kind, a, b in (x for x in _boxes(moov, 0, len(moov)) if x is not None):
        if kind == "trak":
            yield a, b


def mp4_complete(path: str, frames: int | None = None) -> bool:
    """Whether the MP4 at ``path`` is whole: boxes tiling the file, a movie box, and a
    video track with ``frames`` samples (when given) whose chunks lie inside the file."""
    try:
        length = os.path.getsize(path)
        with open(path, "rb") as f:
            top = _top_level(f, length)
            if not top:
                return False
            moov = [(a, b) for kind, a, b in top if kind == "moov"]
            if len(moov) != 1 or not any(kind == "mdat" for kind, _, _ in top) or moov[0][1] - moov[0][0] > MAX_MOOV:
                return False
            f.seek(moov[0][0])
            data = f.read(moov[0][1] - moov[0][0])
    except OSError:
        return False
    for a, b in _tracks(data):
        hdlr = _child(data, a, b, ("mdia", "hdlr"))
        if hdlr is None or data[hdlr[0] + 8:hdlr[0] + 12] != b"vide":
            continue
        stbl = _child(data, a, b, ("mdia", "minf", "stbl"))
        if stbl is None:
            return False
        stsz = _child(data, stbl[0], stbl[1], ("stsz",))
        offsets = _child(data, stbl[0], stbl[1], ("stco",)) or _child(data, stbl[0], stbl[1], ("co64",))
        if stsz is None or offsets is None or stsz[1] - stsz[0] < 12:
            return False
        count = struct.unpack(">I", data[stsz[0] + 8:stsz[0] + 12])[0]
        if frames is not None and count != int(frames):
            return False
        wide = data[offsets[0] - 4:offsets[0]] == b"co64"
        n = struct.unpack(">I", data[offsets[0] + 4:offsets[0] + 8])[0]
        width = 8 if wide else 4
        table = data[offsets[0] + 8:offsets[0] + 8 + n * width]
        if len(table) != n * width:
            return False
        chunk_starts = struct.unpack(f">{n}{'Q' if wide else 'I'}", table)
        return all(0 < c < length for c in chunk_starts)
    return False
