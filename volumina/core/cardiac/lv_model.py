"""The color-coded LV as one closed model to print or show on a tablet (thesis 4.3's walls):
the epicardium outside, the endocardium inside (its faces turned to face the cavity), the
two joined at the base by a rim, so the wall is one closed, consistently wound surface
(each wall's apex is closed by its dome); every vertex carries the color of its value as
the figure shows it, and each phase of the cycle is a target shape (glTF morph targets).

Both walls come with the same layout (core/cardiac/geometry.py wall_mesh): ``points``
vertices per ring, the base ring first, so the rim joins vertex k of one base ring to
vertex k of the other."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class LVModel:
    """A closed LV wall: vertices (V, 3) in patient mm, triangles (F, 3) facing outwards,
    linear RGB colors (V, 3), and the phases as targets [(name, (V, 3) mm)] with their
    times in seconds (empty when the study has one phase or phases without contours)."""
    name: str
    vertices: np.ndarray
    faces: np.ndarray
    colors: np.ndarray
    targets: list = field(default_factory=list)
    seconds: list = field(default_factory=list)


def closed_wall(epi_faces: np.ndarray, endo_faces: np.ndarray, n_epi: int, points: int) -> np.ndarray:
    """Triangles of the closed wall over the vertices [epicardium; endocardium] (``n_epi``
    of the first): the epicardium's triangles as they are (facing outwards), the
    endocardium's reversed (facing the cavity, away from the wall's inside), and a rim of
    two triangles per point between the base rings, wound to match the walls."""
    epi = np.asarray(epi_faces, np.int64)
    endo = np.asarray(endo_faces, np.int64)[:, ::-1] + n_epi
    k = np.arange(points)
    k1 = (k + 1) % points
    # the rim traverses each base edge against the wall's own direction of it
    directed = {(int(a), int(b)) for t in epi for a, b in ((t[0], t[1]), (t[1], t[2]), (t[2], t[0]))}
    e0, e1, n0, n1 = k, k1, k + n_epi, k1 + n_epi
    rim = np.concatenate([np.stack([e0, e1, n1], 1), np.stack([e0, n1, n0], 1)])
    if (0, 1 % points) in directed:
        rim = rim[:, ::-1]
    return np.concatenate([epi, endo, rim])


def enclosed_volume(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Signed volume (mm^3) a closed mesh encloses: positive when its faces face outwards."""
    v = np.asarray(vertices, float)[np.asarray(faces)]
    return float(np.einsum("ij,ij->i", v[:, 0], np.cross(v[:, 1], v[:, 2])).sum() / 6.0)


def lv_model(name: str, epi: tuple, endo: tuple, colors: np.ndarray, points: int,
             phases: list | None = None, seconds: list | None = None) -> LVModel:
    """The closed LV of ``epi`` and ``endo`` (vertices (V, 3) mm, triangles), ``colors`` the
    linear RGB of each vertex of both (epicardium first); ``phases`` [(name, epi vertices,
    endo vertices)] its shapes over the cycle, ``seconds`` their times."""
    (ev, ef), (nv, nf) = epi, endo
    vertices = np.concatenate([np.asarray(ev, float), np.asarray(nv, float)])
    faces = closed_wall(ef, nf, len(ev), points)
    if enclosed_volume(vertices, faces) < 0:       # walls wound the other way round: turn all of it
        faces = faces[:, ::-1]
    targets = [(n, np.concatenate([np.asarray(a, float), np.asarray(b, float)])) for n, a, b in (phases or [])]
    return LVModel(name, vertices, faces, np.asarray(colors, float), targets, list(seconds or []))
