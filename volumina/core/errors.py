"""The one error type a user can cause, its kinds, and the system errors that are the
user's to fix too (memory, files) as the same kind of message.

Every message says what was wrong and what to do about it; operators turn these into
``self.report({'ERROR'}, str(err))`` and the command line into a one-line reason.
"""
from __future__ import annotations

import errno
import os


class VoluminaError(Exception):
    """Something the user can fix: a bad file, a bad parameter, impossible input."""


class VolumeReadError(VoluminaError):
    """A study could not be read (missing, truncated, inconsistent or unsafe file)."""


def missing_file(path, what: str = "") -> VolumeReadError:
    """The one message for a file that is not there: what to check, and where a relative path
    was looked for."""
    where = "" if os.path.isabs(os.path.expanduser(str(path))) else f" (looked for from {os.getcwd()})"
    return VolumeReadError(f"{what}'{path}' does not exist{where}: check the path and the file's name")


class VolumeDataError(VoluminaError):
    """An array cannot be a volume (empty, one voxel, NaN/Inf, unsupported dtype)."""


class ParameterError(VoluminaError):
    """An option or argument has an impossible value."""


_OS_HINTS = {errno.EACCES: "choose a place you may write to, or change its permissions",
             errno.EPERM: "choose a place you may write to, or change its permissions",
             errno.EROFS: "the file system is read-only; choose another place",
             errno.ENOSPC: "the disk is full; free space or choose another place (VOLUMINA_CACHE for the cache)",
             errno.ENOENT: "check the path",
             errno.EISDIR: "give a file name, not a folder",
             errno.ENOTDIR: "a part of the path is a file, not a folder"}


def os_error_message(err: OSError) -> str:
    """What a failed file operation means for a person: the file, the reason, what to do."""
    where = f" '{err.filename}'" if getattr(err, "filename", None) else ""
    return f"cannot use{where}: {err.strerror or err}; {_OS_HINTS.get(err.errno, 'check the path and permissions')}"


def as_user_error(err: BaseException) -> VoluminaError | None:
    """``err`` as the VoluminaError a person can act on (it is one; not enough memory; a
    file that cannot be used), or None for a bug."""
    if isinstance(err, VoluminaError):
        return err
    if isinstance(err, MemoryError):
        return VoluminaError("not enough memory for this study; lower the voxel budget (--max-voxels) or free "
                             "memory")
    if isinstance(err, OSError):
        return VoluminaError(os_error_message(err))
    return None
