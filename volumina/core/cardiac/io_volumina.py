"""Volumina's own cardiac contour formats, written atomically and read back.

JSON (``.json``)::

    {"format": "volumina-cardiac", "version": 1, "name": "...",
     "times_ms": [t_1, ..., t_P],
     "planes": [[origin xyz, u xyz, v xyz], ...],            one per slice, base to apex,
                                                             patient LPS mm, u and v unit
     "levels": [{"phases": [{"slices": [{"endo": [[x, y], ...] or null,
                                          "epi":  [[x, y], ...] or null}, ...]}, ...]}, ...]}

Contour points are slice-plane millimetres (point = origin + x u + y v), implicitly closed.

NPZ (``.npz``, read with ``allow_pickle=False``): ``planes`` (S, 3, 3), ``times_ms`` (P,),
``name`` (0-d string), and one (n, 2) array per present contour named
``endo_L_P_S`` / ``epi_L_P_S`` (0-based level, phase, slice), plus ``shape`` = [L, P, S].
"""
from __future__ import annotations

import json
import os

import numpy as np

from ..errors import VolumeReadError
from ..io.atomic import write_atomically
from .study import CardiacStudy

FORMAT = "volumina-cardiac"


def write_study(study: CardiacStudy, path: str) -> str:
    """Write ``study`` as Volumina's .json or .npz contours (the format above)."""
    if path.endswith(".json"):
        doc = {"format": FORMAT, "version": 1, "name": study.name,
               "times_ms": [float(t) for t in study.times], "planes": study.planes.tolist(),
               "levels": [{"phases": [{"slices": [
                   {"endo": None if study.endo[lv][ph][s] is None else np.asarray(study.endo[lv][ph][s]).tolist(),
                    "epi": None if study.epi[lv][ph][s] is None else np.asarray(study.epi[lv][ph][s]).tolist()}
                   for s in range(study.slices)]} for ph in range(study.phases)]} for lv in range(study.levels)]}

        def write(tmp):
            with open(tmp, "w") as f:
                json.dump(doc, f)
        return write_atomically(path, write)
    if path.endswith(".npz"):
        arrays = {"planes": study.planes, "times_ms": study.times, "name": np.array(study.name),
                  "shape": np.array([study.levels, study.phases, study.slices])}
        for lv in range(study.levels):
            for ph in range(study.phases):
                for s in range(study.slices):
                    for kind, src in (("endo", study.endo), ("epi", study.epi)):
                        if src[lv][ph][s] is not None:
                            arrays[f"{kind}_{lv}_{ph}_{s}"] = np.asarray(src[lv][ph][s], float)

        def write(tmp):
            with open(tmp, "wb") as f:
                np.savez_compressed(f, **arrays)
        return write_atomically(path, write)
    raise VolumeReadError(f"write cardiac studies as .json or .npz, not '{os.path.basename(path)}'")


def read_study(path: str) -> CardiacStudy:
    """Read Volumina's .json or .npz contours into a CardiacStudy (checked)."""
    if not os.path.isfile(path):
        raise VolumeReadError(f"no such file: {path}")
    try:
        if path.endswith(".json"):
            with open(path) as f:
                doc = json.load(f)
            if doc.get("format") != FORMAT:
                raise VolumeReadError(f"{path} is not a Volumina cardiac file (format '{doc.get('format')}')")
            levels = doc["levels"]
            endo = [[[None if sl["endo"] is None else np.asarray(sl["endo"], float) for sl in ph["slices"]]
                     for ph in lev["phases"]] for lev in levels]
            epi = [[[None if sl["epi"] is None else np.asarray(sl["epi"], float) for sl in ph["slices"]]
                    for ph in lev["phases"]] for lev in levels]
            return CardiacStudy(endo=endo, epi=epi, planes=np.asarray(doc["planes"], float),
                                times=np.asarray(doc["times_ms"], float), name=doc.get("name", ""),
                                meta={"source": "volumina-json", "file": path}).validate()
        if path.endswith(".npz"):
            with np.load(path, allow_pickle=False) as z:
                L, P, S = (int(v) for v in z["shape"])
                get = lambda k: np.asarray(z[k], float) if k in z.files else None  # noqa: E731
                endo = [[[get(f"endo_{lv}_{ph}_{s}") for s in range(S)] for ph in range(P)] for lv in range(L)]
                epi = [[[get(f"epi_{lv}_{ph}_{s}") for s in range(S)] for ph in range(P)] for lv in range(L)]
                return CardiacStudy(endo=endo, epi=epi, planes=z["planes"], times=z["times_ms"],
                                    name=str(z["name"]), meta={"source": "volumina-npz", "file": path}).validate()
    except (KeyError, TypeError, ValueError, json.JSONDecodeError) as err:
        raise VolumeReadError(f"{path} is not a valid Volumina cardiac file: {err}") from err
    raise VolumeReadError(f"read cardiac studies from .json or .npz, not '{os.path.basename(path)}'")
