"""Libraries imported when first used, not when Volumina starts: the readers' and the mesh
library (measured with ``python -X importtime``: trimesh 0.41 s, pydicom 0.18 s, nibabel,
pynrrd, tifffile, mrcfile together about 0.3 s, on a start of about 2 s). A render of a
cached study, the UI's registration and every command that reads no such file pay none of
it. (colour-science and zarr are imported inside the functions that use them instead.)

Not Python's importlib.util.LazyLoader: its half-made module sits in sys.modules, and
Blender's add-on shutdown (addon_utils.disable_all) reads every module's ``__dict__`` there,
which would import them all at exit anyway."""
from __future__ import annotations

import importlib


class LazyModule:
    """Stands for the module ``name`` and imports it at its first attribute access;
    submodules are reached as attributes of a package that imports them (``pydicom.errors``)."""
    __slots__ = ("_name", "_module")

    def __init__(self, name: str):
        object.__setattr__(self, "_name", name)
        object.__setattr__(self, "_module", None)

    def _load(self):
        module = self._module
        if module is None:
            module = importlib.import_module(self._name)     # (the import lock makes this thread-safe)
            object.__setattr__(self, "_module", module)
        return module

    def __getattr__(self, attr):
        return getattr(self._load(), attr)

    def __setattr__(self, attr, value):       # (a test's monkeypatch reaches the module itself)
        setattr(self._load(), attr, value)

    def __delattr__(self, attr):
        delattr(self._load(), attr)

    def __repr__(self):
        return f"<lazy module '{self._name}'{' (loaded)' if self._module is not None else ''}>"


def lazy_module(name: str) -> LazyModule:
    """The module ``name``, imported at its first use."""
    return LazyModule(name)
