"""Blender panels: drawing only, never computing; one module per operator module, named
alike (import_study_panel.py draws what operators/import_study.py does), common.py what
they share."""
from . import (
    assess_panel,
    cardiac_panel,
    channels_panel,
    classify_panel,
    import_study_panel,
    render_panel,
    surfaces_panel,
    tree_edit_panel,
)

# registration order is the sidebar's order, the order of the work: Study, Appearance (its
# tree a sub-panel), Lighting, Render, then Assess and Cardiac; the point list first (the
# tree panel draws it)
CLASSES = (*tree_edit_panel.CLASSES, *import_study_panel.CLASSES, *channels_panel.CLASSES, *surfaces_panel.CLASSES,
           *classify_panel.CLASSES,
           *render_panel.CLASSES,
           *assess_panel.CLASSES, *cardiac_panel.CLASSES)
