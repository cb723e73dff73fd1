"""Cardiac MRI: LV contours, wall parameters (thesis chapter 4), meshes and bull's-eye plots."""
