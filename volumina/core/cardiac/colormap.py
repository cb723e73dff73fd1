"""Color mappings of cardiac parameters (thesis 4.3, Fig. 4.5-4.6), identical in core and in
Blender's materials (Attribute -> Map Range -> Color Ramp).

A color range is a list of stops in linear RGB joined linearly, exactly what a Color Ramp
in RGB/linear mode draws. 'red-blue' is the thesis's (blue low, red high, linear in RGB),
kept as an option: its lightness only runs from L* 32 to 53, flat in grayscale and nearly
all blue to a protanope. The perceptual ranges are sampled at 17 stops from a path that
is straight in Oklab (colour-science), so equal steps in value are near-equal steps in
perceived color, with lightness monotonic. The default, 'viridis' (van der Walt and Smith,
matplotlib 2015: its nine-step sRGB palette joined in linear RGB), rises in lightness from
dark purple through teal to yellow and stays ordered for protanopes, deuteranopes and in
grayscale; 'blue-yellow' runs between the ends of cividis (Nuñez et al. 2018), along the
blue-yellow axis every common color vision keeps.
Mappings turn a value p into a position t in [0, 1] on the range:
- linear:     t = (p - lo) / (hi - lo), clamped;
- discrete N: t = floor(u N) / (N - 1) with u the linear position (N colors sampled from
  the range; Blender's Map Range 'Stepped' with N - 1 steps computes the same);
- smoothstep: u = (p - p_left) / (p_right - p_left) clamped, t = u^2 (3 - 2u) (Hermite;
  p_left = p_right gives a step at p_left).
"""
from __future__ import annotations

import numpy as np

from ..colour_science import colour
from ..errors import ParameterError
from ..ticks import as_printed
from ..vocabulary import Term, Vocabulary

MAPPINGS = Vocabulary("color mapping", [
    Term("linear", "Linear", "Colors interpolated over the value range"),
    Term("discrete", "Discrete", "N colors sampled from the range, one per band of values"),
    Term("smoothstep", "Smooth step", "A Hermite step between two values (p left, p right)"),
])
PERCEPTUAL_STOPS = 17
DEFAULT_RANGE = "viridis"
_VIRIDIS_9 = ("440154", "472D7B", "3B528B", "2C728E", "21908C", "27AD81", "5DC863", "AADC32", "FDE725")
_SRGB_ENDS = {
    "blue-yellow": ((0.0, 0.135, 0.305), (0.996, 0.909, 0.218)),  # cividis's ends: color-blind safe
    "blue-orange": ((0.12, 0.23, 0.60), (0.99, 0.62, 0.20)),     # Oklab-straight, diverging-free
    "dark-yellow": ((0.05, 0.05, 0.25), (0.99, 0.95, 0.35)),     # sequential, lightness rising
}


def _oklab_range(srgb_lo, srgb_hi, n=PERCEPTUAL_STOPS) -> np.ndarray:
    lin = colour.cctf_decoding(np.array([srgb_lo, srgb_hi]), function="sRGB")
    xyz = colour.RGB_to_XYZ(lin, colour.RGB_COLOURSPACES["sRGB"], apply_cctf_encoding=False)
    lab = colour.XYZ_to_Oklab(xyz)
    path = lab[0] + np.linspace(0, 1, n)[:, None] * (lab[1] - lab[0])
    rgb = colour.XYZ_to_RGB(colour.Oklab_to_XYZ(path), colour.RGB_COLOURSPACES["sRGB"],
                            apply_cctf_decoding=False)
    return np.clip(rgb, 0.0, 1.0)


def color_range(name: str) -> np.ndarray:
    """(k, 3) linear-RGB stops, equally spaced over t in [0, 1]."""
    if name == "red-blue":
        return np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
    if name == "blue-white-red":
        return np.array([[0.0, 0.0, 1.0], [1.0, 1.0, 1.0], [1.0, 0.0, 0.0]])
    if name in _SRGB_ENDS:
        return _oklab_range(*_SRGB_ENDS[name])
    if name == "viridis":
        srgb = np.array([[int(h[i:i + 2], 16) / 255.0 for i in (0, 2, 4)] for h in _VIRIDIS_9])
        return colour.cctf_decoding(srgb, function="sRGB")
    raise ParameterError(f"unknown color range '{name}'; choose {', '.join(RANGES)}")


