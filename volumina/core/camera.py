"""Cameras for Volumina's own ray casters, as explicit matrices in world millimetres (LPS).

The convention is Blender's (and OpenGL's): in camera space the camera looks along -z with
+y up; ``view`` takes world mm to camera space. ``scale_mm`` (orthographic) and ``fov``
(perspective) span the larger image side, as Blender's ``ortho_scale`` and ``angle`` do
with the default sensor fit. Pixel rows run from the top of the image down.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import ParameterError

PROJECTIONS = ("ortho", "perspective")
MAX_IMAGE_SIZE = 16384


@dataclass(frozen=True)
class Camera:
    """A camera in world mm: ``view`` (world -> camera), orthographic (``scale_mm`` across) or perspective (``fov``
    radians)."""
    view: np.ndarray                 # 4x4 world mm -> camera
    projection: str = "ortho"
    scale_mm: float = 250.0          # orthographic: view width along the larger image side
    fov: float = math.radians(40.0)  # perspective: angle along the larger image side

    def __post_init__(self):
        view = np.asarray(self.view, float)
        if view.shape != (4, 4) or not np.all(np.isfinite(view)) or abs(np.linalg.det(view[:3, :3])) < 1e-9:
            raise ParameterError("the camera's view matrix must be a finite, invertible 4x4 matrix")
        object.__setattr__(self, "view", view)
        if self.projection not in PROJECTIONS:
            raise ParameterError(f"unknown projection '{self.projection}'; use 'ortho' or 'perspective'")
        if self.projection == "ortho" and not (np.isfinite(self.scale_mm) and self.scale_mm > 0):
            raise ParameterError("an orthographic camera needs a positive view width (scale_mm)")
        if self.projection == "perspective" and not (0 < self.fov < math.pi):
            raise ParameterError("a perspective camera needs a field of view between 0 and 180 degrees")

    @classmethod
    def look_at(cls, eye, target, up=(0.0, 0.0, 1.0), **kwargs) -> Camera:
        """A camera at ``eye`` looking at ``target`` (world mm) with ``up`` roughly up."""
        eye, target, up = (np.asarray(v, float) for v in (eye, target, up))
        f = target - eye
        if np.linalg.norm(f) == 0:
            raise ParameterError("the camera's eye and target are the same point")
        f /= np.linalg.norm(f)
        r = np.cross(f, up)
        if np.linalg.norm(r) < 1e-9:
            raise ParameterError("the camera's up vector is parallel to its view direction")
        r /= np.linalg.norm(r)
        u = np.cross(r, f)
        cam_to_world = np.eye(4)
        cam_to_world[:3, 0], cam_to_world[:3, 1], cam_to_world[:3, 2] = r, u, -f
        cam_to_world[:3, 3] = eye
        return cls(view=np.linalg.inv(cam_to_world), **kwargs)

    @property
    def camera_to_world(self) -> np.ndarray:
        """The inverse of ``view``: camera -> world mm."""
        return np.linalg.inv(self.view)

    @property
    def forward(self) -> np.ndarray:
        """Unit world direction the camera looks along."""
        f = -self.camera_to_world[:3, 2]
        return f / np.linalg.norm(f)

    def rays(self, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
        """World origins and unit directions (height * width, 3), row-major from the top
        left pixel, through pixel centres."""
        check_image_size(width, height)
        half_x, half_y = (0.5, 0.5 * height / width) if width >= height else (0.5 * width / height, 0.5)
        x = ((np.arange(width) + 0.5) / width * 2 - 1) * half_x
        y = (1 - (np.arange(height) + 0.5) / height * 2) * half_y
        px, py = np.meshgrid(x, y)
        px, py = px.ravel(), py.ravel()
        m = self.camera_to_world
        if self.projection == "ortho":
            local = np.stack([px * self.scale_mm, py * self.scale_mm, np.zeros_like(px)], axis=1)
            origins = local @ m[:3, :3].T + m[:3, 3]
            dirs = np.broadcast_to(self.forward, origins.shape).copy()
        else:
            t = 2 * math.tan(self.fov / 2)
            local = np.stack([px * t, py * t, -np.ones_like(px)], axis=1)
            dirs = local @ m[:3, :3].T
            dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
            origins = np.broadcast_to(m[:3, 3], dirs.shape).copy()
        return origins, dirs


def check_image_size(width, height, limit: int = MAX_IMAGE_SIZE) -> None:
    """Refuse image sizes that are not whole, positive and at most ``limit`` pixels."""
    if not all(isinstance(v, (int, np.integer)) for v in (width, height)):
        raise ParameterError("image width and height must be whole numbers of pixels")
    if width < 1 or height < 1:
        raise ParameterError(f"image size {width}x{height} is empty; use at least 1x1 pixels")
    if width > limit or height > limit:
        raise ParameterError(f"image size {width}x{height} exceeds the limit of {limit} pixels "
                             "per side; render smaller")
