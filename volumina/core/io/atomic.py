"""Writing files atomically: into a temporary file beside the target, then renamed over it,
so a failed or interrupted write never leaves a half-written file (DESIGN.md)."""
from __future__ import annotations

import glob
import os
import tempfile
import time

PREFIX = ".volumina-"
STALE_SECONDS = 24 * 3600      # longer than any write takes: older temporaries are a killed run's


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
    fd, tmp = tempfile.mkstemp(prefix=PREFIX, suffix=suffix, dir=folder)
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


def remove_stale_writes(folder: str, older_than: float = STALE_SECONDS) -> int:
    """Remove the temporaries a killed run (SIGKILL, power loss: nothing could clean up)
    left in ``folder``; returns how many."""
    removed = 0
    for path in glob.glob(os.path.join(glob.escape(folder), PREFIX + "*")):
        try:
            if os.path.isfile(path) and time.time() - os.path.getmtime(path) > older_than:
                os.remove(path)
                removed += 1
        except OSError:
            pass         # another run's, or already gone
    return removed