RANGES = Vocabulary("color range", [
    Term("viridis", "Viridis", "Perceptual and color-blind safe: dark purple low, teal, yellow high; the default"),
    Term("blue-yellow", "Blue-yellow", "Perceptual and color-blind safe (cividis's ends, straight in Oklab): "
         "dark blue low, yellow high"),
    Term("red-blue", "Red-blue", "The thesis's: blue low, red high, linear in RGB"),
    Term("blue-white-red", "Blue-white-red", "Diverging: blue low, white in the middle, red high"),
    Term("blue-orange", "Blue-orange", "Perceptual (straight in Oklab), lightness rising"),
    Term("dark-yellow", "Dark-yellow", "Perceptual sequential: dark blue to yellow"),
])


CLASS_NUDGE = 1e-5      # of the range: a value printed on a class edge (its float a hair below) is in the upper class


def position(values, lo: float, hi: float, mapping: str = "linear", steps: int = 5,
             p_left: float | None = None, p_right: float | None = None) -> np.ndarray:
    """Position t in [0, 1] on the color range for each value (NaN stays NaN)."""
    p = np.asarray(values, float)
    if mapping not in MAPPINGS:
        raise ParameterError(f"unknown mapping '{mapping}'; choose {', '.join(MAPPINGS)}")
    if not (np.isfinite(lo) and np.isfinite(hi)) or hi <= lo:
        raise ParameterError(f"the value range must be finite with lo < hi, got [{lo}, {hi}]")
    if mapping == "smoothstep":
        pl = lo if p_left is None else float(p_left)
        pr = hi if p_right is None else float(p_right)
        if pr < pl:
            raise ParameterError("smooth step needs p_left <= p_right")
        if pr == pl:
            return np.where(np.isnan(p), np.nan, (p >= pl).astype(float))
        u = np.clip((p - pl) / (pr - pl), 0.0, 1.0)
        return u * u * (3.0 - 2.0 * u)
    if mapping == "discrete":           # classes of the values as printed (core/ticks.py as_printed),
        p = as_printed(p, lo, hi) + CLASS_NUDGE * (hi - lo)     # a printed edge value in the class above
    u = np.clip((p - lo) / (hi - lo), 0.0, 1.0)
    if mapping == "discrete":
        if int(steps) < 2:
            raise ParameterError("a discrete mapping needs at least 2 colors")
        n = int(steps)
        return np.minimum(np.floor(u * n) / (n - 1), 1.0)
    return u


NICE_STEPS = (1.0, 2.0, 2.5, 3.0, 4.0, 5.0)


def round_classes(lo: float, hi: float, steps: int) -> tuple[float, float]:
    """(lo, hi) widened so that each of ``steps`` classes spans a round width (NICE_STEPS
    times a power of ten, the narrowest that covers the data) from a multiple of it: class
    edges people read (0, 10, 20 ...) instead of 17.14, 24.29."""
    want = (hi - lo) / steps
    power = 10.0 ** np.floor(np.log10(want)) if want > 0 else 1.0
    for scale in (power * m for m in (*NICE_STEPS, 10.0, 20.0)):
        start = np.floor(lo / scale + 1e-9) * scale
        if start + steps * scale >= hi - 1e-9 * scale:
            return float(start), float(start + steps * scale)
    return lo, hi


def display_range(data: tuple, mapping: str, steps: int, scale=None) -> tuple[float, float]:
    """The range a figure maps colors over: ``scale`` (lo, hi) when given, else the data's
    range ``data`` (lo, hi), a discrete mapping's widened to round class edges."""
    if scale is not None:
        lo, hi = (float(v) for v in scale)
        if not (np.isfinite(lo) and np.isfinite(hi)) or hi <= lo:
            raise ParameterError(f"a scale goes from a lower to a higher value, not {lo:g} to {hi:g}")
        return lo, hi
    lo, hi = data
    return round_classes(lo, hi, steps) if mapping == "discrete" else (float(lo), float(hi))


