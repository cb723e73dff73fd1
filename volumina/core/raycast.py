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
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from . import fields as F
from . import transfer_tree as tt
from .camera import Camera, check_image_size
from .errors import ParameterError
from .transfer import TransferFunction1D
from .vocabulary import Term, Vocabulary
from .volume import Volume

MODELS = Vocabulary("optical model", [
    Term("emission-absorption", "Emission-absorption", "Glowing, absorbing medium (thesis 2.2.1.2)"),
    Term("absorption", "Absorption", "Background light attenuated only (an X-ray-like image)"),
    Term("emission", "Emission", "Glow only, nothing absorbed"),
    Term("shaded", "Shaded", "Emission-absorption lit by a light with gradient normals (Blinn-Phong)"),
])
RECONSTRUCTIONS = ("trilinear", "bspline", "nearest")   # how samples are interpolated
CLASSIFICATIONS = ("post", "pre")
OUTLINE_MODES = ("sharp", "smooth")
CHUNK_SAMPLES = 1 << 18
CHUNK_STEPS = 16              # steps per ray per chunk: how often early termination is checked
BLOCK = 8
# Look-up tables of Volumina's ray casters: linearly interpolated (as a GPU texture filters),
# 4096 entries over the data's range. (The Cycles/EEVEE material has its own size, nearest
# texel: shaders/volume_material.MATERIAL_LUT_SIZE.)
RAYCAST_LUT_SIZE = 4096
MAX_OPACITY = 1.0 - 1e-4      # as the Blender material: opaque, never infinite extinction


@dataclass(frozen=True)
class Shading:
    """Blinn-Phong with the normalised gradient as normal (two-sided); ``light`` is the world
    direction towards a directional light (None: a headlight, from the camera)."""
    ambient: float = 0.1
    diffuse: float = 0.9
    specular: float = 0.2
    shininess: float = 20.0
    light: tuple | None = None


@dataclass(frozen=True)
class Outline:
    """Outlines of Eq. 3.12: a sample is on the outline where |v . n| < mDot with
    mDot = sqrt(T k (2 - T k)), k the curvature (1/mm) clamped to [0, 1/T], T in mm.
    'sharp' replaces the color by ``color``; 'smooth' blends towards it as |v . n| -> 0."""
    thickness_mm: float
    mode: str = "smooth"
    color: tuple = (0.0, 0.0, 0.0)

    def __post_init__(self):
        if not (np.isfinite(self.thickness_mm) and self.thickness_mm > 0):
            raise ParameterError("the outline thickness T must be a positive number of millimetres")
        if self.mode not in OUTLINE_MODES:
            raise ParameterError(f"unknown outline mode '{self.mode}'; use 'sharp' or 'smooth'")


@dataclass(frozen=True)
class Preclassified:
    """Colors and opacities already assigned per voxel (pre-classification, 3.1.1), e.g. the
    'pre_color' / 'pre_sigma' grids Blender renders: color (z, y, x, 3) in [0, 1] and
    opacity per mm (z, y, x)."""
    color: np.ndarray
    opacity: np.ndarray

    @classmethod
    def from_extinction(cls, color, sigma_per_mm) -> Preclassified:
        """From an extinction grid (1/mm): opacity per mm = 1 - exp(-sigma)."""
        return cls(np.asarray(color, np.float32), (-np.expm1(-np.asarray(sigma_per_mm, np.float64))).astype(np.float32))


@dataclass
class RenderResult:
    """A ray-cast image with the work it took (and optionally per-voxel visibility)."""
    image: np.ndarray          # (height, width, 4) float32: RGB reaching the eye, A = 1 - T
    positions: int             # sample positions inside the volume along all rays
    samples: int               # of those, the ones reconstructed and classified
    visibility: np.ndarray | None = None   # (z, y, x) mean a (1 - A) of the samples per voxel


