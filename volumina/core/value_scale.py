"""Whether a study's values have absolute units, and the window that relative presets fit.

CT values are Hounsfield units: a preset's 300 HU means bone in every CT. MR (and PET,
ultrasound, or a file that does not say) has no absolute scale: the same tissue can read
200 in one scanner and 2000 in another. Presets made for such data (3D Slicer's MR-Default,
written for values 0 to 1024) are mapped onto the study's own percentile window instead:
their native range's ends go to the study's 0.5th and 99.5th percentiles (the two tails
are noise and a few hot voxels).

Density maps (cryo-EM, tomography: modality EM) are mostly noise about a mean, the molecule
a small part above it: their window starts at the noise's ceiling (the median plus 3
robust standard deviations, 1.4826 MAD) and ends at the 99.9th percentile, so presets keep
the noise transparent and show the density.

A study whose file names no modality is taken as CT when its values look like Hounsfield
units (an air or outside-the-scan background at -900 to -3100 HU, and values above 100 HU):
NIfTI and many NRRD files carry no modality at all, and CT is where absolute presets matter.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

ABSOLUTE_MODALITIES = ("CT",)
DENSITY_MODALITIES = ("EM",)
NOISE_SIGMAS = 3.0
WINDOW_PERCENTILES = (0.5, 99.5)
SAMPLE_VOXELS = 2_000_000        # the window is read from this many voxels at most (strided)


@dataclass(frozen=True)
class ValueScale:
    """``absolute``: the values mean the same in every study (HU); ``window``: the study's
    percentile window (data units); ``modality``/``unit`` as read or inferred; ``reason``
    says how, for a note."""
    absolute: bool
    window: tuple
    modality: str
    unit: str
    reason: str


def sample(data: np.ndarray, limit: int = SAMPLE_VOXELS) -> np.ndarray:
    """At most about ``limit`` voxels of ``data``, evenly strided (a view-sized copy)."""
    flat = data.reshape(-1)
    step = max(1, flat.size // limit)
    return np.asarray(flat[::step], dtype=np.float32)


def percentile_window(data: np.ndarray, percentiles=WINDOW_PERCENTILES) -> tuple[float, float]:
    """The study's (low, high) percentiles; never empty (a constant study gets +-0.5)."""
    values = sample(data)
    values = values[np.isfinite(values)]
    if values.size == 0:
        return 0.0, 1.0
    lo, hi = (float(v) for v in np.percentile(values, percentiles))
    if not hi > lo:
        lo, hi = float(values.min()), float(values.max())
    if not hi > lo:
        lo, hi = lo - 0.5, hi + 0.5
    return lo, hi


def density_window(data: np.ndarray) -> tuple[float, float]:
    """(noise ceiling, 99.9th percentile) of a density map (see the module's note)."""
    values = sample(data)
    values = values[np.isfinite(values)]
    if values.size == 0:
        return 0.0, 1.0
    median = float(np.median(values))
    sigma = 1.4826 * float(np.median(np.abs(values - median)))
    lo, hi = median + NOISE_SIGMAS * sigma, float(np.percentile(values, 99.9))
    if not hi > lo:
        return percentile_window(data)
    return lo, hi


def looks_like_hounsfield(data: np.ndarray) -> bool:
    """A CT background (-900 to -3100) and some tissue above 100 HU."""
    values = sample(data)
    lo, hi = float(np.min(values)), float(np.percentile(values, 99.9))
    return -3100.0 <= lo <= -900.0 and hi > 100.0


def value_scale(data: np.ndarray, modality: str = "", unit: str = "", color: bool = False) -> ValueScale:
    """How a study's values are to be read (see the module's note); a color study's (its
    luma) are relative whatever its modality (a color screenshot of a CT is not in HU)."""
    window = percentile_window(data)
    modality, unit = (modality or "").strip().upper(), (unit or "").strip()
    if color:
        return ValueScale(False, window, modality, "", "a color image: its luma is relative, its colors its own")
    if modality in ABSOLUTE_MODALITIES or unit.upper() == "HU":
        return ValueScale(True, window, modality or "CT", unit or "HU", f"{modality or unit} values are absolute")
    if modality in DENSITY_MODALITIES:
        window = density_window(data)
        return ValueScale(False, window, modality, unit, f"a density map: presets fit the values from the noise's "
                          f"ceiling (median + {NOISE_SIGMAS:g} robust sigma) to the 99.9th percentile ({window[0]:g} "
                          f"to {window[1]:g})")
    if modality:
        return ValueScale(False, window, modality, unit,
                          f"{modality} values have no absolute scale: presets fit the study's "
                          f"{WINDOW_PERCENTILES[0]:g}-{WINDOW_PERCENTILES[1]:g} percentile window "
                          f"({window[0]:g} to {window[1]:g})")
    if looks_like_hounsfield(data):
        return ValueScale(True, window, "CT", "HU", "no modality in the file; the values look like CT "
                          "Hounsfield units (an air background below -900)")
    return ValueScale(False, window, "", unit, "no modality in the file and the values are not Hounsfield "
                      f"units: presets fit the study's percentile window ({window[0]:g} to {window[1]:g})")
