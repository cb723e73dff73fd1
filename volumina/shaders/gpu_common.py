"""What every GLSL pass on Blender's ``gpu`` module shares (the ray caster, the slice stacks,
the distance transform): initialising the module, compiling and keeping shaders, making
textures from arrays, drawing a full-screen quad once per parameter block, the GL state
the passes assume, and the camera-ray code and checks."""
from __future__ import annotations

import atexit
import math
import os

import numpy as np

from ..core import raycast
from ..core.camera import Camera
from ..core.errors import ParameterError, VoluminaError
from ..core.io.limits import gpu_budget

TILE_LIMIT = 4096          # offscreen side used for one batch of tiles


class GPUUnavailable(VoluminaError):
    """Blender's gpu module cannot draw here."""


def gpu_module():
    """The initialised ``gpu`` module, or a clear error."""
    try:
        import bpy  # (with the bpy module, gpu is importable once bpy is)
        import gpu
    except ImportError as err:
        raise GPUUnavailable("Blender's gpu module is not available in this Python; run inside "
                             "Blender or with the bpy module, or use the volumina-ref engine") from err
    if not hasattr(gpu, "init"):
        # Blender 5.0 and 5.1 have no gpu.init: their gpu module draws only with a window
        # ('GPU functions for drawing are not available in background mode'); 5.2 added it.
        if bpy.app.background:
            raise GPUUnavailable(f"Blender {bpy.app.version_string}'s gpu module does not draw in background mode "
                                 "(Blender 5.2 does); use Blender 5.2 or later, or the volumina-ref engine")
        return gpu
    try:
        gpu.init()
    except (SystemError, RuntimeError) as err:
        raise GPUUnavailable(f"the GPU could not be initialised ({err}); use the volumina-ref "
                             "engine (NumPy) instead") from err
    return gpu


# Every shader is compiled once per source and kept, with its full-screen quad, for the
# process. Freeing shaders spoilt later renders: after some shaders were freed, a new one
# could draw with another's state (measured: a pre-classified render after a compute pass
# and a post-classified render were freed came out wrong, max error 1.0; with shaders kept,
# right). It also saves recompiling when a batch of casters shares one tree shape.
_COMPILED: dict = {}


@atexit.register
def _release_compiled() -> None:
    """Free the kept shaders while Blender's GPU context still exists (atexit runs before
    the interpreter tears its modules down; freed later, they crash the exit)."""
    _COMPILED.clear()


def compiled(gpu, key, make_info, what: str, quad: bool = True):
    """(shader, full-screen quad batch or None) for ``key``, compiling ``make_info()`` the
    first time. ``what`` names the shader in the error a failed compile raises."""
    if key not in _COMPILED:
        try:
            shader = gpu.shader.create_from_info(make_info())
        except Exception as err:  # the driver's compile log: a bug here, not the user's input
            raise VoluminaError(f"the {what} shader did not compile: {err}") from err
        batch = None
        if quad:
            from gpu_extras.batch import batch_for_shader
            batch = batch_for_shader(shader, "TRI_STRIP", {"pos": ((-1, -1), (1, -1), (-1, 1), (1, 1))})
        _COMPILED[key] = (shader, batch)
    return _COMPILED[key]


_GRID_LIMIT: list = []
GRID_FORMATS = ("RGBA32F", "R32F")   # the caster's gradient-value and value textures, held together


