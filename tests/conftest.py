"""Test set-up: load the repository as the package ``volumina``; Blender tests share one
registered bpy session on an empty factory scene, with the cache in a temporary folder."""
import os
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "tools"))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import bootstrap  # noqa: E402

bootstrap.load_package()

SHARED = os.path.join(ROOT, "..", "shared")
SUNNYBROOK = os.path.join(SHARED, "data", "sunnybrook", "SC-HF-I-2", "dicom")


@pytest.fixture(scope="session")
def bl(tmp_path_factory):
    """The bpy module with Volumina registered (once per test session)."""
    os.environ["VOLUMINA_CACHE"] = str(tmp_path_factory.mktemp("cache"))
    import bpy
    import volumina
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
    yield bpy.context.scene


@pytest.fixture(scope="session")
def openvdb():
    """Blender's bundled OpenVDB module (made importable by bpy)."""
    import bpy
    bpy.utils.expose_bundled_modules()
    import openvdb as vdb
    return vdb