def outline_mdot(curvature, thickness_mm):
    """mDot of Eq. 3.12 with k clamped to [0, 1/T]."""
    tk = np.clip(np.asarray(curvature, np.float32) * np.float32(thickness_mm), 0.0, 1.0)
    return np.sqrt(tk * (2.0 - tk))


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


# --- classification ---------------------------------------------------------------------

def lut_lookup(lut, domain, values):
    """Linear interpolation in an (n, 4) table over ``domain`` (what the GPU's 1D texture
    does), values clamped to the domain."""
    n = len(lut)
    x = np.clip((values - domain[0]) * np.float32((n - 1) / (domain[1] - domain[0])), 0, n - 1)
    i = np.minimum(x.astype(np.intp), n - 2)
    f = (x - i)[:, None]
    return lut[i] * (1 - f) + lut[i + 1] * f


def value_domain(data):
    """(min, max) of an array, widened to a non-empty interval: the look-up tables' domain."""
    lo, hi = float(data.min()), float(data.max())
    return (lo, hi if hi > lo else lo + 1.0)


class Classifier:
    """What to reconstruct at each sample and how to turn it into (color, opacity per mm),
    plus the per-block test for empty-space skipping."""

    def __init__(self, volume, tf, tree, fields, classification, lut_size, pre=None):
        data = volume.frame(0)
        self.labels = []            # (name, flat uint8) reconstructed with 'nearest'
        self.block_source = None    # (array, lut opacity, domain) or (alpha array, None, None)
        if pre is not None:
            color, alpha = np.asarray(pre.color, np.float32), np.asarray(pre.opacity, np.float32)
            if color.shape != (*data.shape, 3) or alpha.shape != data.shape:
                raise ParameterError(f"pre-classified colors {color.shape} and opacities {alpha.shape} "
                                     f"must match the volume {data.shape} (+3 color channels)")
            self.arrays = [np.ascontiguousarray(color[..., c] * alpha) for c in range(3)] + [alpha]
            self.names, self.kind = ["r", "g", "b", "a"], "pre"
            self.block_source = (alpha, None, None)
        elif classification == "post" and tf is not None:
            self.domain = value_domain(data)
            self.lut = tf.lut(lut_size, self.domain)
            self.arrays, self.names = [data], ["scalar"]
            self.block_source = (data, self.lut[:, 3], self.domain)
            self.kind = "lut"
        elif classification == "post":
            names = sorted(tt.fields_used(tree))
            self.tree, self.kind = tree, "tree"
            self.arrays, self.names = [], []
            for name in names:
                if tt.is_label_field(name):
                    self.labels.append((name, label_mask(volume, name)))
                else:
                    self.arrays.append(field_array(volume, fields, name))
                    self.names.append(name)
        else:   # pre-classification: RGBA per voxel, opacity-weighted colors interpolated
            if tf is not None:
                rgba = tf.lut(lut_size, value_domain(data))
                x = data.astype(np.float32)
                rgba = lut_lookup(rgba, value_domain(data), x.ravel()).reshape(*data.shape, 4)
                color, alpha = rgba[..., :3], rgba[..., 3]
            else:
                f = {n: field_array(volume, fields, n) for n in tt.fields_used(tree)}
                color, alpha = tt.evaluate(tree, f)
            alpha = alpha.astype(np.float32)
            self.arrays = [np.ascontiguousarray(color[..., c] * alpha) for c in range(3)] + [alpha]
            self.names, self.kind = ["r", "g", "b", "a"], "pre"
            self.block_source = (alpha, None, None)

    def classify(self, values: dict):
        """(color (m, 3), opacity per mm (m,)) of the reconstructed sample values."""
        if self.kind == "lut":
            rgba = lut_lookup(self.lut, self.domain, values["scalar"])
            return rgba[:, :3], rgba[:, 3]
        if self.kind == "pre":
            a = values["a"]
            rgb = np.stack([values[c] for c in "rgb"], axis=1) / np.maximum(a, 1e-12)[:, None]
            return np.clip(rgb, 0.0, None), a
        return tt.evaluate(self.tree, values)

    def visible_blocks(self, shape, block):
        """(nbz, nby, nbx) bool: may a sample in this block have non-zero opacity? None when
        the transfer function cannot be bounded per block (trees)."""
        if self.block_source is None:
            return None
        arr, lut_a, domain = self.block_source
        lo, hi = block_bounds(arr, block)
        if lut_a is None:
            return hi > 0
        return visible_blocks(lo, hi, lut_a, domain)


