"""One-dimensional transfer functions (thesis 3.1.2).

Opacity: control points joined by the Catmull-Rom spline of Eq. 3.2, clamped to [0, 1].
Eq. 3.2 is applied to the opacity values, with t running linearly in the data value from
P2 to P3. (Applied to 2D points (x, opacity) the curve can fold back in x when control points
are unevenly spaced, e.g. CT-Bone's, and would not be a function.) The end points are
repeated to give the first and last segments their outer neighbours. Outside the control
points the end opacities hold.

Color: stops interpolated linearly, constant past the ends.

Opacities are per millimetre of path (as VTK/Slicer presets define them with a unit distance
of 1 mm); :func:`extinction` turns them into an extinction coefficient for renderers.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np

from .errors import ParameterError
from .vocabulary import Term, Vocabulary

CATMULL_ROM = 0.5 * np.array([[0, 2, 0, 0], [-1, 0, 1, 0], [2, -5, 4, -1], [-1, 3, -3, 1]],
                             dtype=float)


def catmull_rom(xs, ys, x) -> np.ndarray:
    """Evaluate the Catmull-Rom spline (Eq. 3.2) through (xs, ys) at x."""
    xs = np.asarray(xs, dtype=float)
    ys = np.asarray(ys, dtype=float)
    x = np.asarray(x, dtype=float)
    if xs.size == 1:
        return np.full_like(x, ys[0])
    p = np.concatenate([[ys[0]], ys, [ys[-1]]])
    j = np.clip(np.searchsorted(xs, x, side="right") - 1, 0, xs.size - 2)
    t = np.clip((x - xs[j]) / (xs[j + 1] - xs[j]), 0.0, 1.0)
    basis = np.stack([np.ones_like(t), t, t * t, t * t * t], axis=-1) @ CATMULL_ROM
    pts = np.stack([p[j], p[j + 1], p[j + 2], p[j + 3]], axis=-1)
    return np.sum(basis * pts, axis=-1)


# The largest data value a transfer function's point may name: beyond every scanner's and
# derived field's range, and far inside float64's (whose differences the curve takes).
MAX_VALUE = 1e12


@dataclass
class TransferFunction1D:
    """Opacity points [(value, opacity)] and color stops [(value, (r, g, b))] in data units."""
    opacity_points: list = field(default_factory=list)
    color_stops: list = field(default_factory=list)
    name: str = ""
    shading: dict = field(default_factory=dict)

    def __post_init__(self):
        try:
            self.opacity_points = [(float(x), float(a)) for x, a in self.opacity_points]
            self.color_stops = [(float(x), tuple(float(c) for c in rgb)) for x, rgb in self.color_stops]
        except (TypeError, ValueError) as err:
            raise ParameterError(f"transfer-function points must be numbers: {err}") from err
        for what, pts in (("opacity points", self.opacity_points), ("color stops", self.color_stops)):
            values = [p[0] for p in pts]
            if not all(np.isfinite(values)) or not all(np.all(np.isfinite(p[1])) for p in pts):
                raise ParameterError(f"{what} must be finite numbers")
            far = [v for v in values if abs(v) > MAX_VALUE]
            if far:             # (differences of such values overflow: the function would render one color)
                raise ParameterError(f"{what} lie at data values up to {far[0]:g}; a transfer function's values "
                                     f"lie within +-{MAX_VALUE:g} (the data's units): check the file")
            for i in range(1, len(values)):
                if values[i] < values[i - 1]:
                    raise ParameterError(
                        f"{what} must be in increasing order of value: point {i + 1} "
                        f"({values[i]:g}) comes after point {i} ({values[i - 1]:g})")
        if not self.opacity_points or not self.color_stops:
            raise ParameterError("a transfer function needs at least one opacity point and one color stop")
        xs = [x for x, _ in self.opacity_points]
        if len(set(xs)) != len(xs):
            raise ParameterError("two opacity control points share a value; move one of them")
        if any(not 0 <= a <= 1 for _, a in self.opacity_points):
            raise ParameterError("opacities must lie in [0, 1]")
        if any(len(rgb) != 3 for _, rgb in self.color_stops):
            raise ParameterError("color stops need three components (r, g, b)")

    def opacity(self, x) -> np.ndarray:
        """Opacity per mm at data values ``x`` (Catmull-Rom, Eq. 3.2, clamped to [0, 1])."""
        xs, ys = zip(*self.opacity_points)
        return np.clip(catmull_rom(xs, ys, x), 0.0, 1.0)

    def color(self, x) -> np.ndarray:
        """Linear RGB at data values ``x`` (stops joined linearly)."""
        xs = [v for v, _ in self.color_stops]
        rgb = np.array([c for _, c in self.color_stops])
        x = np.asarray(x, dtype=float)
        return np.stack([np.interp(x, xs, rgb[:, k]) for k in range(3)], axis=-1)

    def lut(self, size: int, domain: tuple[float, float]) -> np.ndarray:
        """(size, 4) float32 RGBA look-up table over ``domain`` (data units): entry i is the
        function at domain[0] + i / (size - 1) * (domain[1] - domain[0])."""
        if size < 2 or domain[1] <= domain[0]:
            raise ParameterError("a look-up table needs at least 2 entries and a non-empty domain")
        x = np.linspace(domain[0], domain[1], size)
        return np.concatenate([self.color(x), self.opacity(x)[:, None]], axis=1).astype(np.float32)

    def with_point(self, index: int, x: float | None = None, opacity: float | None = None) -> TransferFunction1D:
        """This function with opacity control point ``index`` moved to data value ``x``
        and/or ``opacity`` (clamped to [0, 1]). Points stay in order: one moved past a
        neighbour takes its place, as dragging it in an editor would; two points never
        share a value (a tiny nudge separates them)."""
        pts = list(self.opacity_points)
        if isinstance(index, bool) or not isinstance(index, (int, np.integer)) or not 0 <= index < len(pts):
            raise ParameterError(f"there is no control point {index}; the function has {len(pts)} "
                                 f"(0-{len(pts) - 1})")
        px, py = pts[index]
        nx = px if x is None else float(x)
        ny = py if opacity is None else float(np.clip(opacity, 0.0, 1.0))
        if not (np.isfinite(nx) and np.isfinite(ny)):
            raise ParameterError("a control point needs finite numbers")
        others = [p for i, p in enumerate(pts) if i != index]
        taken = {p[0] for p in others}
        span = max(p[0] for p in pts) - min(p[0] for p in pts) or 1.0
        while nx in taken:
            nx += 1e-6 * span
        return TransferFunction1D(opacity_points=sorted([*others, (nx, ny)]), color_stops=self.color_stops,
                                  name=self.name, shading=self.shading)

    def to_dict(self) -> dict:
        """The function as a JSON-ready dict."""
        return {"name": self.name, "opacity_points": [list(p) for p in self.opacity_points],
                "color_stops": [[x, list(c)] for x, c in self.color_stops],
                "shading": self.shading}

    @classmethod
    def from_dict(cls, d: dict) -> TransferFunction1D:
        """A function from :meth:`to_dict`'s form (checked)."""
        try:
            return cls(opacity_points=d["opacity_points"], color_stops=d["color_stops"],
                       name=d.get("name", ""), shading=d.get("shading", {}))
        except (KeyError, TypeError, ValueError) as err:
            raise ParameterError(f"not a transfer function: {err}") from err

    def to_json(self) -> str:
        """The function as JSON text."""
        return json.dumps(self.to_dict())

    @classmethod
    def from_json(cls, text: str) -> TransferFunction1D:
        """A function from JSON text (checked)."""
        try:
            return cls.from_dict(json.loads(text))
        except json.JSONDecodeError as err:
            raise ParameterError(f"transfer function JSON is invalid: {err}") from err


