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

from ..errors import VolumeReadError

DEFAULT_BUDGET = 256 ** 3
READ_FACTOR = 16
MAX_DIMENSION = 1 << 20          # voxels along one axis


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
    if available is not None and need > available:
        raise VolumeReadError(f"'{path}' is truncated: its header declares {need} bytes of data but the file "
                              f"holds {max(available, 0)}")
    return need
