"""A synthetic CT head in Hounsfield units, at any size.

Nested ellipsoids in LPS+ millimetres (face toward -y, top toward +z): skin over
subcutaneous fat, a skull with cortical bone around a softer diploe, brain with two
ventricles, a frontal sinus full of air, and a nose so that front and back are told apart.
"""
from __future__ import annotations

import numpy as np

from ..errors import ParameterError
from ..volume import Volume

HU = {"air": -1000.0, "fat": -100.0, "skin": 40.0, "brain": 35.0, "csf": 5.0,
      "bone": 1200.0, "diploe": 500.0}
FIELD_OF_VIEW_MM = 240.0


def _ellipsoid(z, y, x, centre, radii):
    cz, cy, cx = centre
    rz, ry, rx = radii
    return ((z - cz) / rz) ** 2 + ((y - cy) / ry) ** 2 + ((x - cx) / rx) ** 2 <= 1.0


def ct_head_phantom(size=64) -> Volume:
    """CT head phantom of ``size`` voxels per axis (or a (z, y, x) shape), int16 HU,
    covering a 240 mm cube centred on the world origin."""
    shape = (size,) * 3 if np.isscalar(size) else tuple(size)
    if len(shape) != 3 or min(shape) < 8:
        raise ParameterError(f"phantom size must be at least 8 voxels per axis, got {shape}")
    spacing = tuple(FIELD_OF_VIEW_MM / n for n in shape)
    axes = [(np.arange(n) - (n - 1) / 2) * s for n, s in zip(shape, spacing)]
    z, y, x = np.meshgrid(*axes, indexing="ij", sparse=True)
    vol = np.full(shape, HU["air"], dtype=np.float32)
    c = (0.0, 0.0, 0.0)
    layers = [  # (tissue, centre, radii z y x) from outside in
        ("skin", c, (105, 100, 80)),
        ("fat", c, (102, 97, 77)),
        ("bone", (5, 0, 0), (97, 92, 72)),
        ("diploe", (5, 0, 0), (93, 88, 68)),
        ("bone", (5, 0, 0), (91, 86, 66)),
        ("brain", (5, 0, 0), (87, 82, 62)),
    ]
    for tissue, centre, radii in layers:
        vol[_ellipsoid(z, y, x, centre, radii)] = HU[tissue]
    for side in (-1, 1):  # lateral ventricles
        vol[_ellipsoid(z, y, x, (20, 5, side * 12), (25, 30, 6))] = HU["csf"]
    nose = _ellipsoid(z, y, x, (-30, -100, 0), (28, 18, 12))
    vol[nose & (vol == HU["air"])] = HU["skin"]
    vol[_ellipsoid(z, y, x, (-15, -78, 0), (12, 9, 22))] = HU["air"]  # frontal sinus
    return Volume(data=vol.astype(np.int16), spacing=spacing,
                  origin=np.array([-(n - 1) / 2 * s for n, s in zip(shape, spacing)])[::-1],
                  modality="CT", unit="HU", name="CT head phantom",
                  meta={"source": "phantom"})
