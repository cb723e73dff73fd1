"""LV geometry of thesis 4.3: wall surfaces as quad meshes over the resampled contours, and
the bull's-eye plot as a flat mesh (base outside, apex at the centre, angle = position
round the wall), with stress bands (4.3.2) for 5D studies.

Surfaces: vertex (s, k) is point k of slice s (the same wall position in every slice,
counter-clockwise from the reference direction), quads join slices s and s + 1; an optional
apex cap closes the last slice with a fan to its centre pushed half a slice spacing on.
Values live on vertices (one per wall point). Bull's-eye: ring s spans radii
(S - s) / S .. (S - s - 1) / S; face (s, k) carries point k of slice s. With L stress
levels every ring (and every surface band) is split into L sub-bands, level l's values in
sub-band l.
"""
from __future__ import annotations

import numpy as np

from ..lazy import lazy_module
from .aha import segments

trimesh = lazy_module("trimesh")

FACING_WALL_DEG = 30.0      # the wall angle a figure or a model page turns towards the viewer (aha.py): the
                            # anterior wall and the septum's front half face the viewer, the septum at left
DOME_HEIGHT = 0.7     # a domed apex reaches this many mean radii of the apical contour beyond it


def apex_dome(points3: np.ndarray, rings: int) -> np.ndarray:
    """(rings, N, 3) rings closing the last contour of (S, N, 3) as a dome: each point moves
    on a quarter ellipse from the contour towards the apex, DOME_HEIGHT mean radii beyond
    the last slice along the slices' direction (the apex lies past the last short-axis
    slice: a flat cut there reads as a missing apex)."""
    last, prev = points3[-1], points3[-2]
    c = last.mean(axis=0)
    axis = c - prev.mean(axis=0)
    axis /= max(np.linalg.norm(axis), 1e-12)
    height = DOME_HEIGHT * float(np.mean(np.linalg.norm(last - c, axis=1)))
    t = (np.arange(1, rings + 1) / (rings + 1) * np.pi / 2)[:, None, None]
    return c + (last - c)[None] * np.cos(t) + axis * height * np.sin(t)


def dome_apex(points3: np.ndarray) -> np.ndarray:
    """The apex point of :func:`apex_dome`."""
    last, prev = points3[-1], points3[-2]
    c = last.mean(axis=0)
    axis = c - prev.mean(axis=0)
    axis /= max(np.linalg.norm(axis), 1e-12)
    return c + axis * DOME_HEIGHT * float(np.mean(np.linalg.norm(last - c, axis=1)))


def wall_mesh(points3: np.ndarray, apex_cap: bool = True, base_cap: bool = False, dome_rings: int = 0):
    """(vertices (S*N [+R*N] [+1] [+1], 3), quad faces (F, 4), caps as triangles written as
    quads with a repeated vertex) from one phase's (S, N, 3) resampled contour points. With
    ``dome_rings`` R the apex cap is a dome of R rings (:func:`apex_dome`) and its tip,
    else a fan to a point half a slice on; the cap's vertices come right after the contour
    points, then the base centre."""
    S, N, _ = points3.shape
    k = np.arange(N)
    if apex_cap and S >= 2 and dome_rings:
        points3 = np.concatenate([points3, apex_dome(points3, dome_rings)])
    rows = len(points3)
    verts = points3.reshape(-1, 3)
    # counter-clockwise contours stacked from base to apex: this corner order faces outwards
    quads = [np.stack([s * N + k, (s + 1) * N + k, (s + 1) * N + (k + 1) % N, s * N + (k + 1) % N], axis=1)
             for s in range(rows - 1)]
    faces = np.concatenate(quads) if quads else np.zeros((0, 4), int)
    S_all = rows
    if apex_cap and S >= 2:
        last = points3[-1]
        if dome_rings:
            apex = dome_apex(points3[:S])
        else:
            step = points3[-1].mean(axis=0) - points3[-2].mean(axis=0)
            apex = last.mean(axis=0) + 0.5 * step
        verts = np.concatenate([verts, apex[None]])
        a = len(verts) - 1
        tris = np.stack([(S_all - 1) * N + (k + 1) % N, (S_all - 1) * N + k, np.full(N, a), np.full(N, a)], axis=1)
        faces = np.concatenate([faces, tris])
    if base_cap and S >= 2:
        verts = np.concatenate([verts, points3[0].mean(axis=0)[None]])
        c = len(verts) - 1
        tris = np.stack([k, (k + 1) % N, np.full(N, c), np.full(N, c)], axis=1)
        faces = np.concatenate([faces, tris])
    if S >= 2:
        # the order above faces outwards when the contours turn counter-clockwise about
        # the direction opposite to the base -> apex progression; otherwise reverse it
        c0 = points3[0].mean(axis=0)
        turn = np.cross(points3[0] - c0, np.roll(points3[0], -1, axis=0) - c0).sum(axis=0)
        if turn @ (points3[-1].mean(axis=0) - c0) > 0:
            faces = faces[:, ::-1]
    return verts, faces


