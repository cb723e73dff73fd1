"""Writing files atomically: into a temporary file beside the target, then renamed over it,
so a failed or interrupted write never leaves a half-written file (DESIGN.md)."""
from __future__ import annotations

import os
import tempfile


def user_file_mode() -> int:
    """The permissions a new file gets under the process's umask (0o666 & ~umask)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def write_atomically(path: str, write, suffix: str = ".tmp") -> str:
    """Call ``write(temporary_path)``, then move the result to ``path`` with the user's
    umask permissions (a temporary file is private until then); on any failure, Ctrl-C
    included, the temporary file is removed and the error goes on. Returns ``path``."""
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".volumina-", suffix=suffix, dir=folder)
    os.close(fd)
    try:
        write(tmp)
        os.chmod(tmp, user_file_mode())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise
    return path
