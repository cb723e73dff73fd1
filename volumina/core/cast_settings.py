"""What Volumina's two ray casters share, the NumPy reference (core/raycast.py) and the
GPU caster (shaders/gpu_raycast.py): their vocabularies, the settings of a cast in one
checked object (:class:`CastSettings`), shading, outlines (Eq. 3.12) and pre-classified
input, and the check of what is classified (a 1D function, a tree or pre-classified colors).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from . import transfer_tree as tt
from .errors import ParameterError
from .transfer import TransferFunction1D
from .vocabulary import Term, Vocabulary
from .volume import Volume

MODELS = Vocabulary("optical model", [
    Term("emission-absorption", "Emission-absorption", "Glowing, absorbing medium (thesis 2.2.1.2)"),
    Term("absorption", "Absorption", "Background light attenuated only (an X-ray-like image)"),
    Term("emission", "Emission", "Glow only, nothing absorbed"),
    Term("shaded", "Shaded", "Emission-absorption lit by a light with gradient normals (Blinn-Phong)"),
])
RECONSTRUCTIONS = ("trilinear", "bspline", "nearest")   # how samples are interpolated
CLASSIFICATIONS = ("post", "pre")
OUTLINE_MODES = ("sharp", "smooth")
# Look-up tables of Volumina's ray casters: linearly interpolated (as a GPU texture filters),
# 4096 entries over the data's range. (The Cycles/EEVEE material has its own size, nearest
# texel: shaders/volume_material.MATERIAL_LUT_SIZE.)
RAYCAST_LUT_SIZE = 4096
MAX_OPACITY = 1.0 - 1e-4      # as the Blender material: opaque, never infinite extinction


@dataclass(frozen=True)
class Shading:
    """Blinn-Phong with the normalised gradient as normal (two-sided); ``light`` is the world
    direction towards a directional light (None: a headlight, from the camera)."""
    ambient: float = 0.1
    diffuse: float = 0.9
    specular: float = 0.2
    shininess: float = 20.0
    light: tuple | None = None


@dataclass(frozen=True)
class Outline:
    """Outlines of Eq. 3.12: a sample is on the outline where |v . n| < mDot with
    mDot = sqrt(T k (2 - T k)), k the curvature (1/mm) clamped to [0, 1/T], T in mm.
    'sharp' replaces the color by ``color``; 'smooth' blends towards it as |v . n| -> 0."""
    thickness_mm: float
    mode: str = "smooth"
    color: tuple = (0.0, 0.0, 0.0)

    def __post_init__(self):
        if not (np.isfinite(self.thickness_mm) and self.thickness_mm > 0):
            raise ParameterError("the outline thickness T must be a positive number of millimetres")
        if self.mode not in OUTLINE_MODES:
            raise ParameterError(f"unknown outline mode '{self.mode}'; use 'sharp' or 'smooth'")


@dataclass(frozen=True)
class Preclassified:
    """Colors and opacities already assigned per voxel (pre-classification, 3.1.1), e.g. the
    'pre_color' / 'pre_sigma' grids Blender renders: color (z, y, x, 3) in [0, 1] and
    opacity per mm (z, y, x)."""
    color: np.ndarray
    opacity: np.ndarray

    @classmethod
    def from_extinction(cls, color, sigma_per_mm) -> Preclassified:
        """From an extinction grid (1/mm): opacity per mm = 1 - exp(-sigma)."""
        return cls(np.asarray(color, np.float32), (-np.expm1(-np.asarray(sigma_per_mm, np.float64))).astype(np.float32))


@dataclass(frozen=True)
class CastSettings:
    """How a cast integrates, checked when made (each bad value one message saying which
    and why). The GPU caster takes the same object; ``filter`` (the GPU filters
    trilinearly), and ``step_voxels``, ``opacity_scale`` and ``background`` (per image
    there: gpu_raycast.View) are the reference's own."""
    classification: str = "post"              # CLASSIFICATIONS
    model: str = "emission-absorption"        # MODELS
    filter: str = "trilinear"                 # RECONSTRUCTIONS
    step_voxels: float = 1.0                  # sample spacing, in the finest voxel spacing
    opacity_scale: float = 1.0
    background: tuple = (0.0, 0.0, 0.0)       # radiance behind the volume (I0 of Eq. 2.15)
    shading: Shading | None = None            # model 'shaded' (None: Shading())
    outline: Outline | None = None
    early_termination: float | None = 1e-3    # transmittance below which a ray stops
    skip_empty: bool = True
    lut_size: int = RAYCAST_LUT_SIZE

    def __post_init__(self):
        if not (np.isfinite(self.step_voxels) and self.step_voxels > 0):
            raise ParameterError(f"the step size must be a positive number of voxels, got {self.step_voxels}")
        if self.model not in MODELS:
            raise ParameterError(f"unknown optical model '{self.model}'; choose {', '.join(MODELS)}")
        if self.filter not in RECONSTRUCTIONS:
            raise ParameterError(f"unknown reconstruction '{self.filter}'; choose {', '.join(RECONSTRUCTIONS)}")
        if self.classification not in CLASSIFICATIONS:
            raise ParameterError("classification must be 'post' or 'pre'")
        if not (np.isfinite(self.opacity_scale) and self.opacity_scale >= 0):
            raise ParameterError("the opacity scale must be a non-negative number")
        if self.early_termination is not None and not 0 <= self.early_termination < 1:
            raise ParameterError("early_termination is a transmittance in [0, 1)")

    @classmethod
    def of(cls, settings: CastSettings | None = None, **options) -> CastSettings:
        """``settings`` (default: the defaults) with ``options`` (its field names) changed."""
        unknown = sorted(set(options) - {f.name for f in dataclasses.fields(cls)})
        if unknown:
            raise TypeError(f"unknown cast setting(s) {', '.join(unknown)}")
        return dataclasses.replace(settings or cls(), **options)


def check_sources(volume, tf, tree, pre) -> None:
    """Exactly one of a 1D transfer function, a tree or pre-classified colors, on a Volume."""
    if sum(x is not None for x in (tf, tree, pre)) != 1:
        raise ParameterError("give exactly one of a 1D transfer function (tf=), a tree (tree=) or "
                             "pre-classified colors (preclassified=)")
    if tf is not None and not isinstance(tf, TransferFunction1D):
        raise ParameterError("tf must be a TransferFunction1D")
    if tree is not None:
        tt.validate(tree)
    if not isinstance(volume, Volume):
        raise ParameterError("render() needs a core.volume.Volume")


def outline_mdot(curvature, thickness_mm):
    """mDot of Eq. 3.12 with k clamped to [0, 1/T]."""
    tk = np.clip(np.asarray(curvature, np.float32) * np.float32(thickness_mm), 0.0, 1.0)
    return np.sqrt(tk * (2.0 - tk))
