"""Blender operators: parse properties, call core, hand arrays to Blender, report."""
