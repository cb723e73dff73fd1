"""Reading triangle meshes (STL, PLY, OBJ, OFF, GLB ...) for distance volumes, with trimesh.
Coordinates are taken as they are, in the study's world millimetres (DICOM LPS)."""
from __future__ import annotations

import os

import numpy as np

from ..errors import VolumeReadError, missing_file
from ..lazy import lazy_module

trimesh = lazy_module("trimesh")


def read_mesh(path: str) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (n, 3) float64 mm, faces (m, 3) int64) of the mesh (or all meshes of a
    scene, concatenated) in ``path``."""
    if os.path.isdir(path):
        raise VolumeReadError(f"'{path}' is a folder; give the mesh file itself (STL, PLY, OBJ)")
    if not os.path.isfile(path):
        raise missing_file(path, "mesh file ")
    try:
        mesh = trimesh.load(path, force="mesh", process=False)
    except Exception as err:  # trimesh raises many types for unreadable files
        raise VolumeReadError(f"'{path}' is not a mesh trimesh can read "
                              f"(STL, PLY, OBJ, OFF, GLB): {err}") from err
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise VolumeReadError(f"'{path}' holds no triangles")
    return np.asarray(mesh.vertices, float), np.asarray(mesh.faces, np.int64)
