"""Blender panels: drawing only, never computing."""