def extinction(opacity, unit_distance_mm: float = 1.0, max_opacity: float = 0.9999) -> np.ndarray:
    """Extinction coefficient (1/mm) of an opacity defined over ``unit_distance_mm``:
    1 - exp(-sigma d) = alpha."""
    a = np.clip(np.asarray(opacity, dtype=np.float64), 0.0, max_opacity)
    return (-np.log1p(-a) / unit_distance_mm).astype(np.float32)


# The presets, each defined once: its key, label (the UI's and the function's name),
# description, opacity points and color stops. 3D Slicer's come from its presets.xml (values
# in HU / MR units); Volumina's own are marked.
_SLICER_SHADING = {"ambient": 0.1, "diffuse": 0.9, "specular": 0.2}


def _preset(key: str, label: str, description: str, opacity, colors) -> Term:
    return Term(key, label, description, value=TransferFunction1D(opacity_points=opacity, color_stops=colors,
                                                                  name=label, shading=_SLICER_SHADING))


PRESETS = Vocabulary("transfer-function preset", [
    _preset("ct-bone", "CT bone", "3D Slicer's CT-Bone: opaque bone over faint soft tissue (HU)",
            [(-3024, 0), (-16.4458, 0), (641.385, 0.715686), (3071, 0.705882)],
            [(-3024, (0, 0, 0)), (-16.4458, (0.729412, 0.254902, 0.301961)),
             (641.385, (0.905882, 0.815686, 0.552941)), (3071, (1, 1, 1))]),
    # Volumina's own: translucent soft tissue (skin, fat, muscle) over an opaque skull.
    _preset("ct-skin-bone", "CT skin + bone", "Translucent skin and soft tissue over an opaque skull (HU)",
            [(-3024, 0), (-500, 0), (-300, 0.06), (120, 0.06), (200, 0.0), (300, 0.0), (641.385, 0.715686),
             (3071, 0.705882)],
            [(-3024, (0, 0, 0)), (-500, (0.8, 0.45, 0.35)), (120, (0.85, 0.5, 0.4)), (300, (0.95, 0.92, 0.82)),
             (3071, (1, 1, 1))]),
    _preset("ct-aaa", "CT vessels (AAA)", "3D Slicer's CT-AAA: contrast-filled vessels and bone (HU)",
            [(-3024, 0), (143.556, 0), (166.222, 0.686275), (214.389, 0.696078), (419.736, 0.833333),
             (3071, 0.803922)],
            [(-3024, (0, 0, 0)), (143.556, (0.615686, 0.356863, 0.184314)), (166.222, (0.882353, 0.603922, 0.290196)),
             (214.389, (1, 1, 1)), (419.736, (1, 0.937033, 0.954531)), (3071, (0.827451, 0.658824, 1))]),
    # Volumina's presentation bone: bone only (nothing below 150 HU), in ivory, for looks
    # that light the volume (cinematic): no red soft-tissue haze.
    _preset("ct-bone-ivory", "CT bone, ivory", "Bone only, in ivory: for presentation looks (cinematic)",
            [(-3024, 0), (150, 0), (450, 0.55), (900, 0.85), (3071, 0.9)],
            [(-3024, (0.93, 0.86, 0.72)), (450, (0.93, 0.86, 0.72)), (900, (0.98, 0.95, 0.88)), (3071, (1, 1, 1))]),
    _preset("mr-default", "MR default", "3D Slicer's MR-Default (written for MR values 0 to 1024), fitted to the "
            "study's percentile window when its values have no absolute units",
            [(0, 0), (20, 0), (40, 0.15), (120, 0.3), (220, 0.375), (1024, 0.5)],
            [(0, (0, 0, 0)), (20, (0.168627, 0, 0)), (40, (0.403922, 0.145098, 0.078431)),
             (120, (0.780392, 0.607843, 0.380392)), (220, (0.847059, 0.835294, 0.788235)), (1024, (1, 1, 1))]),
])