def visible_blocks(lo, hi, lut_alpha, domain) -> np.ndarray:
    """The empty-space test: may a block whose values span [lo, hi] (per block, from
    :func:`block_bounds`) have a sample with non-zero opacity under the look-up table's
    opacities ``lut_alpha`` over ``domain``? Exact for linearly interpolated tables."""
    n = len(lut_alpha)
    scale = (n - 1) / (domain[1] - domain[0])
    i0 = np.clip(np.floor((lo - domain[0]) * scale), 0, n - 1).astype(np.intp)
    i1 = np.clip(np.ceil((hi - domain[0]) * scale), 0, n - 1).astype(np.intp)
    nonzero = np.concatenate([[0], np.cumsum(lut_alpha > 0)])
    return nonzero[i1 + 1] - nonzero[i0] > 0


def empty_reach(visible: np.ndarray, signs=(1, 1, 1)) -> np.ndarray:
    """For empty-space skipping in long jumps, along rays heading into the octant ``signs``
    (+1 or -1 per axis, (z, y, x)): per block, the edge (in blocks) of the largest cube of
    empty blocks that has the block at a corner and extends from it by ``signs``, 0 for a
    visible block (int32; the grid's size plus one where nothing visible lies ahead). A ray
    in an empty block of that octant may jump to where it leaves the cube: every block it
    crosses is empty. This is the anisotropic Chebyshev distance of Deakin and Knackstedt
    (Computational Visual Media, 2020): a cube centred on the block (the plain Chebyshev
    distance) is cut short by whatever lies beside or behind the ray, this one only by what
    lies ahead (measured: 15-20 % more images per second on the CT head's front view). A ray
    parallel to an axis may use either sign along it."""
    visible = np.asarray(visible, bool)
    if len(signs) != 3 or any(s not in (1, -1) for s in signs):
        raise ValueError(f"signs must be three of +1 or -1, got {signs}")
    none = max(visible.shape) + 1
    reach = np.zeros(visible.shape, np.int32)
    grown = visible.copy()     # after k rounds: the blocks whose cube of edge k + 1 holds a visible one
    count = int(grown.sum())
    for _ in range(1, none):
        if count == grown.size:
            break
        reach += ~grown
        for axis, sign in enumerate(signs):     # one round: the block ahead along each axis
            ahead, here = [slice(None)] * 3, [slice(None)] * 3
            forward, back = slice(1, None), slice(None, -1)
            ahead[axis], here[axis] = (forward, back) if sign > 0 else (back, forward)
            grown[tuple(here)] |= grown[tuple(ahead)]
        new = int(grown.sum())
        if new == count:          # nothing more is reached: nothing visible lies ahead of the rest
            break
        count = new
    reach[~grown] = none
    return reach


def label_mask(volume: Volume, name: str) -> np.ndarray:
    """The study's mask for field 'label:<key>', or a clear error naming the labels it has."""
    if name == tt.LABELS_FIELD:
        if volume.atlas is None:
            raise ParameterError("the transfer function colors the atlas's structures ('labels'), but the "
                                 "study has no label map; import it with one")
        return volume.atlas.index_map()
    return volume.label_mask(name[6:])


