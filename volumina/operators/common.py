"""What every Volumina operator shares: one way to run a service call and report its
outcome (errors a user caused as one ERROR report, the scene left as it was), and the
``poll`` of operators that need a study."""
from __future__ import annotations

import bpy

from ..core.errors import VoluminaError, as_user_error
from ..services.blender_data import progress
from ..services.study import active_study
from ..services.work_thread import Cancelled, WorkThread


class VoluminaOperator:
    """Mixin: subclasses implement ``run(context)`` (one service call) and return a short
    message for the status bar, or None. A VoluminaError becomes one ERROR report and
    {'CANCELLED'}, and so do not enough memory and a file that cannot be used
    (core.errors.as_user_error); anything else is a bug and propagates with its traceback."""

    def run(self, context):
        raise NotImplementedError   # each operator says what it does

    def execute(self, context):
        return self.reported(lambda: self.run(context))

    def reported(self, call) -> set:
        """``call()``'s outcome as the operator's report and return value: its message as
        INFO, Esc (Cancelled) as a WARNING, a user's error as one ERROR."""
        try:
            message = call()
        except Cancelled as err:
            self.report({"WARNING"}, f"Volumina: {err}")
            return {"CANCELLED"}
        except (VoluminaError, MemoryError, OSError) as err:
            self.report({"ERROR"}, f"Volumina: {as_user_error(err)}")
            return {"CANCELLED"}
        if message:
            self.report({"INFO"}, f"Volumina: {message}")
        return {"FINISHED"}


class NeedsStudy:
    """Mixin: the operator is offered only when the scene has a study."""

    @classmethod
    def poll(cls, context):
        if active_study(context) is not None:
            return True
        cls.poll_message_set("There is no Volumina study in the scene; import one or load a sample first")
        return False


class ModalWork(VoluminaOperator):
    """Mixin for operators whose work is long: in the UI, ``work(context)`` returns
    (function, args) for core's half, run in a worker thread with progress in the status
    bar and the cursor, Esc cancelling; ``finish(context, result)`` then does the Blender
    half and returns the report. In background mode (scripts, the command line) the two
    run one after the other, synchronously."""

    def work(self, context):
        raise NotImplementedError   # each operator says what its long half is

    def in_thread(self, context) -> bool:
        return True                 # (False: this run's work needs the main thread)

    def finish(self, context, result):
        raise NotImplementedError

    def run(self, context):          # the synchronous road
        fn, args = self.work(context)
        with progress(context.window_manager) as report:
            result = fn(*args, progress=report)
        return self.finish(context, result)

    def execute(self, context):
        if bpy.app.background or context.window is None or not self.in_thread(context):
            return VoluminaOperator.execute(self, context)
        if self.reported(lambda: self._start(context)) != {"FINISHED"}:
            return {"CANCELLED"}
        wm = context.window_manager
        self._timer = wm.event_timer_add(0.1, window=context.window)
        wm.progress_begin(0.0, 1.0)
        wm.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def _start(self, context) -> None:
        fn, args = self.work(context)       # (the main-thread part: reading the operator and the scene)
        self._job = WorkThread(fn, *args).start()
        return None

    def modal(self, context, event):
        if event.type == "ESC":
            self._job.cancel()
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        if not self._job.done:
            context.window_manager.progress_update(self._job.fraction)
            context.workspace.status_text_set(
                f"Volumina: {self._job.what} {100 * self._job.fraction:.0f}% (Esc cancels)")
            return {"PASS_THROUGH"}
        wm = context.window_manager
        wm.event_timer_remove(self._timer)
        wm.progress_end()
        context.workspace.status_text_set(None)
        return self.reported(lambda: self.finish(context, self._job.result()))
