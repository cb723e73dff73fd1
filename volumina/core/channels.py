"""Channels of a study: the fluorescence channels of a microscopy stack (nuclei, membranes...,
each in its own color) or the red, green and blue of a color image (a cryosection, a color
DICOM). A study's ``channels`` are read as they are; ``data`` stays its one scalar (the first
channel, or a color image's luma) for everything that reads one value (histograms,
presets, thumbnails, derived fields).

A channel is the transfer-tree field 'channel:<n>' (from 1: core/transfer_tree.py), so it is
classified like any field in every engine:
- fluorescence (:func:`mixture_tree`): one ramp component per channel over its window, in its
  color, joined by a 'mixture' (their extinctions add where they overlap; the emission-
  absorption integral of the sum, thesis Eq. 2.13 and 3.1.7), each channel's weight its
  visibility;
- color (:func:`true_color_tree`): a 'color' node (the voxel's own sRGB color) whose opacity
  is a ramp over luminance, cut where the color is near the background's (the embedding
  medium: blue ice, black).

Where a file names no color, channels are colored by their dye's name (DAPI blue, GFP
green...), their emission wavelength (colour-science's spectral locus), or else a palette
people with colour-vision deficiencies tell apart (green, magenta, cyan, yellow...).
"""
from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from .colour_science import colour
from .errors import ParameterError
from .transfer import TransferFunction1D
from .transfer_tree import CHANNEL_FIELD, is_channel_field, validate

MAX_CHANNELS = 8
# (R, G, B) display sRGB: distinguishable under protan/deutan simulation, in this order
PALETTE = ((0.0, 1.0, 0.0), (1.0, 0.0, 1.0), (0.0, 1.0, 1.0), (1.0, 1.0, 0.0), (1.0, 0.5, 0.0),
           (0.3, 0.5, 1.0), (1.0, 1.0, 1.0), (1.0, 0.3, 0.3))
DYES = ((r"dapi|hoechst|nuc|405", (0.2, 0.4, 1.0)), (r"gfp|fitc|alexa ?488|488|cy2|green", (0.0, 1.0, 0.0)),
        (r"rfp|mcherry|tritc|cy3|alexa ?5[4-9]\d|561|568|594|red|tomato", (1.0, 0.0, 0.0)),
        (r"cy5|alexa ?6\d\d|640|647|far.?red", (1.0, 0.0, 1.0)), (r"yfp|venus|citrine", (1.0, 1.0, 0.0)),
        (r"cfp|cerulean", (0.0, 1.0, 1.0)))
WINDOW_PERCENTILES = (0.5, 99.8)
RGB_NAMES = ("red", "green", "blue", "alpha")


@dataclass
class Channel:
    """One channel: its name, values ((z, y, x) or (t, z, y, x), the study's shape), the
    color it shows in (display sRGB, 0-1; None: chosen by :func:`default_color`) and the
    window of values it spans (None: by its values' percentiles)."""
    name: str
    data: np.ndarray
    color: tuple | None = None
    window: tuple | None = None


def channel_field(index: int) -> str:
    """The transfer-tree field of channel ``index`` (from 0): 'channel:1' for the first."""
    return f"{CHANNEL_FIELD}{int(index) + 1}"


def channel_index(field: str) -> int:
    """The channel (from 0) a 'channel:<n>' field reads."""
    if not is_channel_field(field):
        raise ParameterError(f"'{field}' is not a channel field ('channel:1', 'channel:2', ...)")
    return int(field[len(CHANNEL_FIELD):]) - 1


def check_channels(channels, shape, where: str = "the study") -> None:
    """Channels are at most MAX_CHANNELS, of the study's shape, with unique names."""
    if len(channels) > MAX_CHANNELS:
        raise ParameterError(f"{where} has {len(channels)} channels; Volumina shows up to {MAX_CHANNELS} "
                             "(choose the ones you need with --channels)")
    names = [c.name for c in channels]
    if len(set(names)) != len(names):
        raise ParameterError(f"{where}: two channels have one name ({names})")
    for c in channels:
        if tuple(c.data.shape) != tuple(shape):
            raise ParameterError(f"{where}: channel '{c.name}' has shape {c.data.shape}, the study {shape}")


