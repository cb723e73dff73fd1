"""Readers' libraries kept quiet: pydicom, nibabel, tifffile, mrcfile, zarr and NumPy warn
(and tifffile and zarr log) about header oddities that Volumina's readers check themselves
and name in one line or a note; their own words would be extra lines, on success or beside
the one error line. ``quiet_libraries`` silences both while a study or segmentation is read.
"""
from __future__ import annotations

import contextlib
import logging
import warnings

LOGGERS = ("pydicom", "nibabel", "tifffile", "mrcfile", "zarr", "numcodecs", "PIL")


class _ZarrTasks(logging.Filter):
    """asyncio's 'Task was destroyed but it is pending' for zarr's own tasks, logged when a
    store that failed to open is collected."""

    def filter(self, record: logging.LogRecord) -> bool:
        return "zarr" not in record.getMessage().lower()


_ASYNCIO_FILTER = _ZarrTasks()


@contextlib.contextmanager
def quiet_libraries():
    """Within: no warning is shown and the readers' loggers say nothing below CRITICAL."""
    loggers = [logging.getLogger(name) for name in LOGGERS]
    levels = [lg.level for lg in loggers]
    asyncio_logger = logging.getLogger("asyncio")
    if _ASYNCIO_FILTER not in asyncio_logger.filters:
        asyncio_logger.addFilter(_ASYNCIO_FILTER)       # (stays: those tasks are collected later)
    try:
        for lg in loggers:
            lg.setLevel(logging.CRITICAL)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            yield
    finally:
        for lg, level in zip(loggers, levels):
            lg.setLevel(level)
