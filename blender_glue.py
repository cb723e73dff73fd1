"""Registration of everything Blender sees: properties, operators, panels, menu, CLI."""
from __future__ import annotations

import bpy

from . import properties
from .operators import assess, cardiac, classify, component_edit, import_study, render, tree_edit
from .panels import assess_panel, cardiac_panel, classify_panel, study_panel

_CLASSES = (*import_study.CLASSES, *render.CLASSES, *classify.CLASSES, *tree_edit.CLASSES,
            *cardiac.CLASSES, *assess.CLASSES, *component_edit.CLASSES,
            *study_panel.CLASSES,
            *classify_panel.CLASSES, *cardiac_panel.CLASSES, *assess_panel.CLASSES)
_cli_handle = None


def register():
    global _cli_handle
    # The bpy module keeps Blender's bundled openvdb off sys.path until asked (core/vdb.py).
    bpy.utils.expose_bundled_modules()
    properties.register()
    for cls in _CLASSES:
        bpy.utils.register_class(cls)
    bpy.types.TOPBAR_MT_file_import.append(import_study.menu_import)
    from . import cli
    _cli_handle = bpy.utils.register_cli_command("volumina", cli.blender_command)


def unregister():
    global _cli_handle
    if _cli_handle is not None:
        bpy.utils.unregister_cli_command(_cli_handle)
        _cli_handle = None
    bpy.types.TOPBAR_MT_file_import.remove(import_study.menu_import)
    assess.free_previews()
    for cls in reversed(_CLASSES):
        bpy.utils.unregister_class(cls)
    properties.unregister()