def gpu_grid_limit() -> tuple[int, str]:
    """(voxels, why): the most voxels of a study this GPU's ray caster takes, found before
    a voxel is read: the memory share of core/io/limits.py gpu_budget (counting the
    textures too on a software renderer, whose textures are in this computer's memory),
    then the largest cube within it whose textures this GPU allocates, empty (drivers
    refuse a texture past their limit at once: Mesa's llvmpipe takes under 2 GiB a
    texture). Measured once per process; main thread only (Blender's GPU context)."""
    if not _GRID_LIMIT:
        gpu = gpu_module()
        software = gpu.platform.device_type_get() == "SOFTWARE"
        at_most = gpu_budget(software)
        n = max(1, round(at_most ** (1 / 3)))
        while n > 64:
            try:
                for fmt in GRID_FORMATS:          # the largest first: it is the one refused
                    tex = gpu.types.GPUTexture((n, n, n), format=fmt)
                    del tex
                break
            except (ValueError, RuntimeError, SystemError):
                n = int(n * 0.93)                 # 80 % of the voxels a try
        voxels = min(at_most, n ** 3)
        where = (f"{gpu.platform.renderer_get().split(' (')[0]} renders in software, its textures in this "
                 "computer's memory" if software else gpu.platform.renderer_get())
        _GRID_LIMIT.append((voxels, f"the GPU engine takes {voxels:,} voxels on this computer ({where}; textures and "
                            f"texels within an eighth of the memory and what the GPU allocates)"))
    return _GRID_LIMIT[0]


def texture(gpu, array: np.ndarray, fmt: str, linear: bool):
    a = np.ascontiguousarray(array, np.float32)
    spatial = a.shape[:-1] if fmt.startswith("RGBA") else a.shape   # channels last
    size = tuple(int(n) for n in reversed(spatial))
    try:
        tex = gpu.types.GPUTexture(size, format=fmt, data=gpu.types.Buffer("FLOAT", a.size, a.ravel()))
    except (ValueError, RuntimeError, SystemError) as err:
        raise ParameterError(f"the GPU refused a {'x'.join(map(str, size))} texture ({err}); "
                             "downsample the study (--max-voxels)") from err
    tex.filter_mode(linear)
    tex.extend_mode("EXTEND")
    return tex


def camera_glsl() -> str:
    with open(os.path.join(os.path.dirname(__file__), "glsl", "camera_ray.glsl")) as f:
        return f.read()


def draw_each(gpu, shader, batch, blocks):
    """Draw ``batch`` once per parameter block (bytes for the shader's uniform block 'P'),
    reusing one uniform buffer. Returns the buffer: keep it until the pixels are read, the
    driver may run the draws only then (freed earlier, they read garbage: seen on llvmpipe)."""
    ubo = None
    for data in blocks:
        if ubo is None:
            ubo = gpu.types.GPUUniformBuf(data)
            shader.uniform_block("P", ubo)
        else:
            ubo.update(data)
        batch.draw(shader)
    return ubo


def read_pixels(fb, width: int, height: int) -> np.ndarray:
    """The bound framebuffer's (height, width, 4) float32 pixels, bottom row first, sharing
    Blender's Buffer (numpy.array() copied it: 22-154 ms for 2048^2 pixels, against 0.3 ms;
    callers slice and stack the tiles, which copies once)."""
    return np.frombuffer(fb.read_color(0, 0, width, height, 4, 0, "FLOAT"), np.float32).reshape(height, width, 4)


def reset_draw_state(gpu) -> None:
    """The GL state our full-screen passes assume, whatever Blender's own drawing (EEVEE,
    the viewport) left behind in the shared context: no blending, depth test, culling or
    scissor."""
    gpu.state.blend_set("NONE")
    gpu.state.depth_test_set("NONE")
    gpu.state.depth_mask_set(False)
    gpu.state.face_culling_set("NONE")
    gpu.state.scissor_test_set(False)


def check_camera(volume, camera):
    """The reference's checks (camera inside the volume, nothing in view), on a coarse grid
    of rays: cheap, and the same messages."""
    raycast.ray_segments(volume, camera, 33, 33)


def half_extent(cam: Camera, width, height):
    hx, hy = (0.5, 0.5 * height / width) if width >= height else (0.5 * width / height, 0.5)
    f = cam.scale_mm if cam.projection == "ortho" else 2 * math.tan(cam.fov / 2)
    return (hx * f, hy * f)