def field_array(volume: Volume, fields, name: str) -> np.ndarray:
    """The (z, y, x) array a transfer function reads as field ``name``: the data for
    'scalar', the study's mask for 'label:<key>', else ``fields[name]`` (checked)."""
    data = volume.frame(0)
    if name == "scalar":
        return data
    if tt.is_label_field(name):
        return label_mask(volume, name)
    if not fields or name not in fields:
        raise ParameterError(f"the transfer function needs the '{name}' field; compute it first "
                             f"(core.derived.compute_fields) and pass it in fields=")
    arr = np.asarray(fields[name])
    if arr.shape != data.shape:
        raise ParameterError(f"field '{name}' has shape {arr.shape}, the volume {tuple(data.shape)}")
    return arr


def block_bounds(arr, b):
    """Per-block (edge ``b`` voxels) min and max, widened by the neighbouring blocks (a sample's taps reach up
    to two voxels beyond its own block)."""
    pad = [(0, (-n) % b) for n in arr.shape]
    p = np.pad(arr, pad, mode="edge")
    r = p.reshape(p.shape[0] // b, b, p.shape[1] // b, b, p.shape[2] // b, b)
    lo, hi = r.min(axis=(1, 3, 5)).astype(np.float64), r.max(axis=(1, 3, 5)).astype(np.float64)
    return _grow(lo, np.minimum), _grow(hi, np.maximum)


def trilinear_block_bounds(arr, b):
    """Per-block (edge ``b`` voxels) min and max of the voxels a trilinear sample whose
    (clamped) position lies in the block can read: the block and the next voxel along each
    axis. Tighter than :func:`block_bounds` (whose whole neighbouring blocks also cover the
    reference's cubic B-spline): for the GPU caster, which filters trilinearly only."""
    lo = hi = np.asarray(arr)
    for axis in range(3):       # each voxel with its next one along the axis (itself at the end)
        nxt = [slice(None)] * 3
        nxt[axis] = np.r_[1:lo.shape[axis], lo.shape[axis] - 1]
        lo, hi = np.minimum(lo, lo[tuple(nxt)]), np.maximum(hi, hi[tuple(nxt)])
    pad = [(0, (-n) % b) for n in lo.shape]
    out = []
    for a, reduce in ((lo, np.min), (hi, np.max)):
        p = np.pad(a, pad, mode="edge")
        r = p.reshape(p.shape[0] // b, b, p.shape[1] // b, b, p.shape[2] // b, b)
        out.append(reduce(r, axis=(1, 3, 5)).astype(np.float64))
    return out[0], out[1]


def _grow(a, op):
    p = np.pad(a, 1, mode="edge")
    out = a.copy()
    for dz, dy, dx in itertools.product(range(3), repeat=3):
        out = op(out, p[dz:dz + a.shape[0], dy:dy + a.shape[1], dx:dx + a.shape[2]])
    return out


def world_gradient(volume: Volume, fields, out=None) -> np.ndarray:
    """Gradient (3, z, y, x) of the data with world (x, y, z) components (covector map),
    into ``out`` when given (a float32 (3, z, y, x) view); the axes turned slab by slab in
    place, so memory is the output and a slab."""
    if fields and "gradient" in fields:
        g = np.asarray(fields["gradient"], np.float32)
        if out is None:
            return g
        out[...] = g
        return out
    g = F.gradient(volume.frame(0), volume.spacing, "central", "mm", out=out)
    m = np.linalg.inv(np.asarray(volume.direction, float)).T.astype(np.float32)
    if not np.allclose(m, np.eye(3), atol=0, rtol=0):
        for z0 in range(0, g.shape[1], 16):
            g[:, z0:z0 + 16] = np.einsum("ij,j...->i...", m, g[:, z0:z0 + 16])
    return g


# --- the ray caster ---------------------------------------------------------------------

def check_arguments(volume, tf, tree, step_voxels, model, filter, classification, opacity_scale, pre=None):
    """Refuse impossible render arguments with a message saying which and why."""
    if sum(x is not None for x in (tf, tree, pre)) != 1:
        raise ParameterError("give exactly one of a 1D transfer function (tf=), a tree (tree=) or "
                             "pre-classified colors (preclassified=)")
    if tf is not None and not isinstance(tf, TransferFunction1D):
        raise ParameterError("tf must be a TransferFunction1D")
    if tree is not None:
        tt.validate(tree)
    if not (np.isfinite(step_voxels) and step_voxels > 0):
        raise ParameterError(f"the step size must be a positive number of voxels, got {step_voxels}")
    if model not in MODELS:
        raise ParameterError(f"unknown optical model '{model}'; choose {', '.join(MODELS)}")
    if filter not in RECONSTRUCTIONS:
        raise ParameterError(f"unknown reconstruction '{filter}'; choose {', '.join(RECONSTRUCTIONS)}")
    if classification not in CLASSIFICATIONS:
        raise ParameterError("classification must be 'post' or 'pre'")
    if not (np.isfinite(opacity_scale) and opacity_scale >= 0):
        raise ParameterError("the opacity scale must be a non-negative number")
    if not isinstance(volume, Volume):
        raise ParameterError("render() needs a core.volume.Volume")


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


def render(volume: Volume, camera: Camera, width: int, height: int, *, tf=None, tree=None,
           fields=None, classification="post", filter="trilinear", step_voxels=1.0,
           model="emission-absorption", opacity_scale=1.0, background=(0.0, 0.0, 0.0),
           shading: Shading | None = None, outline: Outline | None = None,
           early_termination: float | None = 1e-3, skip_empty=True, lut_size=RAYCAST_LUT_SIZE,
           visibility=False, preclassified: Preclassified | None = None) -> RenderResult:
    """Ray cast ``volume`` seen by ``camera`` into a (height, width, 4) image.

    ``tf`` (TransferFunction1D on the data), ``tree`` (core.transfer_tree, its fields in
    ``fields`` by name, labels from the study) or ``preclassified`` (colors and opacities
    per voxel, interpolated as pre-classification); ``fields`` may also hold 'gradient'
    ((3, z, y, x), world components) and 'curvature' (1/mm) for shading and outlines,
    else they are computed here. ``visibility=True`` also returns the mean per-sample
    visibility a (1 - A) of the samples falling in each voxel (nearest voxel)."""
    check_arguments(volume, tf, tree, step_voxels, model, filter, classification, opacity_scale, preclassified)
    check_image_size(width, height)
    if early_termination is not None and not 0 <= early_termination < 1:
        raise ParameterError("early_termination is a transmittance in [0, 1)")
    cls = Classifier(volume, tf, tree, fields, classification, lut_size, preclassified)
    shape = volume.shape
    origins, dirs, o, d, t_in, t_out, hit = ray_segments(volume, camera, width, height)
    ds = float(step_voxels) * float(min(volume.spacing))
    n_steps = np.where(hit, np.ceil((t_out - t_in) / ds - 1e-9), 0).astype(np.int64)
    n_steps[hit] = np.maximum(n_steps[hit], 1)

    shaded = model == "shaded"
    extra, extra_names = [], []
    if shaded or outline is not None:
        g = world_gradient(volume, fields)
        extra += [np.ascontiguousarray(g[i]).ravel() for i in range(3)]
        extra_names += ["gx", "gy", "gz"]
        shading = shading or Shading()
    if outline is not None:
        k = fields["curvature"] if fields and "curvature" in fields else F.curvature(volume.frame(0), volume.spacing)
        extra.append(np.ascontiguousarray(k, np.float32).ravel())
        extra_names.append("k")
    arrays = [np.ascontiguousarray(a).ravel() for a in cls.arrays] + extra
    names = cls.names + extra_names
    labels = [(n, np.ascontiguousarray(a).ravel()) for n, a in cls.labels]
    blocks = cls.visible_blocks(shape, BLOCK) if skip_empty else None

    n_rays = len(hit)
    color = np.zeros((n_rays, 3), np.float64)
    trans = np.ones(n_rays, np.float64)
    bg = np.asarray(background, np.float64).reshape(3)
    positions = samples = 0
    vis_index, vis_value = [], []
    k0 = 0
    while True:
        live = hit & (k0 < n_steps)
        if early_termination is not None and model != "emission":
            live &= trans >= early_termination
        rays = np.nonzero(live)[0]
        if rays.size == 0:
            break
        kk = max(1, min(CHUNK_STEPS, CHUNK_SAMPLES // rays.size))
        k = k0 + np.arange(kk)
        start = t_in[rays, None] + k[None, :] * ds
        seg = np.clip(t_out[rays, None] - start, 0.0, ds)
        valid = (k[None, :] < n_steps[rays, None]) & (seg > 0)
        t_mid = start + 0.5 * seg
        pos = o[rays, None, :] + t_mid[..., None] * d[rays, None, :]
        flat_valid = valid.ravel()
        p = pos.reshape(-1, 3)[flat_valid]
        positions += len(p)
        take = np.ones(len(p), bool)
        if blocks is not None:
            bidx = [np.clip(p[:, a], 0, shape[a] - 1).astype(np.intp) // BLOCK for a in range(3)]
            take = blocks[bidx[0], bidx[1], bidx[2]]
        q = p[take]
        samples += len(q)
        a_chunk = np.zeros(flat_valid.size, np.float64)
        c_chunk = np.zeros((flat_valid.size, 3), np.float64)
        if len(q):
            vals = dict(zip(names, _sample(arrays, q, shape, filter)))
            for (n, lab) in labels:
                vals[n] = _sample([lab], q, shape, "nearest")[0]
            rgb, alpha = cls.classify(vals)
            rgb = np.asarray(rgb, np.float32)
            sel_rays = np.repeat(rays, kk)[flat_valid][take]
            view = dirs[sel_rays].astype(np.float32)
            if extra_names:
                rgb = _light_and_outline(rgb, vals, view, shading if shaded else None, outline)
            sigma = -np.log1p(-np.minimum(np.asarray(alpha, np.float64), MAX_OPACITY)) * opacity_scale
            slot = np.nonzero(flat_valid)[0][take]
            tau = sigma * seg.ravel()[slot]
            # emission only is Eq. 2.13 with k = 0: emission per mm (c sigma) times the segment,
            # exact at any step; the other models take a = 1 - exp(-sigma ds)
            a_chunk[slot] = tau if model == "emission" else -np.expm1(-tau)
            c_chunk[slot] = rgb
        a_chunk = a_chunk.reshape(valid.shape)
        c_chunk = c_chunk.reshape(*valid.shape, 3)
        if model == "emission":
            color[rays] += np.einsum("rk,rkc->rc", a_chunk, c_chunk)
        else:
            keep = np.cumprod(1.0 - a_chunk, axis=1)
            before = trans[rays, None] * np.concatenate([np.ones((len(rays), 1)), keep[:, :-1]], axis=1)
            if model != "absorption":
                color[rays] += np.einsum("rk,rkc->rc", before * a_chunk, c_chunk)
            if visibility:
                vis_index.append(_nearest_voxel(pos.reshape(-1, 3)[flat_valid], shape))
                vis_value.append((before * a_chunk).ravel()[flat_valid])
            trans[rays] *= keep[:, -1]
        k0 += kk

    if model == "absorption":
        rgb = trans[:, None] * bg
    elif model == "emission":
        rgb = color + bg
    else:
        rgb = color + trans[:, None] * bg
    alpha = np.zeros(n_rays) if model == "emission" else 1.0 - trans
    image = np.concatenate([rgb, alpha[:, None]], axis=1).reshape(height, width, 4).astype(np.float32)
    vis = None
    if visibility:
        vis = _splat(vis_index, vis_value, shape)
    return RenderResult(image=image, positions=int(positions), samples=int(samples), visibility=vis)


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
