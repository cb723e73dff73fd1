"""Reference ray caster: the volume rendering integral in NumPy (thesis 2.2.2, 2.4.2).

Each pixel's ray (core.camera) is clipped to the volume's cell box (voxel centres at whole
indices, the box from -0.5 to n - 0.5 on each axis) and sampled at the midpoints of equal
segments of ``step_voxels`` times the finest spacing; the last segment is shorter and is
weighted by its own length, so a constant medium is integrated exactly, in every model, at
any step. Transfer functions
give opacity per millimetre, as everywhere in Volumina (core.transfer.extinction):

    sigma = -ln(1 - alpha) * opacity_scale,   a = 1 - exp(-sigma * segment)   (opacity
                                                                             correction)

and samples are composited front to back (Eq. 2.16): C += (1 - A) a c, A += (1 - A) a, with
the background radiance ``background`` behind the volume (the I0 of Eq. 2.15). Optical models
(2.2.1.2): 'absorption' (background attenuated only), 'emission' (C += c sigma ds: Eq. 2.13
with nothing absorbed, so the emission per mm c sigma is integrated exactly),
'emission-absorption', and 'shaded' (emission-absorption whose colors are lit by a
directional light with gradient normals, Blinn-Phong, no shadows).

Early ray termination (a ray stops once its transmittance falls below
``early_termination``; the image changes by at most that fraction of the brightest
remaining radiance) and empty-space skipping (blocks of 8^3 voxels whose values, widened by
the reconstruction's reach, map to zero opacity are never reconstructed: exact) change the
work, not the image. Reconstruction: 'trilinear', 'bspline' (tricubic B-spline, 64 taps,
approximating) and 'nearest' (always used for labels). Work is done in chunks of
``CHUNK_SAMPLES`` samples (at most ``CHUNK_STEPS`` per ray); memory is a few arrays of that size plus the fields used.

The settings a cast takes (model, classification, step, ...) are core/cast_settings.py's
CastSettings, shared with the GPU caster; classification is core/classifier.py, empty-space
skipping core/empty_space.py.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from . import fields as field_math
from .camera import Camera, check_image_size
from .cast_settings import MAX_OPACITY, CastSettings, Preclassified, Shading, check_sources, outline_mdot
from .classifier import Classifier, world_gradient
from .empty_space import BLOCK
from .errors import ParameterError
from .volume import Volume

CHUNK_SAMPLES = 1 << 18
CHUNK_STEPS = 16              # steps per ray per chunk: how often early termination is checked


@dataclass
class RenderResult:
    """A ray-cast image with the work it took (and optionally per-voxel visibility)."""
    image: np.ndarray          # (height, width, 4) float32: RGB reaching the eye, A = 1 - T
    positions: int             # sample positions inside the volume along all rays
    samples: int               # of those, the ones reconstructed and classified
    visibility: np.ndarray | None = None   # (z, y, x) mean a (1 - A) of the samples per voxel


# --- geometry ---------------------------------------------------------------------------

def _to_index(volume: Volume, origins, dirs):
    m = volume.index_to_world()
    inv = np.linalg.inv(m)
    o = origins @ inv[:3, :3].T + inv[:3, 3]
    d = dirs @ inv[:3, :3].T          # index units per mm along the (unit) world ray
    return o, d


def _box_hits(o, d, shape):
    lo, hi = -0.5, np.asarray(shape, float) - 0.5
    zero = d == 0
    with np.errstate(divide="ignore", invalid="ignore"):
        t0, t1 = (lo - o) / d, (hi - o) / d
    inside = (o >= lo) & (o <= hi)
    tmin = np.where(zero, np.where(inside, -np.inf, np.inf), np.minimum(t0, t1))
    tmax = np.where(zero, np.where(inside, np.inf, -np.inf), np.maximum(t0, t1))
    return tmin.max(axis=1), tmax.min(axis=1)


# --- reconstruction ---------------------------------------------------------------------

def _axis_taps(p, n, filter):
    """[(index, weight or None)] along one axis for index coordinates ``p``."""
    p = np.clip(p, 0.0, n - 1)
    if filter == "nearest":
        return [(np.rint(p).astype(np.intp), None)]
    if filter == "trilinear":
        i0 = np.minimum(np.floor(p), max(n - 2, 0)).astype(np.intp)
        f = (p - i0).astype(np.float32)
        return [(i0, 1.0 - f), (np.minimum(i0 + 1, n - 1), f)]
    i = np.floor(p)
    f = (p - i).astype(np.float32)
    i = i.astype(np.intp)
    f2, f3 = f * f, f * f * f
    w = ((1 - f) ** 3 / 6, (3 * f3 - 6 * f2 + 4) / 6, (-3 * f3 + 3 * f2 + 3 * f + 1) / 6, f3 / 6)
    return [(np.clip(i + k - 1, 0, n - 1), w[k]) for k in range(4)]


def _sample(flat_arrays, pos, shape, filter):
    """Reconstruct each flattened (z, y, x) array at index positions ``pos`` (m, 3)."""
    taps = [_axis_taps(pos[:, a], shape[a], filter) for a in range(3)]
    sy, sz = shape[2], shape[1] * shape[2]
    out = [np.zeros(len(pos), np.float32) for _ in flat_arrays]
    for (iz, wz), (iy, wy), (ix, wx) in itertools.product(*taps):
        idx = iz * sz + iy * sy + ix
        ws = [w for w in (wz, wy, wx) if w is not None]
        w = ws[0] * ws[1] * ws[2] if len(ws) == 3 else None
        for a, o in zip(flat_arrays, out):
            v = a.take(idx)
            o += v if w is None else w * v
    return out


# --- the ray caster ---------------------------------------------------------------------

def ray_segments(volume: Volume, camera: Camera, width: int, height: int):
    """Per ray (height * width): world origin and direction, index-space origin and
    direction (per mm), and the entry/exit distances (mm); raises when the camera is inside
    the volume or sees none of it."""
    origins, dirs = camera.rays(width, height)
    o, d = _to_index(volume, origins, dirs)
    t_in, t_out = _box_hits(o, d, volume.shape)
    hit = t_out > np.maximum(t_in, 0.0)
    if np.any(hit & (t_in < 0)):
        raise ParameterError("the camera is inside the volume (its rays start within the study); "
                             "move it back or use a larger distance")
    if not np.any(hit):
        raise ParameterError("no camera ray meets the volume: it is behind the camera or outside "
                             "its view; aim the camera at the study")
    return origins, dirs, o, d, t_in, t_out, hit


def render(volume: Volume, camera: Camera, width: int, height: int, *, tf=None, tree=None, fields=None,
           preclassified: Preclassified | None = None, visibility: bool = False,
           settings: CastSettings | None = None, **options) -> RenderResult:
    """Ray cast ``volume`` seen by ``camera`` into a (height, width, 4) image.

    ``tf`` (TransferFunction1D on the data), ``tree`` (core.transfer_tree, its fields in
    ``fields`` by name, labels from the study) or ``preclassified`` (colors and opacities
    per voxel, interpolated as pre-classification); ``fields`` may also hold 'gradient'
    ((3, z, y, x), world components) and 'curvature' (1/mm) for shading and outlines,
    else they are computed here. How: ``settings`` (a CastSettings) with ``options`` (its
    field names: model=, step_voxels=, ...) changed. ``visibility=True`` also returns the
    mean per-sample visibility a (1 - A) of the samples falling in each voxel (nearest voxel)."""
    s = CastSettings.of(settings, **options)
    check_sources(volume, tf, tree, preclassified)
    check_image_size(width, height)
    cls = Classifier(volume, tf, tree, fields, s.classification, s.lut_size, preclassified)
    reader = _SampleReader(volume, cls, fields, s)
    origins, dirs, o, d, t_in, t_out, hit = ray_segments(volume, camera, width, height)
    ds = float(s.step_voxels) * float(min(volume.spacing))
    n_steps = np.where(hit, np.ceil((t_out - t_in) / ds - 1e-9), 0).astype(np.int64)
    n_steps[hit] = np.maximum(n_steps[hit], 1)
    acc = _Composite(len(hit), s.model, volume.shape if visibility else None)
    k0 = 0
    while True:
        live = hit & (k0 < n_steps)
        if s.early_termination is not None and s.model != "emission":
            live &= acc.trans >= s.early_termination
        rays = np.nonzero(live)[0]
        if rays.size == 0:
            break
        kk = max(1, min(CHUNK_STEPS, CHUNK_SAMPLES // rays.size))
        k = k0 + np.arange(kk)
        start = t_in[rays, None] + k[None, :] * ds
        seg = np.clip(t_out[rays, None] - start, 0.0, ds)
        valid = (k[None, :] < n_steps[rays, None]) & (seg > 0)
        pos = o[rays, None, :] + (start + 0.5 * seg)[..., None] * d[rays, None, :]
        a_chunk, c_chunk = reader.chunk(pos.reshape(-1, 3), valid.ravel(), seg.ravel(), dirs[np.repeat(rays, kk)])
        acc.add(rays, a_chunk.reshape(valid.shape), c_chunk.reshape(*valid.shape, 3), pos, valid)
        k0 += kk
    image = acc.image(s.background).reshape(height, width, 4).astype(np.float32)
    return RenderResult(image=image, positions=reader.positions, samples=reader.samples,
                        visibility=acc.visibility() if visibility else None)


class _SampleReader:
    """The arrays a cast reconstructs (the classifier's, plus the gradient and curvature
    shading and outlines need) and, per chunk of sample positions, their opacity (a =
    1 - exp(-sigma ds), or sigma ds for emission only) and color; it counts the positions
    inside the volume and the samples classified (those outside empty blocks)."""

    def __init__(self, volume: Volume, cls: Classifier, fields, s: CastSettings):
        self.cls, self.s, self.shape = cls, s, volume.shape
        self.shading = (s.shading or Shading()) if s.model == "shaded" else None
        extra, extra_names = [], []
        if s.model == "shaded" or s.outline is not None:
            g = world_gradient(volume, fields)
            extra += [np.ascontiguousarray(g[i]).ravel() for i in range(3)]
            extra_names += ["gx", "gy", "gz"]
        if s.outline is not None:
            k = fields["curvature"] if fields and "curvature" in fields else \
                field_math.curvature(volume.frame(0), volume.spacing)
            extra.append(np.ascontiguousarray(k, np.float32).ravel())
            extra_names.append("k")
        self.lit = bool(extra_names)
        self.arrays = [np.ascontiguousarray(a).ravel() for a in cls.arrays] + extra
        self.names = cls.names + extra_names
        self.labels = [(n, np.ascontiguousarray(a).ravel()) for n, a in cls.labels]
        self.blocks = cls.visible_blocks(self.shape, BLOCK) if s.skip_empty else None
        self.positions = self.samples = 0

    def chunk(self, pos, valid, seg, view_dirs):
        """(a, color) per slot of the chunk (zero where ``valid`` is False or the block is
        empty); ``view_dirs`` the world direction of each slot's ray."""
        shape, s = self.shape, self.s
        p = pos[valid]
        self.positions += len(p)
        take = np.ones(len(p), bool)
        if self.blocks is not None:
            b = [np.clip(p[:, a], 0, shape[a] - 1).astype(np.intp) // BLOCK for a in range(3)]
            take = self.blocks[b[0], b[1], b[2]]
        q = p[take]
        self.samples += len(q)
        a_chunk = np.zeros(valid.size, np.float64)
        c_chunk = np.zeros((valid.size, 3), np.float64)
        if len(q):
            vals = dict(zip(self.names, _sample(self.arrays, q, shape, s.filter)))
            for n, lab in self.labels:
                vals[n] = _sample([lab], q, shape, "nearest")[0]
            rgb, alpha = self.cls.classify(vals)
            rgb = np.asarray(rgb, np.float32)
            slot = np.nonzero(valid)[0][take]
            if self.lit:
                rgb = _light_and_outline(rgb, vals, view_dirs[slot].astype(np.float32), self.shading, s.outline)
            sigma = -np.log1p(-np.minimum(np.asarray(alpha, np.float64), MAX_OPACITY)) * s.opacity_scale
            tau = sigma * seg[slot]
            # emission only is Eq. 2.13 with k = 0: emission per mm (c sigma) times the segment,
            # exact at any step; the other models take a = 1 - exp(-sigma ds)
            a_chunk[slot] = tau if s.model == "emission" else -np.expm1(-tau)
            c_chunk[slot] = rgb
        return a_chunk, c_chunk


class _Composite:
    """Front-to-back compositing (Eq. 2.16) of every ray's radiance and transmittance, and
    the per-voxel visibility when ``shape`` is given."""

    def __init__(self, n_rays: int, model: str, shape=None):
        self.model, self.shape = model, shape
        self.color = np.zeros((n_rays, 3), np.float64)
        self.trans = np.ones(n_rays, np.float64)
        self.vis_index, self.vis_value = [], []

    def add(self, rays, a, c, pos, valid):
        """One chunk: (rays, steps) opacities ``a`` and colors ``c``, in ray order."""
        if self.model == "emission":
            self.color[rays] += np.einsum("rk,rkc->rc", a, c)
            return
        keep = np.cumprod(1.0 - a, axis=1)
        before = self.trans[rays, None] * np.concatenate([np.ones((len(rays), 1)), keep[:, :-1]], axis=1)
        if self.model != "absorption":
            self.color[rays] += np.einsum("rk,rkc->rc", before * a, c)
        if self.shape is not None:
            flat = valid.ravel()
            self.vis_index.append(_nearest_voxel(pos.reshape(-1, 3)[flat], self.shape))
            self.vis_value.append((before * a).ravel()[flat])
        self.trans[rays] *= keep[:, -1]

    def image(self, background):
        """(rays, 4): RGB reaching the eye over ``background``, A = 1 - T (0 for emission)."""
        bg = np.asarray(background, np.float64).reshape(3)
        if self.model == "absorption":
            rgb = self.trans[:, None] * bg
        elif self.model == "emission":
            rgb = self.color + bg
        else:
            rgb = self.color + self.trans[:, None] * bg
        alpha = np.zeros(len(self.trans)) if self.model == "emission" else 1.0 - self.trans
        return np.concatenate([rgb, alpha[:, None]], axis=1)

    def visibility(self):
        return _splat(self.vis_index, self.vis_value, self.shape)


def _light_and_outline(rgb, vals, view, shading, outline):
    g = np.stack([vals["gx"], vals["gy"], vals["gz"]], axis=1)
    length = np.linalg.norm(g, axis=1)
    has_normal = length > 1e-12
    n = g / np.maximum(length, 1e-12)[:, None]
    vn = np.abs(np.einsum("ij,ij->i", n, view))
    if shading is not None:
        light = -view if shading.light is None else np.broadcast_to(
            np.asarray(shading.light, np.float32) / np.linalg.norm(shading.light), view.shape)
        half = light - view
        half /= np.maximum(np.linalg.norm(half, axis=1), 1e-12)[:, None]
        diffuse = np.abs(np.einsum("ij,ij->i", n, light))
        spec = np.abs(np.einsum("ij,ij->i", n, half)) ** shading.shininess
        lit = rgb * (shading.ambient + shading.diffuse * diffuse)[:, None] + (shading.specular * spec)[:, None]
        rgb = np.where(has_normal[:, None], lit, rgb).astype(np.float32)
    if outline is not None:
        mdot = outline_mdot(vals["k"], outline.thickness_mm)
        on = has_normal & (vn < mdot)
        oc = np.asarray(outline.color, np.float32)
        if outline.mode == "sharp":
            rgb = np.where(on[:, None], oc, rgb)
        else:
            t = np.where(on, vn / np.maximum(mdot, 1e-12), 1.0)[:, None]
            rgb = oc + (rgb - oc) * t
    return rgb


def _nearest_voxel(p, shape):
    i = [np.clip(np.rint(p[:, a]), 0, shape[a] - 1).astype(np.intp) for a in range(3)]
    return (i[0] * shape[1] + i[1]) * shape[2] + i[2]


def _splat(index, value, shape):
    n = int(np.prod(shape))
    if not index:
        return np.zeros(shape, np.float32)
    idx = np.concatenate(index)
    total = np.bincount(idx, weights=np.concatenate(value), minlength=n)
    count = np.bincount(idx, minlength=n)
    out = np.divide(total, count, out=np.zeros(n), where=count > 0)
    return out.reshape(shape).astype(np.float32)
