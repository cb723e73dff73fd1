"""What a reader may allocate, checked before it allocates: sizes a header declares, in
Python integers (no overflow), against the bytes the file holds and against a hard cap
on voxels that follows the voxel budget.

The budget (``--max-voxels``, 256^3 by default) is what a study is downsampled to after
reading; a reader may hold up to READ_FACTOR times that many voxels first (a 512 x 512 x
1000 CT fits the default), which bounds memory for any file, compressed or not: a gzip
bomb declares its inflated size in its header and is refused before a byte is inflated.
"""
from __future__ import annotations

import math

import numpy as np

from ..errors import VolumeReadError

DEFAULT_BUDGET = 256 ** 3
READ_FACTOR = 16
MAX_DIMENSION = 1 << 20          # voxels along one axis
BYTES_PER_VOXEL = 4              # of the read limit: float32's size
CHUNK_BYTES = 1 << 24            # what read_into inflates at a time


def read_limit(max_voxels: int | None = None) -> int:
    """The most voxels a reader holds for a study of budget ``max_voxels``."""
    return READ_FACTOR * int(max_voxels or DEFAULT_BUDGET)


def check_declared(path: str, shape, itemsize: int, limit: int | None = None, available: int | None = None,
                   what: str = "voxels") -> int:
    """Refuse a declared ``shape`` (any number of axes) of ``itemsize``-byte values that is
    not positive, larger than ``limit`` voxels (read_limit() by default) or than the
    ``available`` bytes the file holds. Returns the number of bytes it needs."""
    dims = [int(d) for d in shape]
    if not dims or any(d <= 0 for d in dims) or any(d > MAX_DIMENSION for d in dims):
        raise VolumeReadError(f"'{path}' declares a shape of {tuple(dims)} {what}; every size must be from 1 "
                              f"to {MAX_DIMENSION} (is the header damaged?)")
    count = math.prod(dims)
    limit = read_limit() if limit is None else int(limit)
    if count > limit:
        raise VolumeReadError(
            f"'{path}' declares {' x '.join(map(str, dims))} {what} ({count:.3g}), more than Volumina reads "
            f"at once ({limit:.3g}, {READ_FACTOR} times the voxel budget; it needs about "
            f"{count * max(itemsize, 4) / 2**30:.1f} GiB); raise --max-voxels if this machine has the memory")
    need = count * int(itemsize)
    if need > limit * BYTES_PER_VOXEL:
        raise VolumeReadError(
            f"'{path}' declares {need / 2**30:.2f} GiB of data ({' x '.join(map(str, dims))} of {itemsize}-byte "
            f"values), more than Volumina reads at once ({limit * BYTES_PER_VOXEL / 2**30:.2f} GiB at this voxel "
            "budget); raise --max-voxels if this machine has the memory, or save the data as float32")
    if available is not None and need > available:
        raise VolumeReadError(f"'{path}' is truncated: its header declares {need} bytes of data but the file "
                              f"holds {max(available, 0)}")
    return need


def read_into(f, dtype, count: int, path: str) -> np.ndarray:
    """``count`` values of ``dtype`` read from the stream ``f`` into a new flat array, a
    chunk at a time (a gzip or tar stream's read() would first build the whole bytes)."""
    out = np.empty(int(count), np.dtype(dtype))
    view = memoryview(out.reshape(-1).view(np.uint8))
    pos = 0
    while pos < len(view):
        n = f.readinto(view[pos:pos + CHUNK_BYTES])
        if not n:
            raise VolumeReadError(f"'{path}' is truncated: its header declares {len(view)} bytes of data but "
                                  f"the file holds {pos}")
        pos += n
    return out