def color_from_wavelength(nm: float) -> tuple:
    """The display color (sRGB, brightest component 1) of light of ``nm`` nanometres, from
    the CIE 1931 observer (colour-science); outside 380-780 nm the ends of the visible."""
    nm = float(np.clip(nm, 380.0, 780.0))
    xyz = colour.wavelength_to_XYZ(nm)
    rgb = np.clip(colour.XYZ_to_sRGB(xyz / max(float(xyz[1]), 1e-6) * 0.5, apply_cctf_encoding=False), 0, None)
    rgb = rgb / max(float(rgb.max()), 1e-9)
    return tuple(float(v) for v in colour.cctf_encoding(rgb, "sRGB"))


def color_from_int(value: int) -> tuple:
    """OME's Color: a signed 32-bit RGBA integer -> display (R, G, B) 0-1."""
    v = int(value) & 0xFFFFFFFF
    return ((v >> 24) & 255) / 255.0, ((v >> 16) & 255) / 255.0, ((v >> 8) & 255) / 255.0


def color_from_hex(text: str) -> tuple | None:
    """'FF00FF' or '#ff00ff' (OME-Zarr's omero color) -> (R, G, B) 0-1; None when not one."""
    t = str(text).strip().lstrip("#")
    if not re.fullmatch(r"[0-9a-fA-F]{6}([0-9a-fA-F]{2})?", t):
        return None
    return tuple(int(t[i:i + 2], 16) / 255.0 for i in (0, 2, 4))


def default_color(name: str, index: int, count: int) -> tuple:
    """A channel's color when its file names none: its dye's, else the palette's."""
    low = str(name).lower()
    for pattern, rgb in DYES:
        if re.search(pattern, low):
            return rgb
    return (1.0, 1.0, 1.0) if count == 1 else PALETTE[index % len(PALETTE)]


