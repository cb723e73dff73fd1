"""Run in a fresh Python (tests/test_extension.py): install the built zip with Blender's own
operator, import a study through the installed operator, disable; twice. Prints CHECK lines."""
import os
import sys

import bpy

zip_path, study = sys.argv[1], sys.argv[2]
bpy.ops.wm.read_factory_settings(use_empty=True)
for attempt in (1, 2):
    result = bpy.ops.extensions.package_install_files(
        filepath=zip_path, repo="user_default", enable_on_install=True)
    assert result == {"FINISHED"}, result
    module = "bl_ext.user_default.volumina"
    assert module in bpy.context.preferences.addons, list(bpy.context.preferences.addons.keys())
    before = set(bpy.data.objects.keys())
    assert bpy.ops.volumina.import_volume(filepath=study) == {"FINISHED"}
    obj = bpy.context.view_layer.objects.active
    made = set(bpy.data.objects.keys()) - before      # the study, and its camera in a scene without one
    assert obj.type == "VOLUME" and obj.volumina.is_study and obj.name in made
    assert made <= {obj.name, "Volumina Camera"}, made
    cache = bpy.utils.extension_path_user(module, path="cache")
    assert os.path.isdir(cache) and os.listdir(cache), cache
    assert obj.data.filepath.startswith(cache)
    print(f"CHECK import {attempt} {obj.name} {tuple(obj.volumina.dims)} cache={cache}", flush=True)
    bpy.ops.preferences.addon_disable(module=module)
    assert not hasattr(bpy.ops.volumina, "import_volume") or module not in bpy.context.preferences.addons
    print(f"CHECK disabled {attempt}", flush=True)
