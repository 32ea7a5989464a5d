"""``qpucm design-tool SPEC.toml --out DIR [--workers N | --dask ADDRESS] [--max-cases N]``.

Searches the spec's tool family for the tool whose reachability map covers the most of its region
(:func:`qpucm.reach.design_tool`), every cell recorded in ``DIR/cells`` (a rerun resumes); writes
``DIR/tools.csv``, ``tools.md``, ``design.json``, ``pareto.png``, ``best_reach.csv`` and
``best_reach.png``, and prints the best tool. Exit codes as ``qpucm reach``: 0, 1 if a cell's run
raised, 2 for a bad spec or option, 130 when interrupted.
"""

from __future__ import annotations

import argparse
import math
import pathlib
import sys
from typing import Any

from ..errors import InvalidArgumentError
from .region import MAX_CELLS

__all__ = ["add_parser", "main"]


def add_parser(sub: Any) -> None:
    """Add the ``design-tool`` command to the subparsers ``sub`` of ``qpucm``."""
    p = sub.add_parser(
        "design-tool",
        help="search a tool family (curved, spline) for the tool that reaches the most of a region",
        description="Evaluate tools of the spec's family (each one's reachability map of the spec's region) "
        "within its budget, a coarse grid then local refinement (or differential evolution); write the "
        "table, the Pareto front and the best tool's map into --out (docs/design-tool.md).",
    )
    p.add_argument(
        "spec", type=pathlib.Path, help="a design spec (.toml): a reach spec and a [family]; docs/design-tool.md"
    )
    p.add_argument(
        "--out", type=pathlib.Path, required=True, help="the design's folder: every cell's record, the tables"
    )
    p.add_argument("--workers", type=int, help="processes of the local pool (default: every core; 0: in this one)")
    p.add_argument("--dask", metavar="ADDRESS", help="run on the Dask scheduler at ADDRESS (tcp://host:8786)")
    p.add_argument("--max-cases", type=int, metavar="N", help="refuse a region of more than N cells (default 10^6)")


def main(args: argparse.Namespace) -> int:
    """The ``design-tool`` command (errors as :class:`~qpucm.errors.QpucmError`: the caller prints them, exit 2)."""
    from ..sweep import SweepInterrupted
    from .design import design_tool
    from .design_spec import load_design

    if args.workers is not None and args.dask is not None:
        raise InvalidArgumentError("--workers", "no --workers with --dask (the cluster has its own)", args.workers)
    if args.workers is not None and args.workers < 0:
        raise InvalidArgumentError("--workers", "an integer >= 0", args.workers)
    if args.out.exists() and not args.out.is_dir():
        raise InvalidArgumentError(
            "--out", "a folder for the design (new or an earlier one), not a file", str(args.out)
        )
    spec = load_design(args.spec, MAX_CELLS if args.max_cases is None else args.max_cases)
    try:
        result = design_tool(spec, args.out, args.workers, args.dask, progress=True)
    except SweepInterrupted as e:
        print(f"qpucm: {e}", file=sys.stderr)
        return 130
    paths = result.write(args.out) + result.save_plots(args.out)
    failed = sum(e.failed for e in result.evaluations)
    cells = sum(b.cells for b in result.batches)
    print(
        f"{result.count} tools evaluated (budget {spec.budget}, {spec.method}) in {len(result.batches)} batches: "
        f"{cells} cells, {result.ran} run now, {cells - result.ran} already recorded, {failed} failed, "
        f"{result.seconds:.1f} s"
    )
    best = result.best
    clearance = f"{best.min_clearance_mm:.3g} mm" if math.isfinite(best.min_clearance_mm) else "-"
    print(
        f"best tool: {best.label} (arc length {best.length_mm:.4g} mm): {best.cells} of {best.total} cells "
        f"({100 * best.share:.0f}%), {best.area_mm2:.6g} mm^2, min clearance {clearance}"
    )
    print(f"Pareto front: {', '.join(e.label for e in result.pareto) or 'no tool reaches a cell'}")
    print(f"wrote {', '.join(str(p) for p in paths)}")
    return 1 if failed else 0
