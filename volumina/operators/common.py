"""What every Volumina operator shares: one way to run a service call and report its
outcome (errors a user caused as one ERROR report, the scene left as it was), and the
``poll`` of operators that need a study."""
from __future__ import annotations

from ..core.errors import VoluminaError, as_user_error
from ..services.study import active_study


class VoluminaOperator:
    """Mixin: subclasses implement ``run(context)`` (one service call) and return a short
    message for the status bar, or None. A VoluminaError becomes one ERROR report and
    {'CANCELLED'}, and so do not enough memory and a file that cannot be used
    (core.errors.as_user_error); anything else is a bug and propagates with its traceback."""

    def run(self, context):
        raise NotImplementedError   # each operator says what it does

    def execute(self, context):
        try:
            message = self.run(context)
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
