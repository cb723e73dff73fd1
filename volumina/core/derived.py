"""Computing the named fields a multidimensional transfer function reads (the names of
core/transfer_tree.FIELDS) from a Volume, with their options in one place."""
from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass

import numpy as np

from . import distance as distances
from . import fields as field_math
from .channels import Channel, background_distance, border_color
from .errors import ParameterError
from .fields import GRADIENT_METHODS  # noqa: F401  (re-exported: the options name it)
from .transfer import PRESETS, preset
from .transfer_tree import FIELDS, is_label_field
from .vocabulary import Term, Vocabulary
from .volume import Volume

# Vector fields: attached as vector grids for shaders (not transfer-function inputs).
VECTOR_FIELDS = ("normal",)
DISTANCE_KINDS = Vocabulary("distance", [
    Term("point", "Point", "Distance to a focal point"),
    Term("plane", "Plane", "Signed distance to a plane"),
    Term("isosurface", "Iso-surface", "Signed distance to an iso-surface of the data"),
    Term("mesh", "Mesh", "Distance to a mesh (signed, negative inside, when it is closed)"),
])


@dataclass
class FieldOptions:
    """How derived fields are computed (gradient stencil, what distances measure to, visibility)."""
    gradient_method: str = "sobel27"          # 'central' (Eq. 3.4) or 'sobel27'
    distance_kind: str = "point"              # 'point', 'plane', 'isosurface' or 'mesh'
    distance_point: tuple = (0.0, 0.0, 0.0)   # world mm (focal point, or a point on the plane)
    distance_normal: tuple = (0.0, 0.0, 1.0)  # plane normal (world)
    iso_value: float = 300.0                  # iso-surface, data units
    mesh: tuple | None = None                 # (vertices (n, 3) world mm, faces (m, 3))
    mesh_signed: bool | None = None           # negative inside; None: when the mesh is closed
    view_direction: tuple = (0.0, 1.0, 0.0)   # visibility: world direction the camera looks
    visibility_preset: str = "ct-bone"        # opacity used to accumulate visibility
    background: tuple | None = None           # color distance: the background's stored (R, G, B); None: the
                                              # color around the subject (core.channels.border_color)
    line_pass: object = None                  # a faster exact EDT line pass (distance.squared_edt)
    gpu_edt: bool = False                     # Blender glue: use the GPU line pass (opt-in)

    def identity(self, names) -> str:
        """A key for what computing ``names`` with these options gives: every option that
        changes a value, the mesh by its vertices and faces (the line pass is how, not what:
        the GPU and CPU passes give the same distances)."""
        h = hashlib.blake2b(digest_size=16)
        plain = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name not in ("mesh", "line_pass")}
        h.update(json.dumps({"names": sorted(set(names)), **plain}, sort_keys=True, default=str).encode())
        for part in self.mesh or ():
            a = np.ascontiguousarray(part)
            h.update(str((a.shape, a.dtype.str)).encode())
            h.update(a.tobytes())
        return h.hexdigest()


def compute_fields(volume, names, options: FieldOptions | None = None, progress=None) -> dict:
    """{name: float32 (z, y, x), or (3, z, y, x) for a vector field} for each requested
    field name (labels excluded: they come with the study). A time series gets its fields
    frame by frame: (t, z, y, x) and (t, 3, z, y, x), every frame on the same grid."""
    if volume.is_time_series:
        frames = []
        n = volume.data.shape[0]
        for t in range(n):
            one = Volume(volume.data[t], spacing=volume.spacing, origin=volume.origin,
                         direction=volume.direction, modality=volume.modality, unit=volume.unit,
                         labels=volume.labels, atlas=volume.atlas, name=volume.name,
                         channels=[Channel(c.name, c.data[t], c.color, c.window) for c in volume.channels],
                         true_color=volume.true_color)
            step = (lambda f, what, t=t: progress((t + f) / n, f"frame {t + 1}/{n}: {what}")) if progress else None
            frames.append(compute_fields(one, names, options, step))
        return {k: np.stack([f[k] for f in frames]) for k in frames[0]}
    o = options or FieldOptions()
    out = {}
    names = [n for n in dict.fromkeys(names) if n != "scalar" and not is_label_field(n)]
    for i, name in enumerate(names):
        if name not in FIELDS and name not in VECTOR_FIELDS:
            raise ParameterError(f"unknown field '{name}'; choose from {', '.join([*FIELDS, *VECTOR_FIELDS])}")
        if name == "normal":
            out[name] = field_math.world_normals(volume, method=o.gradient_method)
        elif name == "gradient_magnitude":
            out[name] = field_math.gradient_magnitude(volume, method=o.gradient_method)
        elif name == "curvature":
            out[name] = field_math.curvature(volume, method=o.gradient_method)
        elif name == "distance":
            if o.distance_kind == "point":
                out[name] = distances.distance_to_point(volume, o.distance_point)
            elif o.distance_kind == "plane":
                out[name] = distances.distance_to_plane(volume, o.distance_point, o.distance_normal)
            elif o.distance_kind == "isosurface":
                out[name] = distances.distance_to_isosurface(volume, o.iso_value, line_pass=o.line_pass)
            elif o.distance_kind == "mesh":
                if o.mesh is None:
                    raise ParameterError("distance to a mesh needs the mesh (vertices, faces)")
                out[name] = distances.distance_to_mesh(volume, *o.mesh, signed=o.mesh_signed, line_pass=o.line_pass)
            else:
                raise ParameterError(f"unknown distance kind '{o.distance_kind}' "
                                     "(point, plane, isosurface or mesh)")
        elif name == "color_distance":
            if not volume.true_color:
                raise ParameterError("the color distance is a color study's (red, green and blue channels); this "
                                     "study has none")
            bg = np.asarray(o.background, np.float32) if o.background is not None else border_color(volume.channels)
            out[name] = background_distance(volume.channels, bg)
        elif name == "visibility":
            if o.visibility_preset not in PRESETS:
                raise ParameterError(f"unknown preset '{o.visibility_preset}' for visibility")
            out[name] = field_math.visibility(volume, preset(o.visibility_preset).opacity, o.view_direction)
        if progress:
            progress((i + 1) / len(names), f"computing {name}")
    return out

