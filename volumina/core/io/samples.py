"""Sample studies: the InVesalius example CT head when installed, else the phantom."""
from __future__ import annotations

import glob
import os

from ..errors import ParameterError, VolumeReadError
from ..vocabulary import Term, Vocabulary
from .cells import cells_sample
from .inv3 import read_inv3
from .phantom import ct_head_phantom

SAMPLES = Vocabulary("sample", [
    Term("ct-head", "CT head", "The InVesalius example CT head (the phantom when it is not installed)"),
    Term("phantom", "Phantom", "A synthetic CT head in HU"),
    Term("cells", "Cells (2 channels)", "Fluorescent cells: nuclei and membranes, each channel in its own color"),
])
_CT_HEAD_GLOBS = (
    "/usr/share/doc/invesalius-examples/examples/Cranium.inv3",
    "/usr/share/invesalius*/examples/Cranium.inv3",
    "/usr/local/share/doc/invesalius-examples/examples/Cranium.inv3",
)


def ct_head_path() -> str | None:
    """Path of the sample CT head (Debian package invesalius-examples), or None.
    ``VOLUMINA_CT_HEAD`` overrides the search."""
    env = os.environ.get("VOLUMINA_CT_HEAD")
    if env:
        if not os.path.isfile(env):
            raise VolumeReadError(f"VOLUMINA_CT_HEAD='{env}' is not a file; point it at Cranium.inv3 or unset it "
                                  "(the built-in phantom is used when no CT head is installed)")
        return env
    for pattern in _CT_HEAD_GLOBS:
        hits = sorted(glob.glob(pattern))
        if hits:
            return hits[0]
    return None


def load_sample(name: str = "ct-head", phantom_size: int = 128):
    """Load a sample study. 'ct-head' falls back to the phantom when it is not installed;
    the returned Volume's meta['sample'] says which one it is."""
    if name not in SAMPLES:
        raise ParameterError(f"unknown sample '{name}'; choose one of {', '.join(SAMPLES)}")
    if name == "cells":
        return cells_sample(max(32, min(phantom_size, 256)))
    path = ct_head_path() if name == "ct-head" else None
    if path:
        vol = read_inv3(path)
        vol.meta["sample"] = "ct-head"
        vol.name = "CT head"
    else:
        vol = ct_head_phantom(phantom_size)
        vol.meta["sample"] = "phantom"
    return vol
