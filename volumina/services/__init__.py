"""Services: the one road between Blender data and Volumina's core, for the UI, the command
line and the batch runner alike. Operators and the CLI turn their options into plain
arguments and call one function here; nothing here draws UI or parses arguments.

Imports run one way: operators -> services -> shaders -> core (panels import services to
draw and name operators by their id only; see ARCHITECTURE.md).
"""
