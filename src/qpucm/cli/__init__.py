"""Command line: ``qpucm list | solvers | run | compare | view | tables | sweep | reach | design-tool |
serve-sim | drive``.

Exit codes: 0 success, 2 bad usage or bad input, 1 a run that failed (did not reach
the end of its path, or raised; for a sweep: a case raised), 130 an interrupted sweep.
Errors are one line (argparse's: one line and a hint); ``--debug`` adds the traceback; a run
that did not reach the end of its path says why in one line. The scenario overrides take the
units of the scenario files: mm, mm/s, deg (:data:`~qpucm.cli.options.OVERRIDES`).

One module per command family (``run_command``, ``link_command``, ``sweep_command``, ``view_command``,
``tables_command``; ``reach`` and ``design-tool`` live in :mod:`qpucm.reach`), the arguments in ``parser``,
what they become in ``options``, what a run reports in ``outcome``.
"""

from __future__ import annotations

import argparse
import sys
import traceback
from collections.abc import Sequence

from .. import scenarios
from ..errors import QpucmError
from ..hierarchy.hqp import QPSOLVERS_PREFIX, SOLVER_TEXT, solver_names
from ..hierarchy.qpsolvers_level import describe as describe_qpsolvers
from ..reach import cli as reach_cli
from ..reach import design_cli
from .link_command import drive_command, serve_sim_command
from .outcome import why_not_done
from .parser import build_parser
from .run_command import compare_command, run_command
from .sweep_command import sweep_command
from .tables_command import tables_command
from .view_command import run_dirs, view_command

__all__ = ["build_parser", "main", "run_dirs", "why_not_done"]


def solvers_command(args: argparse.Namespace) -> int:
    """``qpucm solvers``: every solver name of the hqp backend installed here, and what it is."""
    for name in solver_names():
        text = SOLVER_TEXT.get(name) or describe_qpsolvers(name.removeprefix(QPSOLVERS_PREFIX))
        print(f"{name:24s} {text}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``qpucm`` command."""
    parser = build_parser()
    args, unknown = parser.parse_known_args(argv)
    if unknown:  # the subcommand's parser names its own options in the hint
        parser.commands.get(args.command, parser).error("unrecognized arguments: " + " ".join(unknown))
    commands = {
        "run": run_command,
        "compare": compare_command,
        "view": view_command,
        "tables": tables_command,
        "sweep": sweep_command,
        "reach": reach_cli.main,
        "design-tool": design_cli.main,
        "serve-sim": serve_sim_command,
        "drive": drive_command,
        "solvers": solvers_command,
    }
    try:
        if args.command == "list":
            for name in scenarios.names():
                print(f"{name:28s} {scenarios.load(name).description}")
            return 0
        return commands[args.command](args)
    except QpucmError as exc:  # bad input: one line, exit code 2
        if args.debug:
            traceback.print_exc()
        print(f"qpucm: error: {exc}", file=sys.stderr)
        return 2
    except Exception as exc:  # a run that failed: one line, exit code 1
        if args.debug:
            traceback.print_exc()
        print(f"qpucm: run failed: {type(exc).__name__}: {exc} (--debug for the traceback)", file=sys.stderr)
        return 1
