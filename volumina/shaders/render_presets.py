"""Render-quality scene presets for volumes in Cycles and EEVEE.

Each preset sets both engines, so switching engine keeps the chosen quality. EEVEE's
froxel slices are spread linearly over a depth range that the render operator fits tightly
around the study (see :func:`fit_eevee_range`); spread over the camera's whole clip range
they show as stripes. Values were
chosen on the CT head (0.25 m across): 'preview' is for interactive work, 'final' gives a
clean image (Cycles' denoiser removes the remaining volume noise).

Cycles renders with ray marching ('volume_biased'), not its default null scattering: the
null-scattering integrator skips space where its density octree, baked from the shader
before the render, says the volume is empty, and for Volumina's shaders (densities looked
up from LUT images through generic grids, live Empty distances) that bake misses density
the render then has (measured with bpy 5.2.3: label grids, a lens and constant-opacity
functions rendered empty or nearly so, and depended on what was rendered before in the
session). Ray marching samples the shader itself along each ray and agrees with EEVEE.
"""
from __future__ import annotations

from ..core.vocabulary import Term, Vocabulary

# The pixel filter was most of the blur against the reference caster (one ray per pixel
# centre): on the CT head at 128 px, unshaded, no dither, a 1.5 px filter (Blender's default)
# measured sharpness 0.58 (Cycles) and 0.44 (EEVEE) of the reference's, 0.75 px 0.78 and
# 0.66, with dE*ab 0.63 -> 0.38 and 0.89 -> 0.66; 0.3 px sharpens further but aliases edges.
PIXEL_FILTER_FINAL = 0.75      # px, Cycles' filter_width and EEVEE's render.filter_size
PIXEL_FILTER_PREVIEW = 1.5

_SETTINGS = {
    "preview": {
        "cycles": {"samples": 16, "volume_biased": True, "volume_step_rate": 2.0, "volume_bounces": 0,
                   "volume_max_steps": 512, "use_denoising": True, "filter_width": PIXEL_FILTER_PREVIEW},
        "eevee": {"taa_render_samples": 16, "volumetric_tile_size": "2",
                  "volumetric_samples": 128, "volumetric_sample_distribution": 0.0,
                  "use_volumetric_shadows": True, "volumetric_shadow_samples": 16,
                  "volumetric_ray_depth": 1},
    },
    "final": {
        "cycles": {"samples": 64, "volume_biased": True, "volume_step_rate": 1.0, "volume_bounces": 1,
                   "volume_max_steps": 1024, "use_denoising": True, "filter_width": PIXEL_FILTER_FINAL},
        # tile size 1: one froxel per pixel (tile 2 was blurrier); 64 anti-aliasing samples
        # gave nothing over 16 at four times the time (bench/bench_fidelity.py)
        "eevee": {"taa_render_samples": 16, "volumetric_tile_size": "1",
                  "volumetric_samples": 256, "volumetric_sample_distribution": 0.0,
                  "use_volumetric_shadows": True, "volumetric_shadow_samples": 32,
                  "volumetric_ray_depth": 1},
    },
}


QUALITY = Vocabulary("render quality", [
    Term("preview", "Preview", "Quick: few samples, coarse volume steps", value=_SETTINGS["preview"]),
    Term("final", "Final", "Clean: more samples, fine volume steps, one volume bounce", value=_SETTINGS["final"]),
])


def apply_quality(scene, name: str, samples: int | None = None) -> None:
    """Set ``scene``'s Cycles and EEVEE volume settings to preset ``name``; ``samples``
    overrides the sample count in both."""
    p = QUALITY.value(name)
    for key, value in p["cycles"].items():
        setattr(scene.cycles, key, value)
    for key, value in p["eevee"].items():
        setattr(scene.eevee, key, value)
    scene.render.filter_size = p["cycles"]["filter_width"]     # EEVEE's pixel filter, the same width
    # Blender's 8-bit output dither (noise of a grey level, on by default) costs EEVEE a fifth
    # of its sharpness against the reference integral (0.54 -> 0.67, bench/bench_fidelity.py)
    # and Cycles a little; a volume's smooth gradients do not band at 8 bits without it
    scene.render.dither_intensity = 0.0
    if samples:
        scene.cycles.samples = int(samples)
        scene.eevee.taa_render_samples = int(samples)
    scene.cycles.device = "CPU"          # (the view transform belongs to the look: shaders/looks.py)


def fit_eevee_range(scene, near: float, far: float) -> None:
    """Spend EEVEE's volume slices only between ``near`` and ``far`` (camera distances)."""
    scene.eevee.use_volume_custom_range = True
    scene.eevee.volumetric_start = max(near, 1e-4)
    scene.eevee.volumetric_end = max(far, near + 1e-3)
