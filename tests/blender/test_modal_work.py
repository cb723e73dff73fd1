"""Long UI work off the main thread (services/work_thread.py, operators/common.ModalWork):
progress is seen while it runs, Esc stops it at its next step with nothing added, errors
come back as one report, and the synchronous road (background mode) gives the same result."""
import threading
import time

import pytest

from volumina.core.errors import VoluminaError
from volumina.operators.common import ModalWork
from volumina.services.work_thread import Cancelled, WorkThread


def steps(n, gate=None, progress=None):
    done = []
    for i in range(n):
        if gate is not None:
            gate.wait()
        progress((i + 1) / n, "counting")
        done.append(i)
        time.sleep(0.001)
    return done


def test_a_work_thread_reports_progress_and_its_result():
    job = WorkThread(steps, 50).start()
    assert job.result() == list(range(50)) and job.done
    assert job.fraction == 1.0 and job.what == "counting"


def test_cancel_stops_the_work_at_its_next_step():
    gate = threading.Event()
    job = WorkThread(steps, 1000, gate).start()
    job.cancel()
    gate.set()
    with pytest.raises(Cancelled, match="nothing was added"):
        job.result()
    assert job.fraction < 1.0


def test_an_error_in_the_work_comes_back_to_the_main_thread():
    def bad(progress):
        progress(0.5, "half")
        raise VoluminaError("the file is damaged")
    with pytest.raises(VoluminaError, match="damaged"):
        WorkThread(bad).start().result()


class _Event:
    def __init__(self, kind):
        self.type = kind


class _Fake:
    """Blender's window manager and workspace as the modal loop uses them."""
    def __init__(self):
        self.status, self.progress, self.timers = [], [], 0
        self.window_manager, self.workspace, self.window = self, self, object()

    def event_timer_add(self, *a, **k):
        self.timers += 1
        return "timer"

    def event_timer_remove(self, timer):
        self.timers -= 1

    def progress_begin(self, *a):
        pass

    def progress_update(self, f):
        self.progress.append(f)

    def progress_end(self):
        pass

    def modal_handler_add(self, op):
        pass

    def status_text_set(self, text):
        self.status.append(text)


class _Counting(ModalWork):
    def __init__(self, n, gate=None):
        self.n, self.gate, self.reports, self.finished = n, gate, [], None

    def report(self, kind, text):
        self.reports.append((set(kind), text))

    def work(self, context):
        return steps, (self.n, self.gate)

    def finish(self, context, result):
        self.finished = result
        return f"counted {len(result)}"


def drive(op, ctx, first=None):
    """Start as ModalWork.execute does in the UI (background mode takes the synchronous
    road there), then feed the modal loop events until the operator ends."""
    fn, args = op.work(ctx)
    op._job = WorkThread(fn, *args).start()
    op._timer = ctx.event_timer_add(0.1)
    if first:
        op.modal(ctx, _Event(first))
    for _ in range(20000):
        state = op.modal(ctx, _Event("TIMER"))
        if state != {"PASS_THROUGH"}:
            return state
        time.sleep(0.001)
    raise AssertionError("the modal loop did not end")


def test_the_modal_loop_shows_progress_and_finishes():
    ctx, op = _Fake(), _Counting(300)
    assert drive(op, ctx) == {"FINISHED"}
    assert op.finished == list(range(300)) and ("counted 300" in op.reports[-1][1])
    assert any(s and s.startswith("Volumina: counting") and "Esc cancels" in s for s in ctx.status)
    assert ctx.status[-1] is None and ctx.timers == 0                 # the status bar and timer are given back


def test_esc_in_the_modal_loop_cancels_with_nothing_added():
    ctx, gate = _Fake(), threading.Event()
    op = _Counting(1000, gate)
    gate.set()
    assert drive(op, ctx, first="ESC") == {"CANCELLED"}
    assert op.finished is None and op.reports[-1][0] == {"WARNING"} and "nothing was added" in op.reports[-1][1]
    assert ctx.timers == 0


def test_the_synchronous_road_gives_the_same_result(bl):
    op = _Counting(40)
    assert op.run(bl.context) == "counted 40" and op.finished == list(range(40))


def test_work_that_never_reports_is_still_dropped_on_esc():
    gate = threading.Event()

    def quiet(progress):
        gate.wait()
        return "made"
    job = WorkThread(quiet).start()
    job.cancel()
    gate.set()
    with pytest.raises(Cancelled):
        job.result()
