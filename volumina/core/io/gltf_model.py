"""A colored, moving model as binary glTF 2.0 (.glb), written by hand because what it needs
is what trimesh's exporter lacks: float vertex colors (linear, as glTF's COLOR_0 is: the
colors are the data's, not rounded to 8 bits in linear light) and the phases of a cycle as
morph targets with a looping animation of their weights (each phase's shape in turn,
blended linearly between phases). Metres and +Y up as glTF says (mesh_files.LPS_TO_GLTF).
Checked by the Khronos glTF validator in the tests."""
from __future__ import annotations

import json
import struct

import numpy as np

from .mesh_files import LPS_TO_GLTF

ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963
FLOAT, UNSIGNED_INT = 5126, 5125


class _Buffer:
    """The one binary buffer of a .glb and its views and accessors."""

    def __init__(self):
        self.chunks: list[bytes] = []
        self.length = 0
        self.views: list[dict] = []
        self.accessors: list[dict] = []

    def add(self, array: np.ndarray, kind: str, target: int | None = None, bounds: bool = False) -> int:
        """An accessor of ``array`` (float32 or uint32), its kind 'SCALAR' or 'VEC3'; returns its index."""
        data = np.ascontiguousarray(array)
        raw = data.tobytes()
        view = {"buffer": 0, "byteOffset": self.length, "byteLength": len(raw)}
        if target is not None:
            view["target"] = target
        self.views.append(view)
        pad = (-len(raw)) % 4
        self.chunks.append(raw + b"\0" * pad)
        self.length += len(raw) + pad
        acc = {"bufferView": len(self.views) - 1, "componentType": UNSIGNED_INT if data.dtype == np.uint32 else FLOAT,
               "count": int(data.shape[0]), "type": kind}
        if bounds:
            flat = data.reshape(data.shape[0], -1)
            acc["min"] = [float(x) for x in flat.min(axis=0)]
            acc["max"] = [float(x) for x in flat.max(axis=0)]
        self.accessors.append(acc)
        return len(self.accessors) - 1


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Unit normals per vertex: the area-weighted mean of its faces' (a smooth surface)."""
    v = vertices[faces]
    fn = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    n = np.zeros_like(vertices)
    for c in range(3):
        np.add.at(n, faces[:, c], fn)
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return np.where(length > 0, n / np.maximum(length, 1e-30), [0.0, 1.0, 0.0])


def model_glb(model) -> bytes:
    """The .glb of a core/cardiac/lv_model.py LVModel (or anything with its fields): one
    node and mesh named ``model.name``, vertex colors under a white, non-metallic material,
    and its targets as morph targets played in a loop over ``model.seconds``."""
    to_gltf = LPS_TO_GLTF * 1e-3
    pos = (np.asarray(model.vertices, float) @ to_gltf.T).astype(np.float32)
    faces = np.asarray(model.faces, np.int64)
    normals = vertex_normals(pos.astype(float), faces).astype(np.float32)
    buf = _Buffer()
    attributes = {"POSITION": buf.add(pos, "VEC3", ARRAY_BUFFER, bounds=True),
                  "NORMAL": buf.add(normals, "VEC3", ARRAY_BUFFER),
                  "COLOR_0": buf.add(np.clip(model.colors, 0, 1).astype(np.float32), "VEC3", ARRAY_BUFFER)}
    primitive = {"attributes": attributes, "indices": buf.add(faces.reshape(-1).astype(np.uint32), "SCALAR",
                                                              ELEMENT_ARRAY_BUFFER, bounds=True),
                 "material": 0, "mode": 4}
    mesh = {"name": model.name, "primitives": [primitive]}
    doc = {"asset": {"version": "2.0", "generator": "Volumina"}, "scene": 0, "scenes": [{"nodes": [0]}],
           "nodes": [{"name": model.name, "mesh": 0}], "meshes": [mesh],
           "materials": [{"name": f"{model.name} colors", "pbrMetallicRoughness": {
               "baseColorFactor": [1.0, 1.0, 1.0, 1.0], "metallicFactor": 0.0, "roughnessFactor": 0.65}}]}
    if model.targets:
        targets = []
        for _, shape in model.targets:
            p = (np.asarray(shape, float) @ to_gltf.T).astype(np.float32)
            n = vertex_normals(p.astype(float), faces).astype(np.float32)
            targets.append({"POSITION": buf.add(p - pos, "VEC3", bounds=True), "NORMAL": buf.add(n - normals, "VEC3")})
        primitive["targets"] = targets
        mesh["weights"] = [0.0] * len(targets)
        mesh["extras"] = {"targetNames": [name for name, _ in model.targets]}
        doc["animations"] = [_cycle(buf, len(targets), model.seconds)]
    doc["buffers"] = [{"byteLength": buf.length}]
    doc["bufferViews"] = buf.views
    doc["accessors"] = buf.accessors
    return _glb(doc, b"".join(buf.chunks))


def _cycle(buf: _Buffer, n: int, seconds: list) -> dict:
    """The animation of the weights: target i fully on at its time, the first again after
    the last (one period on), so the cycle loops."""
    times = np.asarray(seconds, float) if len(seconds) == n else np.arange(n) * 0.05
    step = float(np.median(np.diff(times))) if n > 1 else 0.05
    keys = np.concatenate([times - times[0], [times[-1] - times[0] + max(step, 1e-3)]]).astype(np.float32)
    weights = np.concatenate([np.eye(n), np.eye(n)[:1]]).astype(np.float32).reshape(-1)
    sampler = {"input": buf.add(keys, "SCALAR", bounds=True), "output": buf.add(weights, "SCALAR"),
               "interpolation": "LINEAR"}
    return {"name": "cardiac cycle", "samplers": [sampler],
            "channels": [{"sampler": 0, "target": {"node": 0, "path": "weights"}}]}


def _glb(doc: dict, binary: bytes) -> bytes:
    text = json.dumps(doc, separators=(",", ":")).encode()
    text += b" " * ((-len(text)) % 4)
    total = 12 + 8 + len(text) + 8 + len(binary)
    return (struct.pack("<III", 0x46546C67, 2, total) + struct.pack("<II", len(text), 0x4E4F534A) + text
            + struct.pack("<II", len(binary), 0x004E4942) + binary)
