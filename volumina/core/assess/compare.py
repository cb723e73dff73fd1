"""Image comparison (thesis 5.4): the thesis's perceptual metric and the plain ones, on
batches of images.

The perceptual metric, step by step, in the thesis's order: pixels that are background in
both images are discarded; both images then get a slight low-pass (a 3x3 binomial blur over
the kept pixels only, its weights renormalised, so a discarded background's color never
leaks into the pixels beside it); they are converted to
CIELAB with the D65 white point (colour-science); the per-pixel colour distance is
Delta E*ab (CIE 1976); the result is its mean over the kept pixels. Images are linear RGB(A)
in [0, 1] as Volumina's renderers return them (``encoded=True`` for sRGB-encoded pixels);
background is alpha ~ 0 when there is an alpha channel; images without alpha have no
background unless ``background=`` gives its color (pixels equal to it in both images are
then discarded).

Options: 'ciede2000' (colour-science's CIE 2000), 'rms' (root mean square of RGB
differences), 'snr' (signal-to-noise ratio in dB of the first image against the difference:
a similarity, higher is closer, inf when identical), 'rgb' (mean Euclidean RGB distance),
'subtract' (mean absolute pixel difference, Fig. 5.3). Shapes: (..., h, w, c) against
(..., h, w, c) broadcast, e.g. a batch (k, h, w, c) against one reference (h, w, c).
"""
from __future__ import annotations

import warnings

import numpy as np

from ..colour_science import colour
from ..errors import ParameterError
from ..vocabulary import Term, Vocabulary

METRICS = Vocabulary("image metric", [
    Term("delta_e", "Perceptual (dE*ab)", "The thesis's metric: mean CIE 1976 Delta E*ab after a slight blur"),
    Term("ciede2000", "CIEDE2000", "Mean CIE 2000 colour difference"),
    Term("rms", "RMS", "Root mean square of RGB differences"),
    Term("snr", "SNR", "Signal-to-noise ratio in dB (a similarity: higher is closer)"),
    Term("rgb", "RGB distance", "Mean Euclidean RGB distance"),
    Term("subtract", "Subtraction", "Mean absolute pixel difference (Fig. 5.3)"),
])
ALPHA_EPS = 1e-3


def to_lab(rgb: np.ndarray, encoded: bool = False) -> np.ndarray:
    """Linear (or sRGB-encoded) RGB -> CIELAB, D65."""
    space = colour.RGB_COLOURSPACES["sRGB"]
    xyz = colour.RGB_to_XYZ(np.clip(rgb, 0.0, None), space, apply_cctf_decoding=encoded)
    d65 = colour.CCS_ILLUMINANTS["CIE 1931 2 Degree Standard Observer"]["D65"]
    return colour.XYZ_to_Lab(xyz, d65)


def low_pass(img: np.ndarray) -> np.ndarray:
    """3x3 binomial blur over the two image axes (-3, -2), edges repeated; batched."""
    pad = [(0, 0)] * (img.ndim - 3) + [(1, 1), (1, 1), (0, 0)]
    p = np.pad(img, pad, mode="edge")
    h, w = img.shape[-3], img.shape[-2]
    out = np.zeros_like(img, dtype=np.float64)
    for dy, wy in ((0, 1), (1, 2), (2, 1)):
        for dx, wx in ((0, 1), (1, 2), (2, 1)):
            out += (wy * wx / 16.0) * p[..., dy:dy + h, dx:dx + w, :]
    return out


