"""The one error type a user can cause, and its kinds.

Every message says what was wrong and what to do about it; operators turn these into
``self.report({'ERROR'}, str(err))`` and the command line into a one-line reason.
"""


class VoluminaError(Exception):
    """Something the user can fix: a bad file, a bad parameter, impossible input."""


class VolumeReadError(VoluminaError):
    """A study could not be read (missing, truncated, inconsistent or unsafe file)."""


class VolumeDataError(VoluminaError):
    """An array cannot be a volume (empty, one voxel, NaN/Inf, unsupported dtype)."""


class ParameterError(VoluminaError):
    """An option or argument has an impossible value."""
