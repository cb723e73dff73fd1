"""The renderers a study can be drawn with, named once: Blender's two engines and Volumina's
two ray casters. ``value`` is the engine's id in Blender (``scene.render.engine``) or
Volumina's own."""
from __future__ import annotations

from .io.limits import DEFAULT_BUDGET, gpu_budget, grid_budget
from .vocabulary import Term, Vocabulary

ENGINES = Vocabulary("render engine", [
    Term("cycles", "Cycles", "Blender's path tracer: physically based light in the volume", value="CYCLES"),
    Term("eevee", "EEVEE", "Blender's real-time engine: quick looks", value="BLENDER_EEVEE"),
    Term("volumina-gpu", "Volumina preview", "Volumina's GPU ray caster: the thesis's model, fast",
         value="VOLUMINA_GPU"),
    Term("volumina-ref", "Volumina reference", "Volumina's NumPy ray caster: the exact integral, slow "
         "(for checking)", value="VOLUMINA_REF"),
])
BLENDER_ENGINES = ("cycles", "eevee")
VOLUMINA_ENGINES = ("volumina-gpu", "volumina-ref")
USER_ENGINES = ("cycles", "eevee", "volumina-gpu")   # what end users are offered; the reference
#                                                      engine is a developer option

GPU_TEXTURE_AXIS = 2048      # voxels along each axis of a 3D texture every OpenGL 4.3 GPU takes


def voxel_budget(engine: str) -> tuple[int, int | None, str]:
    """(voxels, voxels along any one axis or None, why) a study gets by default for
    ``engine`` (a name in ENGINES): Cycles and EEVEE by this computer's memory
    (core/io/limits.py grid_budget), the GPU caster by its 3D texture, the NumPy reference
    caster 256^3."""
    ENGINES[engine]
    if engine == "volumina-gpu":
        return gpu_budget(), GPU_TEXTURE_AXIS, (f"the GPU engine takes at most {gpu_budget():,} voxels "
                                                f"and {GPU_TEXTURE_AXIS} along an axis")
    if engine == "volumina-ref":
        return DEFAULT_BUDGET, None, "the NumPy reference engine renders 256^3 voxels at most"
    return grid_budget(), None, (f"its grid would take more than an eighth of this computer's memory "
                                 f"({grid_budget():,} voxels as float32)")
