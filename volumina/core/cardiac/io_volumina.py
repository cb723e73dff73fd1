"""Volumina's own cardiac contour formats, written atomically and read back.

JSON (``.json``)::

    {"format": "volumina-cardiac", "version": 1, "name": "...",
     "times_ms": [t_1, ..., t_P],
     "septum_angle_deg": a,                                  optional: where the septum is
                                                             (core/cardiac/orientation.py)
     "ed_phase": i, "es_phase": j,                           optional, numbered from 1
     "planes": [[origin xyz, u xyz, v xyz], ...],            one per slice, base to apex,
                                                             patient LPS mm, u and v unit
     "levels": [{"phases": [{"slices": [{"endo": [[x, y], ...] or null,
                                          "epi":  [[x, y], ...] or null}, ...]}, ...]}, ...]}

Contour points are slice-plane millimetres (point = origin + x u + y v), implicitly closed.

NPZ (``.npz``, read with ``allow_pickle=False``): ``planes`` (S, 3, 3), ``times_ms`` (P,),
``name`` (0-d string), and one (n, 2) array per present contour named
``endo_L_P_S`` / ``epi_L_P_S`` (0-based level, phase, slice), plus ``shape`` = [L, P, S]
and optionally ``septum_angle_deg``, ``ed_phase``, ``es_phase`` (0-d, phases from 1).
"""
from __future__ import annotations

import json
import os
import zipfile
import zlib

import numpy as np

from ..errors import VolumeReadError
from ..io.atomic import write_atomically
from .study import CardiacStudy

FORMAT = "volumina-cardiac"
OPTIONAL = ("septum_angle_deg", "ed_phase", "es_phase")
MAX_JSON_BYTES = 64 << 20
MAX_CONTOUR_SLOTS = 100_000    # levels x phases x slices: 16 stress levels of a 60-phase, 100-slice cine


def write_study(study: CardiacStudy, path: str) -> str:
    """Write ``study`` as Volumina's .json or .npz contours (the format above)."""
    if path.endswith(".json"):
        doc = {"format": FORMAT, "version": 1, "name": study.name,
               "times_ms": [float(t) for t in study.times], "planes": study.planes.tolist(),
               **{k: study.meta[k] for k in OPTIONAL if study.meta.get(k) is not None},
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
                  "shape": np.array([study.levels, study.phases, study.slices]),
                  **{k: np.array(study.meta[k]) for k in OPTIONAL if study.meta.get(k) is not None}}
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
    """Read Volumina's .json or .npz contours into a CardiacStudy (checked; each contour's
    source is its place in the file)."""
    if not os.path.exists(path):
        raise VolumeReadError(f"no such file: {path}")
    if not os.path.isfile(path):
        raise VolumeReadError(f"'{path}' is not a regular file (a folder, pipe or device?); give a contour file")
    name = os.path.basename(path)
    try:
        if path.endswith(".json"):
            if os.path.getsize(path) > MAX_JSON_BYTES:
                raise VolumeReadError(f"{path} is larger than a contour file can be ({MAX_JSON_BYTES >> 20} MB)")
            if os.path.getsize(path) == 0:
                raise VolumeReadError(f"the contour file {path} is empty")
            with open(path, encoding="utf-8") as f:
                doc = json.load(f)
            if not isinstance(doc, dict) or doc.get("format") != FORMAT:
                raise VolumeReadError(f"{path} is not a Volumina cardiac file (no \"format\": \"{FORMAT}\")")
            levels = doc["levels"]

            def contour(sl, kind):
                return None if sl.get(kind) is None else np.asarray(sl[kind], float)
            endo = [[[contour(sl, "endo") for sl in ph["slices"]] for ph in lev["phases"]] for lev in levels]
            epi = [[[contour(sl, "epi") for sl in ph["slices"]] for ph in lev["phases"]] for lev in levels]
            sources = {(k, lv, ph, s): f"{name} levels[{lv}].phases[{ph}].slices[{s}].{k}"
                       for lv, lev in enumerate(levels) for ph, p in enumerate(lev["phases"])
                       for s, _ in enumerate(p["slices"]) for k in ("endo", "epi")}
            meta = {"source": "volumina-json", "file": path, **{k: doc[k] for k in OPTIONAL if k in doc}}
            return CardiacStudy(endo=endo, epi=epi, planes=np.asarray(doc["planes"], float),
                                times=np.asarray(doc["times_ms"], float), name=doc.get("name", ""),
                                meta=meta, sources=sources).validate()
        if path.endswith(".npz"):
            with np.load(path, allow_pickle=False) as z:
                L, P, S = (int(v) for v in z["shape"])
                if not (0 < L <= 16 and 0 < P <= 1000 and 0 < S <= 1000) or L * P * S > MAX_CONTOUR_SLOTS:
                    raise VolumeReadError(f"{path}: shape {[L, P, S]} declares {L * P * S:,} contour slots (levels x "
                                          f"phases x slices), not a plausible study (at most 16, 1000 and 1000, and "
                                          f"{MAX_CONTOUR_SLOTS:,} in all); correct its 'shape'")

                def get(k):
                    return np.asarray(z[k], float) if k in z.files else None
                endo = [[[get(f"endo_{lv}_{ph}_{s}") for s in range(S)] for ph in range(P)] for lv in range(L)]
                epi = [[[get(f"epi_{lv}_{ph}_{s}") for s in range(S)] for ph in range(P)] for lv in range(L)]
                sources = {(k, lv, ph, s): f"{name}:{k}_{lv}_{ph}_{s}" for lv in range(L) for ph in range(P)
                           for s in range(S) for k in ("endo", "epi")}
                meta = {"source": "volumina-npz", "file": path,
                        **{k: z[k].item() for k in OPTIONAL if k in z.files}}
                return CardiacStudy(endo=endo, epi=epi, planes=z["planes"], times=z["times_ms"],
                                    name=str(z["name"]), meta=meta, sources=sources).validate()
    except (KeyError, TypeError, ValueError, AttributeError, IndexError, json.JSONDecodeError, UnicodeDecodeError,
            zipfile.BadZipFile, EOFError, OSError, OverflowError, RecursionError, zlib.error) as err:
        what = f"missing {err}" if isinstance(err, KeyError) else str(err).splitlines()[0] if str(err) else \
            type(err).__name__
        raise VolumeReadError(f"{path} is not a valid Volumina cardiac file ({what}); write it with "
                              "core.cardiac.io_volumina.write_study or see its format") from err
    raise VolumeReadError(f"read cardiac studies from .json or .npz, not '{os.path.basename(path)}'")
