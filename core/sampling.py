"""Reconstruction at arbitrary positions: trilinear (tent, Eq. 2.4) sampling of a (z, y, x)
array at continuous voxel indices, in chunks so memory stays bounded."""
from __future__ import annotations

import numpy as np

CHUNK = 1 << 20


def trilinear(arr: np.ndarray, coords: np.ndarray, outside: float = 0.0) -> np.ndarray:
    """Sample ``arr`` at ``coords`` (3, ...) continuous (z, y, x) indices; points further
    than half a voxel outside the grid get ``outside``. Returns float32 of coords.shape[1:]."""
    shape = coords.shape[1:]
    c = coords.reshape(3, -1)
    out = np.empty(c.shape[1], np.float32)
    dims = np.array(arr.shape)[:, None]
    for s in range(0, c.shape[1], CHUNK):
        p = c[:, s:s + CHUNK]
        inside = np.all((p >= -0.5) & (p <= dims - 0.5), axis=0)
        q = np.clip(p, 0, dims - 1)
        i0 = np.minimum(np.floor(q).astype(np.int64), dims - 2).clip(0)
        f = (q - i0).astype(np.float32)
        i1 = np.minimum(i0 + 1, dims - 1)
        acc = np.zeros(p.shape[1], np.float32)
        for dz in (0, 1):
            wz = f[0] if dz else 1 - f[0]
            iz = i1[0] if dz else i0[0]
            for dy in (0, 1):
                wy = f[1] if dy else 1 - f[1]
                iy = i1[1] if dy else i0[1]
                for dx in (0, 1):
                    wx = f[2] if dx else 1 - f[2]
                    ix = i1[2] if dx else i0[2]
                    acc += wz * wy * wx * arr[iz, iy, ix]
        out[s:s + CHUNK] = np.where(inside, acc, outside)
    return out.reshape(shape)
