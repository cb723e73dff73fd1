"""Volumina's core: plain NumPy techniques, never importing Blender modules."""
