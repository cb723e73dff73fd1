"""Writing files atomically: into a temporary file beside the target, then renamed over it,
so a failed or interrupted write never leaves a half-written file (DESIGN.md)."""
from __future__ import annotations

import os
import tempfile


def write_atomically(path: str, write, suffix: str = ".tmp") -> str:
    """Call ``write(temporary_path)``, then move the result to ``path``; on any failure the
    temporary file is removed and the error goes on. Returns ``path``."""
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".volumina-", suffix=suffix, dir=folder)
    os.close(fd)
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise
    return path
