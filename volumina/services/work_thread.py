"""Long core work (NumPy: reading a study, fitting it, computing fields) off Blender's main
thread, so the UI's modal operators show progress and take Esc while it runs. The work
function gets a ``progress(fraction, what)`` callback (core's long steps already call one);
it only records, never touches Blender data, and raises Cancelled once Esc was pressed, so
the work stops at its next step and nothing of it is added. The Blender half (objects,
materials) runs afterwards on the main thread. Background mode keeps the synchronous road.
"""
from __future__ import annotations

import threading

from ..core.errors import VoluminaError


class Cancelled(VoluminaError):
    """The person pressed Esc."""


class WorkThread:
    """``fn(*args, progress=callback, **kwargs)`` in a daemon thread."""

    def __init__(self, fn, *args, **kwargs):
        self.fn, self.args, self.kwargs = fn, args, kwargs
        self.fraction, self.what = 0.0, "starting"
        self._cancel = threading.Event()
        self._result = self._error = None
        self._thread = threading.Thread(target=self._work, daemon=True, name="volumina-work")

    def _work(self):
        try:
            self._result = self.fn(*self.args, progress=self.progress, **self.kwargs)
        except BaseException as err:        # handed to the main thread by result()
            self._error = err

    def start(self) -> WorkThread:
        self._thread.start()
        return self

    def progress(self, fraction: float, what: str = "") -> None:
        if self._cancel.is_set():
            raise Cancelled("cancelled (Esc): nothing was added")
        self.fraction, self.what = min(max(float(fraction), 0.0), 1.0), what or self.what

    def cancel(self) -> None:
        self._cancel.set()

    @property
    def done(self) -> bool:
        return not self._thread.is_alive()

    def result(self):
        """The work's result (once done), or its error raised here."""
        self._thread.join()
        if self._error is not None:
            raise self._error
        if self._cancel.is_set():          # work that did not look back: its result is dropped
            raise Cancelled("cancelled (Esc): nothing was added")
        return self._result
