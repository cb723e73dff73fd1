"""Framing a study: its true extent in the scene, and a camera and key light aimed at it.

The extent is the study's own voxel box (voxel centres at whole indices, the box from -0.5
to n - 0.5 on each axis) through its grid transform and the object's world matrix, not
Blender's bounding box, which rounds a volume up to 8-voxel leaves (a 25-slice study
framed by that box sits visibly off centre).
"""
from __future__ import annotations

import math

import bpy
import numpy as np
from mathutils import Matrix, Vector

from ..core.engines import BLENDER_ENGINES, ENGINES
from ..core.errors import VoluminaError
from ..shaders.render_presets import fit_eevee_range

VIEW_DIRECTION = Vector((0.55, -1.0, 0.3)).normalized()  # from the study toward the camera
CAMERA_NAME, LIGHT_NAME = "Volumina Camera", "Volumina Key Light"


def study_corners(obj) -> np.ndarray:
    """(8, 3) world corners of the study's voxel box."""
    data = obj.data
    if not data.grids.is_loaded:
        data.grids.load()
    grid = data.grids.get("value") or data.grids.get("density") or (data.grids[0] if len(data.grids) else None)
    if grid is None:
        raise VoluminaError(f"the study '{obj.name}' has no grids loaded; import it again")
    nx, ny, nz = obj.volumina.dims
    index_to_object = np.array(grid.matrix_object)
    # VDB index (i, j, k) is the array's (z, y, x) (core/vdb.py)
    corners = np.array([[i, j, k, 1.0] for i in (-0.5, nz - 0.5) for j in (-0.5, ny - 0.5) for k in (-0.5, nx - 0.5)])
    world = np.array(obj.matrix_world) @ index_to_object @ corners.T
    return world[:3].T


def world_bounds(obj):
    """(lo, hi) world corners of the study's axis-aligned extent."""
    c = study_corners(obj)
    return Vector(c.min(axis=0)), Vector(c.max(axis=0))


def view_of(obj) -> tuple[Vector, Vector]:
    """(direction from the study toward the camera, the camera's up) for framing ``obj``: a
    single slice (a 2D image, a cine frame) is seen face on as DICOM viewers show it (its
    rows running down, its columns to the right: from the side its row x column normal points
    away from), a volume from VIEW_DIRECTION with its head up."""
    nx, ny, nz = obj.volumina.dims
    if nz != 1 or nx == 1 or ny == 1:
        return VIEW_DIRECTION, Vector((0.0, 0.0, 1.0))
    if not obj.data.grids.is_loaded:
        obj.data.grids.load()
    grid = obj.data.grids.get("value") or (obj.data.grids[0] if len(obj.data.grids) else None)
    if grid is None:
        return VIEW_DIRECTION, Vector((0.0, 0.0, 1.0))
    axes = (obj.matrix_world @ Matrix(grid.matrix_object)).to_3x3()
    col, row = axes.col[1].normalized(), axes.col[2].normalized()       # index (z, y, x): y between rows
    return -row.cross(col).normalized(), -col


def frame_study(scene, obj, fov_deg: float = 30.0):
    """Aim a "Volumina Camera" at ``obj``, fitting its voxel box (the lights belong to the
    look: services/looks.py), from view_of's side. Returns the camera and the (near, far)
    distances that enclose the study."""
    view, view_up = view_of(obj)
    corners = [Vector(c) for c in study_corners(obj)]
    lo = Vector([min(c[i] for c in corners) for i in range(3)])
    hi = Vector([max(c[i] for c in corners) for i in range(3)])
    centre, radius = (lo + hi) / 2, (hi - lo).length / 2
    cam = bpy.data.objects.get(CAMERA_NAME)
    if cam is None or cam.type != "CAMERA":
        cam = bpy.data.objects.new(CAMERA_NAME, bpy.data.cameras.new(CAMERA_NAME))
    if cam.name not in scene.collection.objects:
        scene.collection.objects.link(cam)
    cam.data.angle = math.radians(fov_deg)
    rot = _looking(-view, view_up)
    tan_half = math.tan(cam.data.angle / 2) / 1.06          # 6 % margin
    # Closest distance at which all eight corners fit the (square) frame, centred on the box
    right, up = rot @ Vector((1, 0, 0)), rot @ Vector((0, 1, 0))
    distance = 0.0
    for c in corners:
        rel = c - centre
        towards = rel.dot(view)
        spread = max(abs(rel.dot(right)), abs(rel.dot(up)))
        distance = max(distance, towards + spread / tan_half)
    eye = centre + view * distance
    # In perspective the near corners spread more than the far ones, so the box's image is
    # not centred on its centre's: turn the camera toward the middle of the corners' image
    # and move it to fit them, a few times (each turn changes the image a little less).
    for _ in range(6):
        forward, right, up = rot @ Vector((0, 0, -1)), rot @ Vector((1, 0, 0)), rot @ Vector((0, 1, 0))
        u = [(c - eye).dot(right) / (c - eye).dot(forward) for c in corners]
        v = [(c - eye).dot(up) / (c - eye).dot(forward) for c in corners]
        mid_u, mid_v = (max(u) + min(u)) / 2, (max(v) + min(v)) / 2
        half = max(max(u) - min(u), max(v) - min(v)) / 2
        target = (forward + right * mid_u + up * mid_v).normalized()
        rot = _looking(target, view_up)
        # moving along the view changes the corners' spread nearly in proportion
        along = (centre - eye).dot(target)
        eye = eye + target * (along - along * half / tan_half)
    distance = (centre - eye).length
    cam.matrix_world = Matrix.Translation(eye) @ rot.to_4x4()
    cam.data.clip_start = distance * 0.01
    cam.data.clip_end = distance * 4
    scene.camera = cam
    return cam, (distance - radius, distance + radius)


