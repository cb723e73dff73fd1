"""Header fields read as values. Every number a file's header gives (a DICOM rescale,
position, orientation, spacing or trigger time; a NIfTI scale, offset, pixdim or affine;
an NRRD direction, spacing or size; an npz or JSON array; a cardiac plane, time or phase)
comes through these few functions, so that NaN, infinity, text, too few numbers or a zero
where a length belongs is one line naming the field and the file, not a NumPy warning or a
traceback three functions later. Readers say what each field must be; this module says
what it is when it is not."""
from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

from ..errors import VolumeReadError

# Scale factors and offsets beyond this would overflow float32 (3.4e38) on 16-bit values.
FLOAT32_SAFE = 1e30

FIX = "the file's header is damaged or was written wrongly: export the study again, or correct the field"


def _shown(value) -> str:
    if isinstance(value, (float, np.floating)):
        return f"{float(value):.7g}"
    text = repr(value) if not isinstance(value, (list, tuple, np.ndarray)) else \
        "[" + ", ".join(_shown(v) for v in list(np.asarray(value, dtype=object).ravel())[:12]) + \
        (", ..." if np.size(value) > 12 else "") + "]"
    return text if len(text) <= 80 else text[:77] + "..."


def _fail(where: str, field: str, value, what: str, fix: str = FIX):
    raise VolumeReadError(f"'{where}': {field} is {_shown(value)}, not {what}; {fix}")


def _as_float(value) -> float | None:
    if isinstance(value, (bool, np.bool_)):
        return None
    try:
        return float(value)
    except (TypeError, ValueError, OverflowError):
        return None


def number(value, field: str, where: str, *, positive: bool = False, nonnegative: bool = False,
           nonzero: bool = False, whole: bool = False, lo: float | None = None, hi: float | None = None,
           fix: str = FIX) -> float:
    """``value`` as a finite float (an int when ``whole``), or a VolumeReadError naming
    ``field`` and ``where`` (the file) with what it must be."""
    what = ("a whole number" if whole else "a number") + (" above 0" if positive else " of 0 or more"
                                                          if nonnegative else " other than 0" if nonzero else "")
    if lo is not None or hi is not None:
        what += f" from {lo:g}" if lo is not None else ""
        what += f" to {hi:g}" if hi is not None else " up"
    x = _as_float(value)
    if x is None or not math.isfinite(x):
        _fail(where, field, value, "a finite number" if x is not None else what, fix)
    if (positive and not x > 0) or (nonnegative and x < 0) or (nonzero and x == 0) or (whole and x != int(x)) \
            or (lo is not None and x < lo) or (hi is not None and x > hi):
        _fail(where, field, value, what, fix)
    return int(x) if whole else x


def numbers(value, field: str, where: str, count: int | Iterable[int] | None = None, *, positive: bool = False,
            nonnegative: bool = False, whole: bool = False, lo: float | None = None, hi: float | None = None,
            fix: str = FIX) -> np.ndarray:
    """``value`` (a sequence, or a DICOM multi-value) as a float64 array of ``count`` finite
    numbers (one of the counts, when several are allowed), each as :func:`number` checks."""
    if isinstance(value, (str, bytes)):
        parts = str(value).replace("\\", " ").replace(",", " ").split() if isinstance(value, str) else None
        items = parts if parts is not None else [value]
    else:
        try:
            items = list(np.asarray(value, dtype=object).ravel()) if not np.isscalar(value) else [value]
        except (TypeError, ValueError):
            items = [value]
    counts = (count,) if isinstance(count, int) else tuple(count) if count is not None else None
    if counts is not None and len(items) not in counts:
        need = " or ".join(str(c) for c in counts)
        _fail(where, field, value, f"{need} numbers", fix)
    out = np.empty(len(items), float)
    for k, item in enumerate(items):
        x = _as_float(item)
        if x is None or not math.isfinite(x) or (positive and not x > 0) or (nonnegative and x < 0) \
                or (whole and x != int(x)) or (lo is not None and x < lo) or (hi is not None and x > hi):
            kind = "whole numbers" if whole else "finite numbers"
            kind += " above 0" if positive else " of 0 or more" if nonnegative else ""
            if lo is not None or hi is not None:
                kind += (f" from {lo:g}" if lo is not None else "") + (f" to {hi:g}" if hi is not None else "")
            _fail(where, field, value, kind, fix)
        out[k] = x
    return out
