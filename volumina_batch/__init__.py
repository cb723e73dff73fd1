"""Volumina's batch runner: many command lines on a dask.distributed cluster (runner.py).
Command line only: the Blender extension does not ship it and does not need dask."""
