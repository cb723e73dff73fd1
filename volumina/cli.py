"""Volumina's command line, the same in plain Python (bpy module) and in Blender:

    python tools/cli.py render --sample ct-head --preset ct-bone --engine cycles --out head.png
    blender -b -c volumina render --input study.nii.gz --engine eevee --out study.png

The entry point only: the commands themselves, their arguments and the dispatch table are in
volumina/commands/. Exit codes: 0 done, 2 bad input (one line on stderr says why), 1 an
unexpected failure, 130 Ctrl-C.
"""
from __future__ import annotations

import signal
import sys
import traceback
import warnings

from .commands import Outcome, build_parser, dispatch
from .core.errors import VoluminaError, as_user_error


def run(argv) -> Outcome:
    """Parse and run. Raises VoluminaError on bad input."""
    return dispatch(build_parser().parse_args(argv))


def main(argv=None) -> int:
    """The command line's one error path: 0 done; 2 and one line ``volumina: error: ...``
    for anything a user can cause (bad input, a file that cannot be read or written, not
    enough memory); 130 on Ctrl-C, its temporaries removed; 1 and one line for a bug
    (``--debug`` anywhere in the arguments prints the traceback too)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    debug = "--debug" in argv
    previous = signal.getsignal(signal.SIGINT)
    signal.signal(signal.SIGINT, signal.default_int_handler)   # (Blender's module ignores Ctrl-C)
    try:
        code, _, error = execute([a for a in argv if a != "--debug"], debug)
    finally:
        signal.signal(signal.SIGINT, previous)
    if error:
        print(f"volumina: {error}", file=sys.stderr, flush=True)
    return code


def execute(argv, debug: bool = False) -> tuple[int, Outcome | None, str | None]:
    """Run one command line: (exit code, what it wrote, the one-line error or None). The
    command line and the batch runner's Blender processes both come through here."""
    try:
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})   # (tools/cli.py blocks it while Blender starts)
        with warnings.catch_warnings(record=True) as caught:    # warnings are never extra lines of output
            warnings.simplefilter("always")
            outcome = run(argv)
        _say_warnings(caught)
        return 0, outcome, None
    except SystemExit as done:  # --help
        return int(done.code or 0), None, None
    except KeyboardInterrupt:
        return 130, None, "cancelled"
    except (VoluminaError, MemoryError, OSError) as err:
        return 2, None, _failure(as_user_error(err), debug, err)
    except Exception as err:  # a bug: one line, the traceback with --debug
        return 1, None, _failure(VoluminaError(f"unexpected {type(err).__name__}: {_one_line(str(err))}; this is "
                                               "a bug in Volumina: run with --debug for the traceback and report "
                                               "it"), debug, err)


def _say_warnings(caught) -> None:
    """What libraries warned of during a command that succeeded, as notes (one line each,
    repeats once): a NumPy RuntimeWarning or a reader's UserWarning may matter to the user;
    deprecations are for Volumina's developers (its tests show them) and are dropped. When
    the command fails, its one error line is all that is said."""
    seen = []
    for w in caught:
        if issubclass(w.category, (DeprecationWarning, PendingDeprecationWarning, FutureWarning)):
            continue
        text = _one_line(f"{w.category.__name__}: {w.message}", 240)
        if text not in seen:
            seen.append(text)
    for text in seen[:5]:
        print(f"volumina: note: {text}", flush=True)


def _one_line(text: str, limit: int = 300) -> str:
    line = " ".join(str(text).split())
    return line if len(line) <= limit else line[:limit - 3] + "..."


def _failure(err: VoluminaError, debug: bool, cause: BaseException | None = None) -> str:
    if debug:
        traceback.print_exception(cause or err)
    return f"error: {_one_line(str(err), 2000)}"


def blender_command(argv) -> int:
    """Handler for ``blender -c volumina ...`` (bpy.utils.register_cli_command)."""
    return main(argv)
