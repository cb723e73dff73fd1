"""Distance to a triangle mesh (core/distance.distance_to_mesh), against brute force over
every triangle (trimesh's point-triangle closest point) and against an analytic box."""
import numpy as np
import pytest
import trimesh
from trimesh.triangles import closest_point

from volumina.core import distance
from volumina.core.errors import ParameterError
from volumina.core.volume import Volume


def _voxel_centres(vol, idx):
    return np.c_[idx, np.ones(len(idx))] @ vol.index_to_world()[:3].T


def test_sphere_mesh_matches_brute_force_within_half_a_voxel():
    vol = Volume(data=np.zeros((40, 44, 48), np.float32), spacing=(1.5, 1.0, 0.8),
                 origin=(-30.0, -22.0, -19.0))
    c = np.array([-11.0, 1.0, 12.5])
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=12.0)
    d = distance.distance_to_mesh(vol, sphere.vertices + c, sphere.faces)
    rng = np.random.default_rng(0)
    idx = np.argwhere(np.ones(vol.shape, bool))
    idx = idx[rng.choice(len(idx), 2000, replace=False)]
    pts = _voxel_centres(vol, idx)
    best, nearest = np.full(len(pts), np.inf), np.zeros_like(pts)
    for tri in sphere.triangles + c:
        cp = closest_point(np.repeat(tri[None], len(pts), 0), pts)
        dd = np.linalg.norm(pts - cp, axis=1)
        closer = dd < best
        best[closer], nearest[closer] = dd[closer], cp[closer]
    inside = ((pts - nearest) * (nearest - c)).sum(axis=1) < 0       # convex: outward normal
    ref = np.where(inside, -best, best)
    got = d[tuple(idx.T)]
    assert np.all(np.sign(got) == np.sign(ref))
    err = np.abs(got - ref)
    assert err.max() <= 0.5 * min(vol.spacing)          # measured: 0.32 mm, voxels 0.8-1.5 mm
    near = best < 1.5 * max(vol.spacing)                # exact in the band next to the surface
    assert err[near].max() < 1e-4


def test_box_with_large_faces_gives_the_analytic_box_distance():
    vol = Volume(data=np.zeros((30, 30, 30), np.float32), spacing=(1.0, 1.0, 1.0))
    half = np.array([6.0, 9.0, 4.0])
    centre = np.array([14.2, 15.1, 13.7])
    box = trimesh.creation.box(extents=2 * half)             # 12 triangles across the grid
    d = distance.distance_to_mesh(vol, box.vertices + centre, box.faces)
    pts = _voxel_centres(vol, np.argwhere(np.ones(vol.shape, bool))).reshape(*vol.shape, 3)
    q = np.abs(pts - centre) - half
    outside = np.linalg.norm(np.maximum(q, 0), axis=-1)
    ref = outside + np.minimum(q.max(axis=-1), 0)            # signed box distance
    assert np.abs(d - ref).max() <= 0.5
    assert np.sign(d[15, 15, 14]) < 0 < d[0, 0, 0]


def test_unsigned_distance_of_an_open_mesh_and_errors():
    vol = Volume(data=np.zeros((10, 10, 10), np.float32))
    square = np.array([[2.0, 2, 5], [8, 2, 5], [8, 8, 5], [2, 8, 5]])
    faces = np.array([[0, 1, 2], [0, 2, 3]])
    with pytest.raises(ParameterError, match="not closed"):
        distance.distance_to_mesh(vol, square, faces)
    d = distance.distance_to_mesh(vol, square, faces, signed=False)
    world_z = _voxel_centres(vol, np.array([[9, 5, 5]]))[0]   # above the square's middle
    assert d[9, 5, 5] == pytest.approx(np.linalg.norm(world_z - [world_z[0], world_z[1], 5.0]), abs=1e-4)
    with pytest.raises(ParameterError, match="only 4"):
        distance.distance_to_mesh(vol, square, np.array([[0, 1, 7]]), signed=False)
    with pytest.raises(ParameterError, match="NaN"):
        distance.distance_to_mesh(vol, square * np.nan, faces, signed=False)
    with pytest.raises(ParameterError, match="placed in the study"):
        distance.distance_to_mesh(vol, square + 1000.0, faces, signed=False)
