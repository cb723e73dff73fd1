"""Putting a segmentation made on a study onto the study's own grid, by geometry: label maps
on another grid (nearest voxel), and planes of labelled pixels (DICOM-SEG frames) wherever
they lie in the study. World positions are LPS mm (core/volume.py)."""
from __future__ import annotations

import math

import numpy as np

from ..errors import VolumeReadError
from ..volume import Volume

GRID_TOL_MM = 1e-3          # two grids this close (every corner) are the same grid


def same_grid(a_index_to_world: np.ndarray, a_shape, volume: Volume) -> bool:
    """Whether a grid of ``a_shape`` placed by ``a_index_to_world`` is the study's."""
    return tuple(a_shape) == volume.shape and np.allclose(a_index_to_world, volume.index_to_world(),
                                                          atol=GRID_TOL_MM)


def resample_labels(ids: np.ndarray, index_to_world: np.ndarray, volume: Volume, what: str) -> tuple[np.ndarray, str]:
    """Label numbers ``ids`` (z, y, x) placed by ``index_to_world`` (4x4, index -> LPS mm),
    on the study's grid: each study voxel takes the label of the nearest ``ids`` voxel (0
    outside it). Returns (uint16 map, a note, '' when the grids are the same). A map that
    misses the study entirely is an error: it belongs to another scan."""
    ids = np.asarray(ids)
    if same_grid(index_to_world, ids.shape, volume):
        return ids.astype(np.uint16, copy=False), ""
    to_ids = np.linalg.inv(index_to_world) @ volume.index_to_world()     # study index -> ids index
    out = np.zeros(volume.shape, np.uint16)
    nz, ny, nx = volume.shape
    yy, xx = np.mgrid[0:ny, 0:nx]
    plane = np.stack([np.zeros_like(yy), yy, xx, np.ones_like(yy)], -1).reshape(-1, 4).astype(np.float64)
    hit = 0
    for z in range(nz):                     # a slice at a time: temporaries of one slice's size
        plane[:, 0] = z
        idx = np.rint(plane @ to_ids.T)[:, :3].astype(np.int64)
        ok = np.all((idx >= 0) & (idx < np.array(ids.shape)), axis=1)
        if ok.any():
            values = np.zeros(len(idx), np.uint16)
            values[ok] = ids[idx[ok, 0], idx[ok, 1], idx[ok, 2]]
            out[z] = values.reshape(ny, nx)
            hit += int(ok.sum())
    if hit == 0:
        raise VolumeReadError(f"{what} lies outside the study (its grid and the study's do not overlap); it "
                              "belongs to another scan")
    return out, (f"{what} is on a grid of {' x '.join(map(str, ids.shape[::-1]))} voxels other than the study's: "
                 "each study voxel takes the label of the nearest of its voxels")


class PlaneWriter:
    """Writes planes of labelled pixels (a DICOM-SEG frame: its first pixel's position, row
    and column directions, pixel spacing) into a study-grid label map, each pixel into the
    study voxel its centre falls in; a plane coarser than the study's pixels is sampled
    finer so it leaves no holes."""

    def __init__(self, volume: Volume):
        self.volume = volume
        self.to_index = np.linalg.inv(volume.index_to_world())
        self.ids = np.zeros(volume.shape, np.uint16)
        self.missed = 0          # labelled pixels outside the study
        self.placed = 0
        self.off_slice = 0       # labelled pixels more than a quarter slice from a study slice
        self.overlap = 0         # voxels a later plane took from another label

    def write(self, mask: np.ndarray, value, position, row_dir, col_dir, spacing) -> None:
        """Set the voxels under the true pixels of ``mask`` (rows, cols) to ``value`` (a
        number, or an array of numbers per pixel for a label-map plane)."""
        rr, cc = np.nonzero(mask)
        if rr.size == 0:
            return
        values = value[rr, cc] if isinstance(value, np.ndarray) else np.full(rr.size, int(value), np.uint16)
        dy, dx = float(spacing[0]), float(spacing[1])
        fine = min(self.volume.spacing[1:])
        k = max(1, math.ceil(max(dy, dx) / fine - 1e-6))            # sub-samples per pixel side
        offsets = (np.arange(k) + 0.5) / k - 0.5
        p, r, c = (np.asarray(v, float) for v in (position, row_dir, col_dir))
        for oy in offsets:
            for ox in offsets:
                world = (p[None] + ((cc + ox) * dx)[:, None] * r[None] + ((rr + oy) * dy)[:, None] * c[None])
                idx = np.c_[world, np.ones(len(world))] @ self.to_index.T
                near = np.rint(idx[:, :3])
                if oy == offsets[0] and ox == offsets[0]:
                    self.off_slice += int(np.count_nonzero(np.abs(idx[:, 0] - near[:, 0]) > 0.25))
                near = near.astype(np.int64)
                ok = np.all((near >= 0) & (near < np.array(self.volume.shape)), axis=1)
                if oy == offsets[0] and ox == offsets[0]:
                    self.missed += int(np.count_nonzero(~ok))
                    self.placed += int(np.count_nonzero(ok))
                z, y, x = near[ok].T
                old = self.ids[z, y, x]
                self.overlap += int(np.count_nonzero((old != 0) & (old != values[ok])))
                self.ids[z, y, x] = values[ok]

    def notes(self, what: str) -> list[str]:
        """What placing the planes had to decide, for the import's notes; an error when
        nothing fell inside the study."""
        if self.placed == 0 and self.missed:
            raise VolumeReadError(f"{what} lies outside the study (none of its labelled pixels falls inside it); it "
                                  "belongs to another scan")
        out = []
        if self.missed:
            out.append(f"{self.missed} labelled pixels of {what} lie outside the study and are left out")
        if self.off_slice:
            out.append(f"{self.off_slice} labelled pixels of {what} lie between the study's slices and are put on "
                       "the nearest one")
        if self.overlap:
            out.append(f"{self.overlap} voxels belong to more than one segment of {what}; the later segment is kept")
        return out
