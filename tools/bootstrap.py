"""Import the repository root as the Python package ``volumina``.

The repository root is the extension itself (Blender installs it as
``bl_ext.<repo>.volumina``); scripts, tests and benchmarks outside Blender's extension system
load it under the plain name ``volumina`` with this, whatever the checkout's folder is called.
"""
from __future__ import annotations

import importlib.util
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def load_package(name: str = "volumina"):
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(
        name, os.path.join(ROOT, "__init__.py"), submodule_search_locations=[ROOT])
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module
