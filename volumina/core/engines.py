"""The renderers a study can be drawn with, named once: Blender's two engines and Volumina's
two ray casters. ``value`` is the engine's id in Blender (``scene.render.engine``) or
Volumina's own."""
from __future__ import annotations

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
