"""Lengths as files write them, in millimetres (Volumina's one length unit); the luma of
color pixels every reader shares is core/channels.py's (re-exported here).

Formats name their units in many ways: OME ("µm", "nm", "Å"), ImageJ ("micron", "\\u00B5m"),
NIfTI ("micron", "meter"), OME-Zarr/NGFF ("micrometer", "angstrom"), TIFF (inch, centimetre).
"""
from __future__ import annotations

from ..channels import luma  # noqa: F401  (the readers' luma: core/channels.py owns color math)
from ..errors import VolumeReadError

MM_PER_UNIT = {
    "m": 1e3, "meter": 1e3, "metre": 1e3,
    "cm": 10.0, "centimeter": 10.0, "centimetre": 10.0,
    "mm": 1.0, "millimeter": 1.0, "millimetre": 1.0,
    "µm": 1e-3, "μm": 1e-3, "um": 1e-3, "micron": 1e-3, "microns": 1e-3, "micrometer": 1e-3,
    "micrometre": 1e-3, "\\u00b5m": 1e-3,
    "nm": 1e-6, "nanometer": 1e-6, "nanometre": 1e-6,
    "å": 1e-7, "a": 1e-7, "angstrom": 1e-7, "ångström": 1e-7,
    "pm": 1e-9, "picometer": 1e-9,
    "in": 25.4, "inch": 25.4, "ft": 304.8, "foot": 304.8,
}

# Resolutions that writers put in by default (screen and print defaults), not measurements:
# a 72 or 96 dpi "resolution" is never taken as a pixel size.
DEFAULT_DPI = (72.0, 96.0)


def mm_per(unit: str | None, where: str = "", default: str | None = None) -> float | None:
    """Millimetres in one ``unit`` (a name in any of the spellings above, any case); None for
    an empty or pixel unit when there is no ``default``; an unknown name is an error."""
    text = (unit or "").strip()
    if not text or text.lower() in ("pixel", "pixels", "px", "unknown", "none"):
        if default is None:
            return None
        text = default
    key = text.lower()
    if key not in MM_PER_UNIT:
        raise VolumeReadError(f"{where + ': ' if where else ''}the length unit '{text}' is not one Volumina knows "
                              f"(m, cm, mm, µm, nm, Å, inch); give the spacing in mm with --spacing")
    return MM_PER_UNIT[key]
