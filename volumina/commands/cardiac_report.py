"""``volumina cardiac-report``: end-diastole and end-systole, per-slice wall thickness, AHA
segment means and notes of a cardiac study, printed as a table or written as JSON."""
from __future__ import annotations

import os

from ..core.cardiac.report import format_table, report
from ..core.errors import VoluminaError
from ..services.cardiac import nothing_measured, study_parameters
from ..services.render import check_output
from .common import Outcome, add_cardiac_source, cardiac_source, write_json

HELP = ("end-diastole and end-systole, per-slice wall thickness, AHA segment means and notes of a cardiac study, "
        "as a table or JSON")


def add_arguments(p):
    add_cardiac_source(p)
    p.add_argument("--json", metavar="FILE", help="write the report as JSON instead of printing a table")


def run(args) -> Outcome:
    if args.json:
        check_output(args.json, (".json",))
    study, params = study_parameters(cardiac_source(args), args.points)
    empty = nothing_measured(study, params)
    if empty:
        raise VoluminaError(empty)
    doc = report(study, params)
    if args.json:
        write_json(args.json, doc)
        print(f"volumina: cardiac report -> {os.path.abspath(args.json)}", flush=True)
        return Outcome([os.path.abspath(args.json)])
    print(format_table(doc), flush=True)
    return Outcome([])