def default_window(data: np.ndarray) -> tuple:
    """(lo, hi): the channel's WINDOW_PERCENTILES over a subsample (fluorescence is mostly
    dark background with a few bright structures)."""
    flat = np.asarray(data).reshape(-1)
    step = max(1, flat.size // 2_000_000)
    sample = flat[::step].astype(np.float32)
    lo, hi = (float(v) for v in np.percentile(sample, WINDOW_PERCENTILES))
    if not hi > lo:
        lo, hi = float(sample.min()), float(sample.max())
    return (lo, hi if hi > lo else lo + 1.0)


def with_defaults(channels) -> list:
    """The channels with every missing color and window filled (a new list)."""
    n = len(channels)
    return [Channel(c.name, c.data, tuple(c.color) if c.color is not None else default_color(c.name, i, n),
                    tuple(c.window) if c.window is not None else default_window(c.data))
            for i, c in enumerate(channels)]


def to_linear(rgb) -> tuple:
    """Display sRGB -> linear RGB (what the renderers' colors are)."""
    return tuple(float(v) for v in colour.cctf_decoding(np.clip(np.asarray(rgb, float), 0, 1), "sRGB"))


def channel_component(index: int, color, window, opacity: float = 0.5) -> dict:
    """Channel ``index`` (from 0) as a component: opacity rising linearly over its window to
    ``opacity``, its (display sRGB) color as linear RGB, constant beyond the window."""
    lo, hi = (float(v) for v in window)
    if not hi > lo:
        hi = lo + 1.0
    lin = to_linear(color)
    tf = TransferFunction1D([(lo, 0.0), (hi, float(opacity))], [(lo, lin), (hi, lin)])
    return {"type": "component", "field": channel_field(index), "tf": tf.to_dict()}


def mixture_tree(settings) -> dict:
    """The fluorescence classification of channels as their ``settings`` say (one dict per
    channel: 'color' display sRGB, 'window', 'opacity', 'visible'): each channel's component
    joined by a 'mixture', its weight 1 when visible and 0 when hidden (so hiding one
    changes a number, not the shader). One channel is its component alone."""
    parts = [channel_component(i, c["color"], c["window"], float(c.get("opacity", 0.5)))
             for i, c in enumerate(settings)]
    if len(parts) == 1:
        return parts[0]
    tree = {"type": "mixture", "inputs": parts,
            "weights": [1.0 if c.get("visible", True) else 0.0 for c in settings]}
    validate(tree)
    return tree


HALF_DEPTH_FRACTION = 1 / 20       # a channel's bright structure this thick (of the study) lets half through


def default_opacity(extent_mm: float) -> float:
    """A channel's opacity per mm at the top of its window: a structure HALF_DEPTH_FRACTION
    of the study's extent thick lets half the light through (so cells or a brain look the
    same at any size; the opacity scale and each channel's opacity tune it)."""
    depth = max(float(extent_mm) * HALF_DEPTH_FRACTION, 1e-6)
    return float(min(0.9, 1.0 - 0.5 ** (1.0 / depth)))


def channel_settings(channels) -> list[dict]:
    """The starting settings of the Channels list: each channel's name, color and window
    (its file's, else the defaults), visible, opacity 0.5."""
    return [{"name": c.name, "color": list(c.color), "window": list(c.window), "visible": True, "opacity": 0.5}
            for c in with_defaults(channels)]


def true_color_tree(luma_window, background: bool = True, value_range=(0.0, 255.0), opacity: float = 0.6,
                    background_distance: float | None = None) -> dict:
    """The color classification of a red, green, blue study ('channel:1..3'): the voxels'
    own sRGB color, opacity a ramp over luminance (the study's scalar) over ``luma_window``;
    with ``background``, opacity is also cut to 0 where the 'color_distance' field (to the
    embedding medium, :func:`background_distance`) is under ``background_distance``."""
    lo, hi = (float(v) for v in luma_window)
    ramp = {"type": "component", "field": "scalar",
            "tf": TransferFunction1D([(lo, 0.0), (hi, float(opacity))], [(lo, (1, 1, 1)), (hi, (1, 1, 1))]).to_dict()}
    if background:
        d = float(background_distance if background_distance is not None else 0.1 * (value_range[1] - value_range[0]))
        cut = {"type": "component", "field": "color_distance",
               "tf": TransferFunction1D([(0.0, 0.0), (d, 0.0), (2 * d, 1.0)],
                                        [(0.0, (1, 1, 1)), (2 * d, (1, 1, 1))]).to_dict()}
        ramp = {"type": "min", "inputs": [ramp, cut]}
    tree = {"type": "color", "fields": [channel_field(i) for i in range(3)], "range": [float(value_range[0]),
                                                                                       float(value_range[1])],
            "srgb": True, "opacity": ramp}
    validate(tree)
    return tree


def luma(rgb: np.ndarray) -> np.ndarray:
    """One value per pixel from (..., 3|4) color samples: Rec. 709 luma of the stored values
    (0.2126 R + 0.7152 G + 0.0722 B, alpha dropped), rounded to the samples' own integer type
    (float32 for float samples). The stored values are taken as they are (not linearized):
    they are data to classify, not light."""
    rgb = np.asarray(rgb)
    w = np.array([0.2126, 0.7152, 0.0722], np.float32)
    y = rgb[..., :3].astype(np.float32) @ w
    if rgb.dtype.kind in "iu":
        info = np.iinfo(rgb.dtype)
        return np.clip(np.rint(y), info.min, info.max).astype(rgb.dtype)
    return y


def luma_of_channels(channels) -> np.ndarray:
    """A color study's scalar: the Rec. 709 luma of its red, green and blue channels in
    their own integer type (:func:`luma`), slab by slab."""
    rgb = [c.data for c in channels[:3]]
    out = np.empty(rgb[0].shape, rgb[0].dtype)
    flat_out = out.reshape(-1, *out.shape[-2:])
    flats = [a.reshape(-1, *a.shape[-2:]) for a in rgb]
    for z in range(0, flat_out.shape[0], 16):
        flat_out[z:z + 16] = luma(np.stack([f[z:z + 16] for f in flats], -1))
    return out


def border_color(channels) -> np.ndarray:
    """The color around the subject: the median of the voxels on the study's outer faces
    (the embedding medium of a cryosection, the black around a photo)."""
    faces = []
    for c in channels[:3]:
        d = c.data if c.data.ndim == 3 else c.data[0]
        faces.append(np.concatenate([d[0].ravel(), d[-1].ravel(), d[:, 0].ravel(), d[:, -1].ravel(),
                                     d[:, :, 0].ravel(), d[:, :, -1].ravel()]).astype(np.float32))
    return np.array([float(np.median(f)) for f in faces], np.float32)


def background_distance(channels, background) -> np.ndarray:
    """Per voxel, the Euclidean distance in stored color units to ``background`` (R, G, B),
    slab by slab (float32; one output array)."""
    data = [c.data for c in channels[:3]]
    out = np.empty(data[0].shape, np.float32)
    flat = [d.reshape(-1, *d.shape[-2:]) for d in data]
    o = out.reshape(-1, *out.shape[-2:])
    for z in range(0, o.shape[0], 16):
        acc = np.zeros(o[z:z + 16].shape, np.float32)
        for f, b in zip(flat, background):
            acc += (f[z:z + 16].astype(np.float32) - np.float32(b)) ** 2
        o[z:z + 16] = np.sqrt(acc)
    return out
