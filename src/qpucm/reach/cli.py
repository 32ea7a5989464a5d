"""``qpucm reach SPEC.toml --out DIR [--workers N | --dask ADDRESS] [--max-cases N] [--retry-failed]``.

Runs every cell of the spec's region not yet recorded in DIR (a rerun resumes), writes
``DIR/reach.csv`` and ``DIR/reach.png`` and prints the reachable area. Exit codes as ``qpucm sweep``:
0, 1 if a cell's run raised, 2 for a bad spec or option, 130 when interrupted.
"""

from __future__ import annotations

import argparse
import pathlib
import sys
from typing import Any

from ..errors import InvalidArgumentError
from .region import MAX_CELLS

__all__ = ["add_parser", "main"]


def add_parser(sub: Any) -> None:
    """Add the ``reach`` command to the subparsers ``sub`` of ``qpucm``."""
    p = sub.add_parser(
        "reach",
        help="a reachability map: which points of a region the tool tip reaches through the incision",
        description="Run the controller from the incision to every cell of the spec's region not yet "
        "recorded in --out (a rerun resumes); write reach.csv and the heat map reach.png (docs/reach.md).",
    )
    p.add_argument("spec", type=pathlib.Path, help="a reach spec (.toml): a setup and a [region]; see docs/reach.md")
    folder = "the map's folder: one record per cell, reach.csv, reach.png"
    p.add_argument("--out", type=pathlib.Path, required=True, metavar="DIR", help=folder)
    workers = "processes of the local pool (default: every core; 0: in this one)"
    p.add_argument("--workers", type=int, metavar="N", help=workers)
    p.add_argument("--dask", metavar="ADDRESS", help="run on the Dask scheduler at ADDRESS (tcp://host:8786)")
    p.add_argument("--retry-failed", action="store_true", help="also rerun the cells whose run raised")
    p.add_argument("--max-cases", type=int, metavar="N", help="refuse a map of more than N cells (default 10^6)")


def main(args: argparse.Namespace) -> int:
    """The ``reach`` command (errors as :class:`~qpucm.errors.QpucmError`: the caller prints them, exit 2)."""
    from ..sweep import SweepInterrupted
    from .map import PNG, reach_map
    from .spec import load_spec

    if args.workers is not None and args.dask is not None:
        raise InvalidArgumentError("--workers", "no --workers with --dask (the cluster has its own)", args.workers)
    max_cases = MAX_CELLS if args.max_cases is None else args.max_cases
    spec = load_spec(args.spec, max_cases)
    try:
        m = reach_map(spec, args.out, args.workers, args.dask, max_cases, retry_failed=args.retry_failed, progress=True)
    except SweepInterrupted as e:
        print(f"qpucm: {e}", file=sys.stderr)
        return 130
    png = m.save_png(args.out / PNG)
    o = m.outcome
    assert o is not None
    rate = f", {o.rate:.2f} cells/s" if o.ran else ""
    print(f"{o.total} cells: {o.ran} run now, {o.skipped} already recorded (skipped), {o.failed} failed{rate}")
    screened = int(m.screened.sum())
    cells = f"{m.reachable_cells} of {o.total} cells reachable, {screened} screened"
    if m.region.kind == "box":
        print(f"reachable volume: {m.reachable_volume_mm3:.6g} mm^3 ({cells})")
    else:
        print(f"reachable area: {m.reachable_area_mm2:.6g} mm^2 ({cells})")
    for r in [r for r in m.records if r.get("status") != "ok"][:5]:
        print(f"  failed {r['key']} (point {r['point_mm']} mm): {r['error']}")
    print(f"wrote {o.table}, {png}")
    return 1 if o.failed else 0
