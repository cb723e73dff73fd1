"""Writing files atomically: into a temporary file beside the target, then renamed over it,
so a failed or interrupted write never leaves a half-written file."""
from __future__ import annotations

import glob
import os
import re
import socket
import tempfile
import time

from ..errors import VoluminaError

PREFIX = ".volumina-"
STALE_SECONDS = 24 * 3600      # longer than any write takes: older temporaries are a killed run's
# A temporary is named for its writer, PREFIX + "<pid>@<host>@" + random: one whose writer
# (on this host) has died is a killed run's at once, whatever its age. Batch workers are
# killed and retried (volumina_batch), and the retry cleans up after the dead one.
_WRITER = re.compile(re.escape(PREFIX) + r"(\d+)@([^@/]*)@")


def shown_path(path: str, limit: int = 160) -> str:
    """``path`` for a one-line message: whole when short, else its start and its end (where
    the name is) around an ellipsis."""
    return path if len(path) <= limit else path[:limit // 2 - 2] + "..." + path[-(limit // 2 - 1):]


def check_path_limits(path: str) -> str:
    """Refuse, before anything is made or rendered, an output path the file system cannot
    hold: a name longer than its NAME_MAX (255 bytes on most) or the whole path longer than
    PATH_MAX (4096 on Linux), in a line that names the user's path (shortened) and the limit.
    Volumina's temporaries are short names beside the target, so the target decides."""
    folder = os.path.dirname(path)
    probe = folder
    while probe and not os.path.isdir(probe):
        probe = os.path.dirname(probe) if os.path.dirname(probe) != probe else ""

    def limit(name, default):
        try:
            return int(os.pathconf(probe or os.sep, name))
        except (OSError, ValueError):
            return default
    path_max, name_max = limit("PC_PATH_MAX", 4096), limit("PC_NAME_MAX", 255)
    size = len(os.fsencode(path))
    if size >= path_max:
        raise VoluminaError(f"the output path '{shown_path(path)}' is {size} bytes long, at or over the system's limit "
                            f"of {path_max} (PATH_MAX); choose a shorter path")
    for name in path.split(os.sep):
        if len(os.fsencode(name)) > name_max:
            raise VoluminaError(f"the output path '{shown_path(path)}' has a name of {len(os.fsencode(name))} "
                                f"bytes ('{shown_path(name, 40)}'), over the file system's limit of {name_max}; "
                                "choose a shorter name")
    return path


def user_file_mode() -> int:
    """The permissions a new file gets under the process's umask (0o666 & ~umask)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def write_atomically(path: str, write, suffix: str = ".tmp", complete=None) -> str:
    """Call ``write(temporary_path)``, then move the result to ``path`` with the user's
    umask permissions (a temporary file is private until then); on any failure, Ctrl-C
    included, the temporary file is removed and the error goes on. ``complete(tmp)``, when
    given, says whether the written file is whole (for writers that report success over a
    full disk, as Blender's image save does): when it is not, ``path`` is left as it was and
    the error says so. Returns ``path``."""
    tmp = temporary_beside(path, suffix)
    try:
        write(tmp)
        if complete is not None and not complete(tmp):
            raise VoluminaError(incomplete_write(path))
        commit(tmp, path)
    except BaseException:
        discard(tmp)
        raise
    return path


def incomplete_write(path: str) -> str:
    """The one line for a write that reported success but left an incomplete file."""
    return (f"could not write '{shown_path(path)}': the file came out incomplete (the disk is full, or a quota "
            "or file-size limit stopped the write); the old file is kept: free space and run again")


def temporary_beside(path: str, suffix: str = ".tmp") -> str:
    """A new private temporary file in ``path``'s folder (made when missing), named for its
    writer: the first half of a write whose middle runs elsewhere (Blender's render job)."""
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f"{PREFIX}{os.getpid()}@{_host()}@", suffix=suffix, dir=folder)
    os.close(fd)
    return tmp


def commit(tmp: str, path: str) -> str:
    """The written temporary ``tmp`` becomes ``path`` (the user's umask permissions)."""
    os.chmod(tmp, user_file_mode())
    os.replace(tmp, path)
    return path


def discard(tmp: str) -> None:
    """Remove the temporary ``tmp`` of a write that did not finish."""
    if os.path.exists(tmp):
        os.remove(tmp)


def _host() -> str:
    return re.sub(r"[^A-Za-z0-9.-]", "_", socket.gethostname())[:64]


def _writer_died(name: str) -> bool:
    """Whether the temporary ``name`` was written by a process of this host that is gone."""
    m = _WRITER.match(name)
    if m is None or m.group(2) != _host():
        return False
    try:
        os.kill(int(m.group(1)), 0)
    except ProcessLookupError:
        return True
    except OSError:           # alive, another user's
        return False
    return False


def remove_stale_writes(folder: str, older_than: float = STALE_SECONDS) -> int:
    """Remove the temporaries a killed run (SIGKILL, power loss: nothing could clean up)
    left in ``folder``: those older than ``older_than`` seconds and those whose writer on
    this host has died; returns how many."""
    removed = 0
    for path in glob.glob(os.path.join(glob.escape(folder), PREFIX + "*")):
        try:
            if os.path.isfile(path) and (time.time() - os.path.getmtime(path) > older_than
                                         or _writer_died(os.path.basename(path))):
                os.remove(path)
                removed += 1
        except OSError:
            pass         # another run's, or already gone
    return removed
