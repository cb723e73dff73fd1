"""Test set-up. Tests are grouped by layer: core/ (NumPy only, no bpy), blender/ (the bpy
module in background mode) and gpu/ (Blender's gpu module: software OpenGL here); the
markers 'blender' and 'gpu' follow the folders. Blender tests share one registered bpy
session on an empty factory scene, with the cache in a temporary folder."""
import os
import sys

import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))   # tests/helpers

from helpers.paths import ROOT  # noqa: E402

sys.path.insert(0, ROOT)


def pytest_collection_modifyitems(config, items):
    for item in items:
        parts = os.path.relpath(str(item.fspath), os.path.dirname(__file__)).split(os.sep)
        if parts[0] == "blender":
            item.add_marker(pytest.mark.blender)
        elif parts[0] == "gpu":
            item.add_marker(pytest.mark.blender)
            item.add_marker(pytest.mark.gpu)


@pytest.fixture(scope="session")
def bl(tmp_path_factory):
    """The bpy module with Volumina registered (once per test session)."""
    os.environ["VOLUMINA_CACHE"] = str(tmp_path_factory.mktemp("cache"))
    import bpy  # noqa: PLC0415 -- only Blender tests pay for importing Blender

    import volumina  # noqa: PLC0415
    volumina.register()
    yield bpy
    volumina.unregister()


@pytest.fixture
def scene(bl):
    """An empty scene for one test."""
    bpy = bl
    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj)
    for coll in (bpy.data.volumes, bpy.data.materials, bpy.data.images, bpy.data.cameras,
                 bpy.data.lights):
        for block in list(coll):
            coll.remove(block)
    settings = bpy.context.scene.volumina_render
    for prop in settings.bl_rna.properties.keys():
        if prop != "rna_type":
            settings.property_unset(prop)           # Volumina's render settings back to their defaults
    yield bpy.context.scene


@pytest.fixture(scope="session")
def openvdb(bl):
    """Blender's bundled OpenVDB module (made importable by bpy)."""
    import openvdb as vdb  # noqa: PLC0415
    return vdb
