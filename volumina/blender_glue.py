"""Registration of everything Blender sees: properties, operators, panels, the import menu,
the command line (``blender -c volumina``) and the handler that drops stale analyses."""
from __future__ import annotations

import bpy

from . import cli, panels, properties
from .operators import assess, cardiac, channels, classify, cutters, import_study, render, surfaces, tree_edit
from .services import assessment, previews, study_object

_CLASSES = (*import_study.CLASSES, *channels.CLASSES, *surfaces.CLASSES, *render.CLASSES, *classify.CLASSES,
            *tree_edit.CLASSES, *cutters.CLASSES, *cardiac.CLASSES, *assess.CLASSES, *panels.CLASSES)
_cli_handle = None


@bpy.app.handlers.persistent
def _drop_stale_analyses(scene, depsgraph=None):
    assessment.drop_stale(bpy.context)


@bpy.app.handlers.persistent
def _restore_pictures_after_load(filepath=None):
    """Previews live in memory: after a file opens, remake its studies' thumbnails and
    histograms one study per timer tick, so the file opens at once (not in background mode,
    which has no panels)."""
    if bpy.app.background:
        return
    steps = study_object.restore_study_pictures(bpy.context.scene)

    def tick():
        if steps:
            steps.pop(0)()
        return 0.05 if steps else None
    if steps:
        bpy.app.timers.register(tick, first_interval=0.1)


def register():
    global _cli_handle
    # The bpy module keeps Blender's bundled openvdb off sys.path until asked (core/vdb.py).
    bpy.utils.expose_bundled_modules()
    properties.register()
    for cls in _CLASSES:
        bpy.utils.register_class(cls)
    bpy.types.TOPBAR_MT_file_import.append(import_study.menu_import)
    bpy.app.handlers.depsgraph_update_post.append(_drop_stale_analyses)
    bpy.app.handlers.load_post.append(_restore_pictures_after_load)
    _cli_handle = bpy.utils.register_cli_command("volumina", cli.blender_command)


def unregister():
    global _cli_handle
    if _cli_handle is not None:
        bpy.utils.unregister_cli_command(_cli_handle)
        _cli_handle = None
    if _drop_stale_analyses in bpy.app.handlers.depsgraph_update_post:
        bpy.app.handlers.depsgraph_update_post.remove(_drop_stale_analyses)
    if _restore_pictures_after_load in bpy.app.handlers.load_post:
        bpy.app.handlers.load_post.remove(_restore_pictures_after_load)
    bpy.types.TOPBAR_MT_file_import.remove(import_study.menu_import)
    assessment.clear_results()
    previews.free()
    for cls in reversed(_CLASSES):
        bpy.utils.unregister_class(cls)
    properties.unregister()