# Presets written for data without absolute units, and the value range they were written
# for: on such a study they are fitted to its percentile window (core/value_scale.py).
NATIVE_RANGES = {"mr-default": (0.0, 1024.0)}


def rescaled(tf: TransferFunction1D, source: tuple, target: tuple) -> TransferFunction1D:
    """``tf`` with every point's value mapped linearly from ``source`` (lo, hi) onto
    ``target``; opacities per mm and colors unchanged."""
    (a, b), (c, d) = source, target
    if not (b > a and d > c):
        raise ParameterError(f"a rescaled transfer function needs non-empty ranges, got {source} -> {target}")
    k = (d - c) / (b - a)
    return TransferFunction1D([(c + (x - a) * k, o) for x, o in tf.opacity_points],
                              [(c + (x - a) * k, rgb) for x, rgb in tf.color_stops], tf.name, dict(tf.shading))


def preset(name: str, window: tuple | None = None) -> TransferFunction1D:
    """The preset ``name`` (see PRESETS) as a TransferFunction1D; with ``window`` (a study
    without absolute units: its percentile window), a preset of NATIVE_RANGES is fitted to it."""
    if name not in PRESETS:
        raise ParameterError(f"unknown transfer-function preset '{name}'; choose one of "
                             f"{', '.join(PRESETS)}")
    tf = PRESETS.value(name)
    if window is not None and name in NATIVE_RANGES:
        return rescaled(tf, NATIVE_RANGES[name], tuple(window))
    return tf


def default_preset(absolute: bool) -> str:
    """The preset a study starts with: CT bone for absolute (HU) values, else MR default."""
    return "ct-bone" if absolute else "mr-default"
