"""What a reader may allocate, checked before it allocates: sizes a header declares, in
Python integers (no overflow), against the bytes the file holds and against a hard cap
on voxels that follows the voxel budget; and the budgets themselves.

The voxel budget is what a study is downsampled to after reading. By default it follows
the engine and this computer's memory (core/engines.py ``voxel_budget``): for Cycles and
EEVEE the study's grid as float32 takes at most GRID_MEMORY_FRACTION (an eighth) of the
physical memory (a 24 GiB machine keeps 805 million voxels, a 1024 x 1024 x 512 micro-CT,
at full resolution; the whole process peaks at about 6 bytes a voxel, so three quarters of
the memory stay free); Volumina's GPU caster holds at most GPU_TEXTURE_VOXELS in its 3D
textures, and no more than the same share of memory takes as the study and its texels on
the host (GPU_HOST_BYTES a voxel), with the textures too on a software renderer (whose
textures are in this computer's memory: GPU_TEXTURE_BYTES more), and no more than its
GPU allocates (shaders/gpu_common.py gpu_grid_limit). ``--max-voxels`` sets another
budget. A reader may hold up to READ_FACTOR times the budget before downsampling, and
never more than READ_MEMORY_FRACTION of the memory as float32, which bounds memory for
any file, compressed or not: a gzip bomb declares its inflated size in its header and is
refused before a byte is inflated.
"""
from __future__ import annotations

import math
import os

import numpy as np

from ..errors import VolumeReadError

DEFAULT_BUDGET = 256 ** 3        # the smallest budget any engine gets (and Volumina's NumPy reference caster's)
GRID_MEMORY_FRACTION = 1 / 8     # of physical memory: a Cycles/EEVEE study's float32 grid at most
GPU_TEXTURE_VOXELS = 1 << 27     # Volumina's GPU caster: its 3D texture (512 MiB of float32) at most
GPU_HOST_BYTES = 20             # a GPU-engine voxel on the host: its float32 value and RGBA32F gradient texels
GPU_TEXTURE_BYTES = 20          # and on the GPU: the gradient-value texture, and the value's with outlines
READ_MEMORY_FRACTION = 1 / 2     # of physical memory: what a reader holds, as float32, at most
MAX_GRID_VOXELS = 1 << 32        # a safety bound whatever the memory
FALLBACK_MEMORY = 8 << 30        # when the system does not say how much memory it has
READ_FACTOR = 16
MAX_DIMENSION = 1 << 20          # voxels along one axis
MAX_FRAMES = 1024                # frames (phases, time points) of a 4D study: each is a grid and a Blender frame
BYTES_PER_VOXEL = 4              # of the read limit: float32's size
CHUNK_BYTES = 1 << 24            # what read_into inflates at a time


def physical_memory() -> int:
    """Bytes of physical memory (FALLBACK_MEMORY where the system does not say)."""
    try:
        return int(os.sysconf("SC_PHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (AttributeError, ValueError, OSError):
        return FALLBACK_MEMORY


def grid_budget() -> int:
    """Voxels a study keeps for Cycles and EEVEE on this computer (GRID_MEMORY_FRACTION)."""
    return int(min(MAX_GRID_VOXELS, max(DEFAULT_BUDGET, physical_memory() * GRID_MEMORY_FRACTION // 4)))


def gpu_budget(software: bool = False) -> int:
    """Voxels Volumina's GPU caster takes: GPU_TEXTURE_VOXELS, less when the study and its
    texels (and, on a software renderer, ``software``, its textures) would take more than
    GRID_MEMORY_FRACTION of the memory."""
    per_voxel = GPU_HOST_BYTES + (GPU_TEXTURE_BYTES if software else 0)
    return int(max(DEFAULT_BUDGET, min(GPU_TEXTURE_VOXELS, physical_memory() * GRID_MEMORY_FRACTION // per_voxel)))


def memory_limit() -> int:
    """The most voxels this computer holds for reading, as float32 (READ_MEMORY_FRACTION)."""
    return int(physical_memory() * READ_MEMORY_FRACTION // BYTES_PER_VOXEL)


def read_limit(max_voxels: int | None = None) -> int:
    """The most voxels a reader holds for a study of budget ``max_voxels`` (None: the
    Cycles/EEVEE budget of this computer): READ_FACTOR times the budget, and never more than
    memory_limit (a budget larger than the memory does not make room)."""
    budget = int(max_voxels or grid_budget())
    return int(min(max(budget, min(READ_FACTOR * budget, memory_limit())), max(memory_limit(), DEFAULT_BUDGET)))


def check_frame_count(path: str, frames: int, field: str) -> int:
    """Refuse, from the header, more frames than Volumina reads (each frame is a grid in the
    cache and a frame in Blender: a million would take hours of writing)."""
    if int(frames) > MAX_FRAMES:
        raise VolumeReadError(f"'{path}': {field} declares {int(frames)} frames, more than Volumina reads "
                              f"({MAX_FRAMES}); keep the frames you need (e.g. fslroi, or a tool that splits the "
                              "series) and load those")
    return int(frames)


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
        memory = limit >= memory_limit()
        why = (f"what this computer's memory holds for reading ({limit:.3g} voxels, half of its "
               f"{physical_memory() / 2**30:.0f} GiB as float32)" if memory else
               f"what Volumina reads at once ({limit:.3g}, {READ_FACTOR} times the voxel budget)")
        raise VolumeReadError(
            f"'{path}' declares {' x '.join(map(str, dims))} {what} ({count:.3g}), more than {why}; it needs about "
            f"{count * max(itemsize, 4) / 2**30:.1f} GiB" + ("" if memory else
                                                             "; raise --max-voxels if this machine has the memory"))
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
