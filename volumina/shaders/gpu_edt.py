"""The exact distance transform's line passes (the lower envelope of parabolas, Felzenszwalb
& Huttenlocher) as a compute shader on Blender's ``gpu`` module: one invocation per line,
the same algorithm as core/edt.py's ``envelope_pass``, in slabs so memory stays bounded.

core/edt.squared_edt takes it as ``line_pass`` (core itself never imports gpu); the
Blender glue hands it in when asked (operators/classify.py). Results equal the NumPy passes
(tested on random features, iso-surfaces and meshes). On this 2-core machine's llvmpipe
it is now about as fast as core/edt.py (BENCHMARKS.md); it is meant for hardware GPUs.
"""
from __future__ import annotations

import numpy as np

from .gpu_common import compiled, gpu_module

SLAB_ELEMENTS = 1 << 23           # voxels per uploaded slab (32 MB of float32)
GROUP = 8
BIG = 1e20

_SRC = """
// lines along texel axis LINE_AXIS (0: x, 1: y, 2: z) of img; the invocation's two other
// coordinates (a, b), in texel-axis order, pick the line
void main()
{
  ivec2 gid = ivec2(gl_GlobalInvocationID.xy);
  ivec3 size = imageSize(img);
  int a = gid.x, b = gid.y;
  int na = (LINE_AXIS == 0) ? size.y : size.x;
  int nb = (LINE_AXIS == 2) ? size.y : size.z;
  if (a >= na || b >= nb) {
    return;
  }
  int v[NL];
  float zz[NL + 1];
  int k = 0;
  v[0] = 0;
  zz[0] = -1e30;
  zz[1] = 1e30;
  for (int q = 1; q < NL; q++) {
    float fq = imageLoad(img, at(a, b, q)).r + float(q * q);
    float s = 0.0;
    while (true) {
      int p = v[k];
      float fp = imageLoad(img, at(a, b, p)).r + float(p * p);
      s = (fq - fp) / (2.0 * float(q - p));
      if (s <= zz[k] && k > 0) {
        k--;
      }
      else {
        break;
      }
    }
    k++;
    v[k] = q;
    zz[k] = s;
    zz[k + 1] = 1e30;
  }
  float outv[NL];
  int outl[NL];
  k = 0;
  for (int q = 0; q < NL; q++) {
    while (zz[k + 1] < float(q)) {
      k++;
    }
    int p = v[k];
    outv[q] = float((q - p) * (q - p)) + imageLoad(img, at(a, b, p)).r;
#ifdef LABELS
    vec2 hl = imageLoad(lab, at(a, b, p)).rg;      // index = hi * 4096 + lo, both exact floats
    outl[q] = int(hl.x) * 4096 + int(hl.y);
#endif
  }
  for (int q = 0; q < NL; q++) {
    imageStore(img, at(a, b, q), vec4(min(outv[q], 1e20)));
#ifdef LABELS
    int hi = outl[q] >> 12;                         // floor division, also for -1
    imageStore(lab, at(a, b, q), vec4(float(hi), float(outl[q] - hi * 4096), 0.0, 0.0));
#endif
  }
}
"""


class GPULinePass:
    """``line_pass(d, axis, s2, nearest)`` for core.distance.squared_edt."""

    def __init__(self):
        self.gpu = gpu_module()

    def _shader(self, line_axis: int, n: int, labels: bool):
        gpu = self.gpu

        def make_info():
            info = gpu.types.GPUShaderCreateInfo()
            info.image(0, "R32F", "FLOAT_3D", "img", qualifiers={"READ", "WRITE"})
            if labels:
                # indices as two exact floats (Blender uploads float textures only)
                info.image(1, "RG32F", "FLOAT_3D", "lab", qualifiers={"READ", "WRITE"})
                info.define("LABELS", "1")
            info.define("LINE_AXIS", str(line_axis))
            info.define("NL", str(n))
            at = {0: "ivec3(q, a, b)", 1: "ivec3(a, q, b)", 2: "ivec3(a, b, q)"}[line_axis]
            info.define("at(a, b, q)", at)
            info.local_group_size(GROUP, GROUP, 1)
            info.compute_source(_SRC)
            return info
        return compiled(gpu, ("edt", line_axis, n, labels), make_info, "GPU distance-transform",
                        quad=False)[0]

    def __call__(self, d: np.ndarray, axis: int, s2: float, nearest: np.ndarray | None = None) -> None:
        """In place: d[...] = min over the line along array ``axis`` (0: z, 1: y, 2: x) of
        d[p] + s2 (q - p)^2, and ``nearest`` follows the minimiser."""
        if axis not in (0, 1, 2):
            raise ValueError("array axes are 0 (z), 1 (y) and 2 (x)")
        gpu = self.gpu
        n = d.shape[axis]
        other = d.shape[1] if axis == 0 else d.shape[0]             # the axis slabs cut
        # slabs of at most 1/16 of the volume: a slab lives four times over (array, upload
        # buffer, texture, read-back), so that stays a quarter of a float32 copy
        slab = min(SLAB_ELEMENTS, max(1 << 16, d.size // 16))
        per = max(1, slab // max(1, d.size // other))
        shader = self._shader({0: 2, 1: 1, 2: 0}[axis], n, nearest is not None)
        for s0 in range(0, other, per):
            s1 = min(other, s0 + per)
            sl = (slice(None), slice(s0, s1)) if axis == 0 else (slice(s0, s1),)
            block = np.ascontiguousarray(d[sl], np.float32) / np.float32(s2)
            size = tuple(reversed(block.shape))                      # texel (x, y, z)
            tex = gpu.types.GPUTexture(size, format="R32F",
                                       data=gpu.types.Buffer("FLOAT", block.size, block.ravel()))
            shader.bind()
            shader.image("img", tex)
            if nearest is not None:
                hi, lo = np.divmod(np.ascontiguousarray(nearest[sl], np.int64), 4096)
                pair = np.stack([hi, lo], axis=-1).astype(np.float32)
                ltex = gpu.types.GPUTexture(size, format="RG32F",
                                            data=gpu.types.Buffer("FLOAT", pair.size, pair.ravel()))
                shader.image("lab", ltex)
            na = size[1] if axis == 2 else size[0]
            nb = size[1] if axis == 0 else size[2]
            gpu.compute.dispatch(shader, -(-na // GROUP), -(-nb // GROUP), 1)
            out = np.asarray(tex.read(), np.float32).reshape(block.shape)
            d[sl] = np.minimum(out, BIG) * np.float32(s2)
            if nearest is not None:
                pair = np.asarray(ltex.read(), np.float32).reshape(*block.shape, 2)
                nearest[sl] = pair[..., 0].astype(np.int64) * 4096 + pair[..., 1].astype(np.int64)
            del tex, out