def facing_view(rings: np.ndarray, septum_sign: int, facing_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """(up, toward) unit vectors from a wall's rings (rows, N, 3), base ring first: up the
    slices' normal (the base ring's plane, by SVD) pointing from apex to base, so the base
    rim is seen edge-on whatever way the stack of centres leans; toward the viewer the wall
    at ``facing_deg`` (aha.py's wall angle) of the middle ring, square to up."""
    points = rings.shape[1]
    centres = rings.mean(axis=1)
    up = np.linalg.svd(rings[0] - centres[0])[2][2]
    if up @ (centres[0] - centres[-1]) < 0:
        up = -up
    mid = len(rings) // 2
    k = int(round(facing_deg * septum_sign / 360.0 * points)) % points
    toward = rings[mid, k] - centres[mid]
    toward = toward - up * (toward @ up)
    return up, toward / max(np.linalg.norm(toward), 1e-12)


def to_trimesh(verts: np.ndarray, faces: np.ndarray):
    """The mesh as a triangulated trimesh.Trimesh (normals, checks, STL/PLY/OBJ export)."""
    tris = []
    for f in np.asarray(faces):
        corners = [int(v) for i, v in enumerate(f) if i == 0 or v != f[i - 1]]
        if len(corners) > 1 and corners[-1] == corners[0]:
            corners.pop()
        tris += [[corners[0], corners[i], corners[i + 1]] for i in range(1, len(corners) - 1)]
    return trimesh.Trimesh(vertices=np.asarray(verts, float), faces=np.array(tris), process=False)


PLOT_REFERENCE_DEG = 120.0    # the standard bull's-eye: anterior (segment 1) at the top, septum left


def plot_angle(theta, septum_sign: int = 1):
    """Plot angle (radians, counter-clockwise from +x, as the bull's-eye is seen) of wall
    angle ``theta`` (radians from the reference, counter-clockwise in the slice plane):
    the reference (the anterior RV insertion) at 120 degrees and the septum towards 180,
    whichever way the slices turn (AHA's standard layout)."""
    return np.radians(PLOT_REFERENCE_DEG) + septum_sign * np.asarray(theta, float)


AHA_ZONES = 4      # the bull's-eye's rings: basal, mid, apical, the apex (segment 17) at the centre


def slice_bands(slice_rings, radius: float = 1.0) -> np.ndarray:
    """(S, 2) outer and inner radius of each slice on the bull's-eye, base outermost: AHA
    ring g (0 basal, 1 mid, 2 apical, 3 the apex) is the band radius x (1 - g/4) to
    (1 - (g + 1)/4), as AHA draws it, its slices equal parts of it; a ring no slice falls
    in stays empty (nothing was measured there), so every ring's segments have the same
    room for their value and number however few slices it has. Slices whose rings do not
    run from base to apex fall back to equal bands per slice."""
    rings = [int(r) for r in slice_rings]
    S = len(rings)
    if S == 0 or any(b < a for a, b in zip(rings, rings[1:])) or not all(0 <= r < AHA_ZONES for r in rings):
        r = radius * (1 - np.arange(S + 1) / max(S, 1))
        return np.stack([r[:-1], r[1:]], axis=1)
    width = radius / AHA_ZONES
    out = []
    for s, g in enumerate(rings):
        members = [i for i, r in enumerate(rings) if r == g]
        outer = radius - g * width - members.index(s) * width / len(members)
        out.append((outer, outer - width / len(members)))
    return np.asarray(out)


def bullseye_mesh(slices: int, points: int, levels: int = 1, radius: float = 1.0, septum_sign: int = 1,
                  slice_rings=None):
    """(vertices (V, 3) with z = 0, faces (S * L * N, 4) (a band reaching the centre is
    triangles, their last vertex repeated), face slice (F,), face level (F,), face point
    (F,)): base slice outermost, apex at the centre, point k at :func:`plot_angle` of
    2 pi k / N; each slice's band by its AHA ring (:func:`slice_bands`) when
    ``slice_rings`` is given, else equal bands down to the centre. With ``levels`` each
    slice's band is split into one sub-band per stress level."""
    bands = (slice_bands(slice_rings, radius) if slice_rings is not None else
             np.stack([radius * (1 - np.arange(slices) / slices), radius * (1 - np.arange(1, slices + 1) / slices)], 1))
    ang = plot_angle(2 * np.pi * (np.arange(points) - 0.5) / points, septum_sign)   # face k centred on its angle
    k = np.arange(points)
    verts, faces, fs, fl, fk = [], [], [], [], []
    count = 0
    for s in range(slices):
        edges = np.linspace(bands[s, 0], bands[s, 1], levels + 1)
        for lv in range(levels):
            ro, ri = edges[lv], edges[lv + 1]
            outer = np.stack([ro * np.cos(ang), ro * np.sin(ang), np.zeros(points)], axis=1)
            if ri <= 1e-12:                          # a band reaching the centre: triangles to it
                verts += [outer, [[0.0, 0.0, 0.0]]]
                tip = np.full(points, count + points)
                faces.append(np.stack([count + k, count + (k + 1) % points, tip, tip], axis=1))
                count += points + 1
            else:
                inner = np.stack([ri * np.cos(ang), ri * np.sin(ang), np.zeros(points)], axis=1)
                verts += [outer, inner]
                a, b = count, count + points
                faces.append(np.stack([a + k, a + (k + 1) % points, b + (k + 1) % points, b + k], axis=1))
                count += 2 * points
            fs.append(np.full(points, s))
            fl.append(np.full(points, lv))
            fk.append(k)
    return (np.concatenate(verts).astype(float), np.concatenate(faces), np.concatenate(fs), np.concatenate(fl),
            np.concatenate(fk))


def banded_wall_mesh(points3_by_level: np.ndarray):
    """Stress bands on the surface: (L, S, N, 3) one phase per level -> vertices, quads and
    each face's level, slice and point: between slices s and s + 1 the band is split into L
    sub-bands (positions of level 0 interpolated), sub-band l showing level l."""
    L, S, N, _ = points3_by_level.shape
    base = points3_by_level[0]
    rows = []
    for s in range(S - 1):
        for j in range(L):
            rows.append(base[s] + (base[s + 1] - base[s]) * (j / L))
    rows.append(base[-1])
    verts = np.concatenate(rows)
    k = np.arange(N)
    faces, fl, fs, fk = [], [], [], []
    for r in range(len(rows) - 1):
        a, b = r * N, (r + 1) * N
        faces.append(np.stack([a + k, a + (k + 1) % N, b + (k + 1) % N, b + k], axis=1))
        fs.append(np.full(N, r // L))
        fl.append(np.full(N, r % L))
        fk.append(k)
    return verts, np.concatenate(faces), np.concatenate(fl), np.concatenate(fs), np.concatenate(fk)


def aha_plot_mesh(radius: float = 1.0, samples: int = 16):
    """The AHA 17-segment plot as a flat mesh: rings basal (outer), mid, apical and the apex
    disk (segment 17), 6 + 6 + 4 sectors laid out as core.cardiac.aha numbers them, in the
    standard orientation of :func:`plot_angle` (anterior at the top, septum left). Returns
    (vertices (V, 3), faces (F, 4) with repeated vertices for triangles, face segment (F,)). Each sector is ``samples``
    faces wide so the rings stay round."""
    rings = [(1.0, 0.75, 6, 0), (0.75, 0.5, 6, 6), (0.5, 0.25, 4, 12)]   # outer, inner, count, offset
    verts, faces, seg = [], [], []
    n = samples * 12                            # angular resolution shared by every ring
    ang = plot_angle(2 * np.pi * np.arange(n) / n)
    seg_of = segments(4, n, rings=[0, 1, 2, 3])   # rows: basal, mid, apical, apex
    for ring, (r_out, r_in, _, _) in enumerate(rings):
        base = len(verts)
        for r in (r_out, r_in):
            verts += [(radius * r * np.cos(a), radius * r * np.sin(a), 0.0) for a in ang]
        k = np.arange(n)
        faces += [(base + i, base + (i + 1) % n, base + n + (i + 1) % n, base + n + i) for i in k]
        # a face's segment is its start angle's (faces are bounded by the sector edges)
        seg += list(seg_of[ring, (k + 0) % n] if ring < 2 else seg_of[2, k])
    centre = len(verts)
    verts.append((0.0, 0.0, 0.0))
    base = len(verts)
    verts += [(radius * 0.25 * np.cos(a), radius * 0.25 * np.sin(a), 0.0) for a in ang]
    faces += [(base + i, base + (i + 1) % n, centre, centre) for i in range(n)]
    seg += [17] * n
    return np.array(verts), np.array(faces), np.array(seg)