def uniform_edges(edges) -> tuple[float, float, int]:
    """(lo, hi, classes) of class edges given as numbers (``--edges 0,5,10,15``): equally
    spaced, increasing, at least three (two classes)."""
    e = np.asarray([float(v) for v in edges])
    if len(e) < 3 or not np.all(np.isfinite(e)) or np.any(np.diff(e) <= 0):
        raise ParameterError("class edges are three or more increasing numbers (e.g. 0,5,10,15,20)")
    step = np.diff(e)
    if np.ptp(step) > 1e-6 * abs(step.mean()):
        shown = ", ".join(f"{v:g}" for v in e)
        raise ParameterError(f"class edges must be equally spaced (e.g. 0,5,10,15,20); {shown} are not")
    if len(e) - 1 > 32:
        raise ParameterError(f"{len(e) - 1} classes: a discrete mapping has 2 to 32")
    return float(e[0]), float(e[-1]), len(e) - 1


READERS = {"protan": "Protanomaly", "deutan": "Deuteranomaly", "tritan": "Tritanomaly"}   # Machado 2009, full
MIN_CLASS_DE = 10.0      # CIEDE2000 between neighbouring classes, for every reader and in grayscale


def class_separation(range_name: str, steps: int) -> dict:
    """{reader: the smallest CIEDE2000 between neighbouring classes} of a discrete mapping
    of ``steps`` classes of ``range_name``, for normal vision, the three dichromacies
    (Machado 2009, severity 1, colour-science) and a grayscale print."""
    mids = (np.arange(steps) + 0.5) / steps
    lin = np.clip(colors(mids, 0.0, 1.0, range_name, "discrete", steps), 0.0, 1.0)
    seen = {"normal": lin, "grayscale": np.repeat((lin @ [0.2126, 0.7152, 0.0722])[:, None], 3, axis=1)}
    for name, reader in READERS.items():
        seen[name] = np.clip(lin @ colour.blindness.matrix_cvd_Machado2009(reader, 1.0).T, 0.0, 1.0)
    out = {}
    for name, c in seen.items():
        lab = colour.XYZ_to_Lab(colour.sRGB_to_XYZ(colour.cctf_encoding(c, function="sRGB")))
        out[name] = float(min(colour.delta_E(lab[i], lab[i + 1], method="CIE 2000") for i in range(steps - 1)))
    return out


def separation_note(range_name: str, steps: int) -> str | None:
    """A note when neighbouring classes come closer than MIN_CLASS_DE for some reader."""
    sep = class_separation(range_name, steps)
    worst = min(sep, key=sep.get)
    if sep[worst] >= MIN_CLASS_DE:
        return None
    fewer = max((n for n in range(2, steps) if min(class_separation(range_name, n).values()) >= MIN_CLASS_DE),
                default=None)
    return (f"{steps} classes of {range_name}: neighbouring classes differ by only dE2000 {sep[worst]:.1f} for "
            f"{'a grayscale print' if worst == 'grayscale' else worst + ' readers'}"
            + (f"; {fewer} or fewer keep every pair apart (10 or more) for every reader" if fewer else ""))


def colors(values, lo, hi, range_name: str = "red-blue", mapping: str = "linear", steps: int = 5,
           p_left=None, p_right=None, nan_color=(0.5, 0.5, 0.5)) -> np.ndarray:
    """(..., 3) linear RGB for the values: the range's stops joined linearly at t."""
    t = position(values, lo, hi, mapping, steps, p_left, p_right)
    stops = color_range(range_name)
    x = np.linspace(0.0, 1.0, len(stops))
    out = np.stack([np.interp(np.nan_to_num(t), x, stops[:, c]) for c in range(3)], axis=-1)
    return np.where(np.isnan(t)[..., None], np.asarray(nan_color, float), out)
