"""Volumina's commands, one module each: ``HELP`` (its line in ``volumina --help``),
``add_arguments(parser)`` (its options and their checks) and ``run(args)``, which turns the
arguments into the same service calls the UI's operators make and returns its ``Outcome``.
``COMMANDS`` is the dispatch table; volumina/cli.py is the entry point that runs one."""
from __future__ import annotations

import argparse

from ..services.render import check_size
from . import assess, cardiac_figure, cardiac_report, demo, figure, render, stability, surfaces, video
from .common import Outcome, Parser, clear_scene

# in the order ``volumina --help`` lists them
COMMANDS = {"render": render, "figure": figure, "demo": demo, "assess": assess, "stability": stability,
            "surfaces": surfaces, "cardiac-figure": cardiac_figure, "cardiac-report": cardiac_report, "video": video}


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="volumina", description="Volumina: CT/MRI volume rendering in Blender")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    for name, command in COMMANDS.items():
        command.add_arguments(sub.add_parser(name, help=command.HELP))
    return parser


def dispatch(args) -> Outcome:
    """Run the command ``args`` (parsed by build_parser) names. Raises VoluminaError on bad input."""
    if getattr(args, "engine", None) and getattr(args, "size", None):
        check_size(args.engine, args.size)          # before minutes of loading
    if args.command != "video":                     # (video reads and writes files only)
        clear_scene()
    return COMMANDS[args.command].run(args)
