"""Tests of this folder run in Blender (the bpy module): bpy is imported first, so Blender's
own modules (mathutils, gpu) and Volumina's services import at module level."""
import bpy  # noqa: F401
