"""The multichannel sample: a few cells as a fluorescence microscope images them, in two
channels (nuclei, DAPI-like; membranes, a GFP-like stain), with known shapes: each cell a
sphere of radius ``cell_um`` whose membrane is a shell 1.2 µm thick, each nucleus a sphere of
0.45 of the cell's radius off its centre, both blurred by a Gaussian of the optics' 0.6 µm
and with a little camera noise. Spacing 0.4 x 0.4 µm in the plane, 0.8 µm between slices
(a confocal stack), 16-bit values as cameras write them."""
from __future__ import annotations

import numpy as np

from ..channels import Channel
from ..volume import Volume

CELLS = ((0.28, 0.40, 0.32, 7.0), (0.70, 0.45, 0.38, 6.0), (0.50, 0.55, 0.72, 6.5))   # (x, y, z) of the box; µm
SPACING_UM = (0.8, 0.4, 0.4)          # z, y, x
SHELL_UM = 1.2
NUCLEUS_FRACTION = 0.45


def cells_sample(size: int = 96, seed: int = 0) -> Volume:
    """The cells study at ``size`` voxels a side in the plane (half as many slices): its
    two channels, named and colored, the first (nuclei) its scalar."""
    nz, ny, nx = max(8, size // 2), size, size
    dz, dy, dx = SPACING_UM
    z, y, x = np.mgrid[0:nz, 0:ny, 0:nx].astype(np.float32)
    z, y, x = z * dz, y * dy, x * dx
    extent = np.array([nx * dx, ny * dy, nz * dz], np.float32)
    nuclei = np.zeros((nz, ny, nx), np.float32)
    membranes = np.zeros((nz, ny, nx), np.float32)
    for cx, cy, cz, r in CELLS:
        scale = extent.min() / 38.4            # the cells' radii are for a 38.4 µm field; they follow its size
        cx, cy, cz, r = cx * extent[0], cy * extent[1], cz * extent[2], r * scale
        d = np.sqrt((x - cx) ** 2 + (y - cy) ** 2 + (z - cz) ** 2)
        membranes += np.exp(-0.5 * ((d - r) / (0.5 * SHELL_UM * scale)) ** 2)
        off = 0.2 * r
        dn = np.sqrt((x - cx - off) ** 2 + (y - cy) ** 2 + (z - cz) ** 2)
        nuclei += 1.0 / (1.0 + np.exp(np.clip((dn - NUCLEUS_FRACTION * r) / (0.3 * scale), -60, 60)))
    rng = np.random.default_rng(seed)
    out = []
    for arr, peak in ((nuclei, 3000.0), (membranes, 2000.0)):
        noisy = 100.0 + peak * np.clip(arr, 0, 1) + rng.normal(0.0, 25.0, arr.shape)
        out.append(np.clip(noisy, 0, 65535).astype(np.uint16))
    um = 1e-3
    channels = [Channel("nuclei (DAPI)", out[0], (0.25, 0.45, 1.0), (300.0, 2500.0)),
                Channel("membranes (GFP)", out[1], (0.1, 1.0, 0.2), (300.0, 1600.0))]
    return Volume(data=out[0], spacing=(dz * um, dy * um, dx * um), name="Cells", modality="",
                  meta={"sample": "cells", "notes": ["two channels: nuclei and membranes, each in its own color"]},
                  channels=channels)
