"""Blender operators: read their properties, call one service (services/), report; long work
runs in a worker thread through common.ModalWork."""
