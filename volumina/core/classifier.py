"""Classification for Volumina's ray casters: what each sample reconstructs and how it
becomes (color, opacity per mm): the 1D look-up (linear, as a GPU texture filters), trees
on named fields, pre-classified colors; the field arrays a tree reads and the world
gradient shading and outlines use."""
from __future__ import annotations

import numpy as np

from . import fields as field_math
from . import transfer_tree as tt
from .empty_space import block_bounds, visible_blocks
from .errors import ParameterError
from .volume import Volume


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
    if tt.is_channel_field(name) and not (fields and name in fields):
        k = int(name.split(":")[1]) - 1
        if not 0 <= k < len(volume.channels):
            raise ParameterError(f"the transfer function reads {name}, and the study has "
                                 f"{len(volume.channels)} channel(s)")
        ch = volume.channels[k].data
        return ch[0] if ch.ndim == 4 else ch
    if not fields or name not in fields:
        raise ParameterError(f"the transfer function needs the '{name}' field; compute it first "
                             f"(core.derived.compute_fields) and pass it in fields=")
    arr = np.asarray(fields[name])
    if arr.shape != data.shape:
        raise ParameterError(f"field '{name}' has shape {arr.shape}, the volume {tuple(data.shape)}")
    return arr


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
    g = field_math.gradient(volume.frame(0), volume.spacing, "central", "mm", out=out)
    m = np.linalg.inv(np.asarray(volume.direction, float)).T.astype(np.float32)
    if not np.allclose(m, np.eye(3), atol=0, rtol=0):
        for z0 in range(0, g.shape[1], 16):
            g[:, z0:z0 + 16] = np.einsum("ij,j...->i...", m, g[:, z0:z0 + 16])
    return g
