"""Educational object-order rendering (thesis 2.4.1, Fig. 2.7-2.8): a stack of textured
slices, axis-aligned or view-aligned, blended back to front on Blender's gpu module.

With few slices the slices show (Fig. 2.8a); with many the image approaches the ray
caster's (measured in tests/test_gpu_raycast.py). Post-classified 1D transfer functions,
emission-absorption, no shading: the point is the sampling pattern. Each slice's opacity is
corrected for its spacing along the pixel's ray, as the ray caster corrects for its step.
"""
from __future__ import annotations

import os

import numpy as np

from ..core.camera import Camera, check_image_size
from ..core.cast_settings import RAYCAST_LUT_SIZE
from ..core.classifier import value_domain
from ..core.errors import ParameterError
from ..core.transfer import TransferFunction1D
from ..core.volume import Volume
from .gpu_common import (
    TILE_LIMIT,
    camera_glsl,
    check_camera,
    compiled,
    draw_each,
    gpu_module,
    half_extent,
    read_pixels,
    reset_draw_state,
    texture,
)

MODES = ("axis", "view")
MAX_SLICES = 4096
_FRAG = os.path.join(os.path.dirname(__file__), "glsl", "slices_frag.glsl")
_STRUCT = """struct SliceParams {
  mat4 cam_to_world;
  mat4 world_to_index;
  vec4 tile;
  vec4 vol_shape4;
  vec4 camera4;
  vec4 plane;
  vec4 misc4;
};
"""
_NAMES = """
#define cam_to_world P.cam_to_world
#define world_to_index P.world_to_index
#define tile P.tile
#define vol_shape P.vol_shape4.xyz
#define half_extent P.camera4.xy
#define projection int(P.camera4.z)
#define spacing_mm P.camera4.w
#define plane P.plane
#define opacity_scale P.misc4.x
#define domain P.misc4.yz
"""


def slice_planes(volume: Volume, camera: Camera, slices: int, mode: str):
    """[(unit world normal, offset, spacing mm)] back to front: planes n . x = offset."""
    if mode not in MODES:
        raise ParameterError(f"unknown slicing '{mode}'; use 'axis' or 'view'")
    if not isinstance(slices, (int, np.integer)) or not 1 <= slices <= MAX_SLICES:
        raise ParameterError(f"the slice count must be a whole number from 1 to {MAX_SLICES}")
    fwd = camera.forward
    eye = camera.camera_to_world[:3, 3]
    inv = np.linalg.inv(volume.index_to_world())
    if mode == "axis":
        rows = inv[:3, :3]
        a = int(np.argmax([abs(rows[i] @ fwd) / np.linalg.norm(rows[i]) for i in range(3)]))
        length = np.linalg.norm(rows[a])
        normal = rows[a] / length
        n = volume.shape[a]
        ks = -0.5 + (np.arange(slices) + 0.5) * n / slices
        planes = [(normal, (k - inv[a, 3]) / length, n / slices / length) for k in ks]
    else:
        lo, hi = -0.5, np.asarray(volume.shape) - 0.5
        corners = np.array([[z, y, x, 1.0] for z in (lo, hi[0]) for y in (lo, hi[1]) for x in (lo, hi[2])])
        depth = (corners @ volume.index_to_world().T)[:, :3] @ fwd
        d0, d1 = depth.min(), depth.max()
        step = (d1 - d0) / slices
        planes = [(fwd, d0 + (j + 0.5) * step, step) for j in range(slices)]
    # back to front: farthest from the eye along the view first
    return sorted(planes, key=lambda p: -(p[1] - p[0] @ eye) / (p[0] @ fwd))


class GPUSliceRenderer:
    """A 1D transfer function's volume as a stack of textured slices."""

    def __init__(self, volume: Volume, tf: TransferFunction1D, lut_size: int = RAYCAST_LUT_SIZE):
        if not isinstance(volume, Volume) or not isinstance(tf, TransferFunction1D):
            raise ParameterError("slices need a Volume and a TransferFunction1D")
        self.gpu = gpu = gpu_module()
        self.volume, self.tf = volume, tf
        data = volume.frame(0)
        self.domain = value_domain(data)
        self.scalar = texture(gpu, data, "R32F", True)
        self.lut = texture(gpu, tf.lut(lut_size, self.domain)[None], "RGBA32F", True)
        with open(_FRAG) as f:
            frag = _NAMES + camera_glsl() + f.read()

        def make_info():
            info = gpu.types.GPUShaderCreateInfo()
            info.vertex_in(0, "VEC2", "pos")
            info.sampler(0, "FLOAT_3D", "f_scalar")
            info.sampler(1, "FLOAT_2D", "lut0")
            info.typedef_source(_STRUCT)
            info.uniform_buf(0, "SliceParams", "P")
            info.fragment_out(0, "VEC4", "frag_color")
            info.vertex_source("void main() { gl_Position = vec4(pos, 0.0, 1.0); }")
            info.fragment_source(frag)
            return info
        self.shader, self.batch = compiled(gpu, ("slices", _STRUCT, frag), make_info, "slice")

    def render(self, camera: Camera, width: int, height: int, slices: int = 64, mode: str = "axis",
               opacity_scale: float = 1.0, background=(0.0, 0.0, 0.0)) -> np.ndarray:
        """(height, width, 4) float32 like the ray caster's images."""
        check_image_size(width, height, limit=TILE_LIMIT)
        if not (np.isfinite(opacity_scale) and opacity_scale >= 0):
            raise ParameterError("the opacity scale must be a non-negative number")
        check_camera(self.volume, camera)
        planes = slice_planes(self.volume, camera, slices, mode)
        gpu, sh, vol = self.gpu, self.shader, self.volume
        m = np.linalg.inv(vol.index_to_world())
        w2i = m.copy()
        w2i[:3] = m[[2, 1, 0]]
        hx, hy = half_extent(camera, width, height)
        head = np.concatenate([np.asarray(camera.camera_to_world, np.float32).T.ravel(),
                               np.asarray(w2i, np.float32).T.ravel(),
                               [0, 0, width, height], [*reversed(vol.shape), 0]]).astype(np.float32)
        offscreen = gpu.types.GPUOffScreen(width, height, format="RGBA32F")
        try:
            with offscreen.bind():
                fb = gpu.state.active_framebuffer_get()
                fb.clear(color=(*(float(c) for c in background), 0.0))
                reset_draw_state(gpu)
                gpu.state.blend_set("ALPHA_PREMULT")
                gpu.state.viewport_set(0, 0, width, height)
                sh.bind()
                sh.uniform_sampler("f_scalar", self.scalar)
                sh.uniform_sampler("lut0", self.lut)
                ubo = draw_each(gpu, sh, self.batch, (
                    np.concatenate([head, np.array([hx, hy, float(camera.projection == "perspective"), spacing,
                                                    *normal, offset, opacity_scale, *self.domain, 0.0],
                                                   np.float32)]).tobytes()
                    for normal, offset, spacing in planes))
                gpu.state.blend_set("NONE")
                px = read_pixels(fb, width, height)
                del ubo
        finally:
            offscreen.free()
        return px.reshape(height, width, 4)[::-1].copy()