def _looking(forward: Vector, up: Vector) -> Matrix:
    """A camera rotation looking along ``forward`` with ``up`` (made orthogonal) up."""
    f = forward.normalized()
    u = (up - f * up.dot(f))
    if u.length < 1e-6:
        return f.to_track_quat("-Z", "Y").to_matrix()
    u.normalize()
    r = f.cross(u)
    return Matrix((r, u, -f)).transposed()


def set_world_background(scene, color, strength: float) -> None:
    """The world's background color and strength (a world is made when the scene has none)."""
    if scene.world is None:
        scene.world = bpy.data.worlds.new("Volumina World")
    bg = scene.world.node_tree.nodes.get("Background")
    if bg is not None:
        bg.inputs["Color"].default_value = (*color, 1.0)
        bg.inputs["Strength"].default_value = strength



# Blender's startup scene, recognised by what it is untouched: a 2 m cube at the origin, a
# camera at (7.36, -6.93, 4.96). A study of a few dm at the origin sits inside that cube, and
# that camera sees it small, off centre.
_STARTUP_CAMERA_AT = Vector((7.3589, -6.9258, 4.9583))


def _is_startup_cube(obj) -> bool:
    return (obj.type == "MESH" and obj.name == "Cube" and len(obj.data.vertices) == 8
            and obj.matrix_world.translation.length < 1e-6 and all(abs(d - 2.0) < 1e-6 for d in obj.dimensions))


def _is_startup_camera(obj) -> bool:
    return (obj is not None and obj.type == "CAMERA" and obj.name == "Camera"
            and (obj.matrix_world.translation - _STARTUP_CAMERA_AT).length < 1e-3)


def frame_for_view(context, obj):
    """Frame Study: the Volumina camera aimed at ``obj`` becomes the scene camera, EEVEE's
    volume range fits it (the user's own cameras are not moved)."""
    context.view_layer.update()
    cam, (near, far) = frame_study(context.scene, obj)
    fit_eevee_range(context.scene, near, far)
    context.view_layer.update()
    return cam


def settle_in_scene(context, obj) -> list[str]:
    """After an import from the UI: what of Blender's startup scene would spoil the study's
    picture is put aside, and said. The startup Cube around the study is hidden (viewport
    and render; unhide it in the Outliner); the study is framed when the scene has no camera
    or only the startup one. A scene of the user's own is left as it is."""
    said = []
    context.view_layer.update()
    lo, hi = world_bounds(obj)
    for other in list(context.scene.objects):
        if _is_startup_cube(other) and not other.hide_render and all(lo[i] < 1.0 and hi[i] > -1.0 for i in range(3)):
            other.hide_render = True
            other.hide_set(True)
            said.append("hid Blender's startup Cube, which surrounds the study (unhide it in the Outliner)")
    if context.scene.camera is None or _is_startup_camera(context.scene.camera):
        frame_for_view(context, obj)
        said.append(f"framed it with the '{CAMERA_NAME}'")
    return said


def preview_in_view(context, space, obj, renderer: str) -> str:
    """Preview: the 3D view ``space`` shows the study rendered, through the scene camera
    (the study framed first when the scene has none), in ``renderer`` when it is one of
    Blender's engines and in EEVEE otherwise (Volumina's own engines make images, not
    viewports). Pressed again, solid shading comes back. Returns what it did, in a line."""
    if space.shading.type == "RENDERED":
        space.shading.type = "SOLID"
        return "the 3D view is back in solid shading"
    engine = renderer if renderer in BLENDER_ENGINES else "eevee"
    context.scene.render.engine = ENGINES.value(engine)
    framed = context.scene.camera is None
    if framed:
        frame_for_view(context, obj)
    space.region_3d.view_perspective = "CAMERA"
    space.shading.type = "RENDERED"
    return (f"the 3D view shows the study rendered in {ENGINES[engine].label} through "
            f"'{context.scene.camera.name}'" + (", framed for it" if framed else "")
            + ("" if engine == renderer else f" ({ENGINES[renderer].label} renders images only)"))
