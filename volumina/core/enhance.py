"""Post-processing of rendered images (thesis 3.2.2, Fig. 3.18-3.19), on (h, w, 3|4) arrays.

The detail enhancement is two steps: convolve with the 3x3 high-pass kernel

    [[-m/8, -m/8, -m/8],
     [-m/8,   m,  -m/8],
     [-m/8, -m/8, -m/8]]

then screen-blend the original c0 with the filtered c1: final = 1 - (1 - c0)(1 - c1). c1 is
used signed (dark sides of edges darken, bright sides brighten) and the result is clipped
to [0, 1]. Blur, sharpen and emboss are the classic 3x3 kernels of Fig. 3.18. Edges repeat
the border pixel; alpha is passed through untouched.
"""
from __future__ import annotations

import numpy as np

from .errors import ParameterError
from .vocabulary import Term, Vocabulary

BLUR = np.array([[1, 2, 1], [2, 4, 2], [1, 2, 1]], np.float32) / 16
SHARPEN = np.array([[0, -1, 0], [-1, 5, -1], [0, -1, 0]], np.float32)
EMBOSS = np.array([[-2, -1, 0], [-1, 1, 1], [0, 1, 2]], np.float32)
POST_FILTERS = Vocabulary("post-processing filter", [
    Term("highpass", "Detail enhancement", "High-pass kernel with parameter m, screened onto the image (thesis 3.2.2)"),
    Term("blur", "Blur", "3x3 binomial blur"),
    Term("sharpen", "Sharpen", "3x3 sharpening kernel"),
    Term("emboss", "Emboss", "3x3 emboss kernel"),
])


def highpass_kernel(m: float) -> np.ndarray:
    """The thesis's 3x3 high-pass kernel with parameter m (3.2.2)."""
    if not np.isfinite(m):
        raise ParameterError("the high-pass parameter m must be a finite number")
    k = np.full((3, 3), -m / 8.0, np.float32)
    k[1, 1] = m
    return k


def convolve3x3(image: np.ndarray, kernel: np.ndarray) -> np.ndarray:
    """Correlate each channel with ``kernel`` (3x3; row 0 is the row above), edges repeated."""
    img = _check(image)
    k = np.asarray(kernel, np.float32)
    if k.shape != (3, 3):
        raise ParameterError("a kernel here is 3x3")
    p = np.pad(img, ((1, 1), (1, 1), (0, 0)), mode="edge")
    h, w = img.shape[:2]
    out = np.zeros_like(img)
    for dy in range(3):
        for dx in range(3):
            if k[dy, dx]:
                out += k[dy, dx] * p[dy:dy + h, dx:dx + w]
    return out


def screen(c0: np.ndarray, c1: np.ndarray) -> np.ndarray:
    """Screen blending: 1 - (1 - c0)(1 - c1)."""
    return 1.0 - (1.0 - c0) * (1.0 - c1)


def _check(image):
    img = np.asarray(image, np.float32)
    if img.ndim != 3 or img.shape[2] < 1 or min(img.shape[:2]) < 1:
        raise ParameterError(f"an image must be (height, width, channels), got {img.shape}")
    return img


def _on_rgb(image, fn):
    img = _check(image)
    c = min(3, img.shape[2])
    out = img.copy()
    out[..., :c] = fn(img[..., :c])
    return out


def enhance_details(image: np.ndarray, m: float) -> np.ndarray:
    """The thesis's enhancement: high-pass with parameter m, then screen blend, clipped."""
    k = highpass_kernel(m)
    return _on_rgb(image, lambda c0: np.clip(screen(c0, convolve3x3(c0, k)), 0.0, 1.0))


def apply_kernel(image: np.ndarray, name: str) -> np.ndarray:
    """One of the 3x3 kernels ('blur', 'sharpen', 'emboss') on the image's colors, clipped."""
    kernels = {"blur": BLUR, "sharpen": SHARPEN, "emboss": EMBOSS}
    if name not in kernels:
        raise ParameterError(f"unknown kernel '{name}'; choose {', '.join(kernels)}")
    return _on_rgb(image, lambda c: np.clip(convolve3x3(c, kernels[name]), 0.0, 1.0))


def parse_post(spec: str) -> tuple[str, dict]:
    """'highpass:m=0.5' -> ('highpass', {'m': 0.5}); 'blur' -> ('blur', {})."""
    name, _, args = str(spec).partition(":")
    name = name.strip().lower()
    if name not in POST_FILTERS:
        raise ParameterError(f"unknown post-processing '{name}'; choose {', '.join(POST_FILTERS)} "
                             "(e.g. highpass:m=0.5)")
    params = {}
    for item in filter(None, (a.strip() for a in args.split(","))):
        key, eq, value = item.partition("=")
        if not eq or key.strip() != "m" or name != "highpass":
            raise ParameterError(f"'{item}' is not an option of {name}; only highpass takes m=<number>")
        try:
            params["m"] = float(value)
        except ValueError as err:
            raise ParameterError(f"highpass m must be a number, got '{value}'") from err
    if name == "highpass" and "m" not in params:
        params["m"] = 0.5
    return name, params


def post_process(image: np.ndarray, specs) -> np.ndarray:
    """Apply each 'name[:m=..]' of ``specs`` in order."""
    for spec in specs or ():
        name, params = parse_post(spec)
        image = enhance_details(image, params["m"]) if name == "highpass" else apply_kernel(image, name)
    return image