def masked_low_pass(img: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """low_pass over the pixels where ``keep`` (..., h, w) is True, the kernel's weights
    renormalised to the kept neighbours; ``img`` broadcasts against ``keep``."""
    w = np.asarray(keep, np.float64)[..., None]
    den = low_pass(np.broadcast_to(w, np.broadcast_shapes(w.shape, img.shape[:-1] + (1,))))
    num = low_pass(img * w)
    return np.where(den > 0, num / np.maximum(den, 1e-300), img)


def _check(a, b):
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    if a.shape[-1] not in (3, 4) or b.shape[-1] not in (3, 4) or a.ndim < 3 or b.ndim < 3:
        raise ParameterError("images must be (..., height, width, 3 or 4)")
    if a.shape[-3:-1] != b.shape[-3:-1]:
        raise ParameterError(f"images differ in size: {a.shape[-3:-1]} and {b.shape[-3:-1]}")
    return a, b


def keep_mask(a, b, background=None) -> np.ndarray:
    """Pixels that are not background in both images."""
    def is_bg(img):
        if img.shape[-1] == 4:
            return img[..., 3] < ALPHA_EPS
        if background is None:
            return np.zeros(img.shape[:-1], bool)
        return np.all(np.abs(img[..., :3] - np.asarray(background, float)) < 1e-6, axis=-1)
    return ~(is_bg(a) & is_bg(b))


def difference(a, b, metric: str = "delta_e", blur: bool = True, background=None,
               encoded: bool = False) -> np.ndarray:
    """The scalar difference of each image pair, shape = the broadcast leading shape."""
    if metric not in METRICS:
        raise ParameterError(f"unknown image metric '{metric}'; choose {', '.join(METRICS)}")
    a, b = _check(a, b)
    keep = keep_mask(a, b, background)
    ra, rb = a[..., :3], b[..., :3]
    if blur and metric in ("delta_e", "ciede2000"):
        ra, rb = masked_low_pass(ra, keep), masked_low_pass(rb, keep)
    if metric in ("delta_e", "ciede2000"):
        la, lb = to_lab(ra, encoded), to_lab(rb, encoded)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            d = colour.delta_E(la, lb, method="CIE 1976" if metric == "delta_e" else "CIE 2000")
    elif metric == "rgb":
        d = np.linalg.norm(ra - rb, axis=-1)
    elif metric == "subtract":
        d = np.abs(ra - rb).mean(axis=-1)
    elif metric == "rms":
        d2 = ((ra - rb) ** 2).mean(axis=-1)
        d2, keep = np.broadcast_arrays(d2, keep)
        n = keep.sum(axis=(-2, -1))
        return np.sqrt(np.where(keep, d2, 0).sum(axis=(-2, -1)) / np.maximum(n, 1))
    else:   # snr
        sig = (ra ** 2).sum(axis=-1)
        noise = ((ra - rb) ** 2).sum(axis=-1)
        sig, noise, keep = np.broadcast_arrays(sig, noise, keep)
        s = np.where(keep, sig, 0).sum(axis=(-2, -1))
        e = np.where(keep, noise, 0).sum(axis=(-2, -1))
        with np.errstate(divide="ignore"):
            return np.where(e > 0, 10 * np.log10(np.maximum(s, 1e-300) / np.maximum(e, 1e-300)), np.inf)
    d, keep = np.broadcast_arrays(d, keep)
    n = keep.sum(axis=(-2, -1))
    return np.where(n > 0, np.where(keep, d, 0).sum(axis=(-2, -1)) / np.maximum(n, 1), 0.0)


def sharpness(image: np.ndarray, encoded: bool = False) -> float:
    """Mean |Laplacian| of CIELAB L* over the image (3x3 kernel, borders left out): how
    much fine detail a render keeps (a blurred render of the same view scores lower)."""
    img = np.asarray(image, np.float64)
    if img.ndim != 3 or img.shape[2] < 3 or min(img.shape[:2]) < 3:
        raise ParameterError(f"an image must be (height, width, 3+) and at least 3 x 3, got {img.shape}")
    L = to_lab(np.clip(img[..., :3], 0.0, 1.0), encoded)[..., 0]
    lap = 4 * L[1:-1, 1:-1] - L[:-2, 1:-1] - L[2:, 1:-1] - L[1:-1, :-2] - L[1:-1, 2:]
    return float(np.abs(lap).mean())
