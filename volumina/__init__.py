"""Volumina: CT/MRI volume and cardiac visualization for Blender.

Only register()/unregister() live here; importing this package does not import Blender, so
``core`` can be used (and tested) in plain Python.
"""


def register():
    from . import blender_glue
    blender_glue.register()


def unregister():
    from . import blender_glue
    blender_glue.unregister()
