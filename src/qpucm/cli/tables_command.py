"""``qpucm tables``: the reproduction tables of the paper scenarios, and the scenario-by-robot matrix, printed
or written into the docs pages."""

from __future__ import annotations

import argparse
from collections.abc import Iterator, Sequence

from .. import scenarios
from ..errors import InvalidArgumentError
from ..hierarchy import BACKENDS, PROJECTORS, Projector
from ..sim import simulate
from ..tables import (
    FIG3_BLOCK,
    MATRIX_BLOCK,
    MATRIX_PAGE,
    MATRIX_ROBOTS,
    REPRODUCTION_PAGE,
    check_pages,
    fig3_block,
    format_number,
    metric,
    rows_for,
    table,
    write_blocks,
)


def _matrix(names: Sequence[str]) -> Iterator[str]:
    """Every scenario at its defaults, on robot None and ``MATRIX_ROBOTS``, with projection and hqp (DAQP):
    the lines of one Markdown table, each as soon as its runs are done."""
    cols = ("rcm_angle_deg.mean", "ucm_lateral_mm.max", "pf_mm.median", "joint_limit_violation", "completed")
    yield "| scenario | robot | backend | " + " | ".join(cols) + " | paper |"
    yield "|" + "---|" * (len(cols) + 4)
    for name in names:
        sc = scenarios.load(name)
        paper = sc.paper.by_variant.get(sc.lam, sc.paper.values) if sc.paper else {}
        ref = ", ".join(f"{k} {v:g}" for k, v in paper.items() if k.endswith(("mean", "median")))
        for robot in (None, *MATRIX_ROBOTS):
            for backend in BACKENDS:
                r = simulate(sc, backend=backend, robot=robot)
                cells = [
                    format_number(metric(r, "rcm_angle_deg.mean")),
                    format_number(metric(r, "ucm_lateral_mm.max")) if sc.mode == "ucm" else "-",
                    format_number(metric(r, "pf_mm.median")),
                    format_number(float(r.metrics["joint_limit_violation"])),
                    "yes" if r.completed else "no",
                ]
                yield f"| {name} | {robot or 'none'} | {backend} | " + " | ".join(cells) + f" | {ref or '-'} |"


def _reproduction(names: Sequence[str], projectors: Sequence[Projector]) -> Iterator[tuple[str, str]]:
    """``(scenario, block)``: each paper scenario's heading and table, ours beside the paper's figures."""
    for name in names:
        sc = scenarios.load(name)
        if sc.paper is None:
            continue
        if name == FIG3_BLOCK:  # its own table: both tools and backends (and ucm-vessel), not ours / paper
            yield name, fig3_block()
            continue
        variants = sc.variants.get(sc.paper.parameter, ()) if sc.paper.parameter else ()
        runs = [
            simulate(sc.replace(**{sc.paper.parameter: v}) if variants else sc, projector=proj)
            for proj in projectors
            for v in (variants or (None,))
        ]
        yield name, f"**{name}** — ours / paper, {sc.paper.source}\n\n" + table(rows_for(runs), markdown=True)


def tables_command(args: argparse.Namespace) -> int:
    """``qpucm tables``: print the tables, or ``--write`` them into the docs pages (checked before any run)."""
    names = args.scenario or scenarios.names()
    projectors = args.projector or PROJECTORS
    if not args.write:
        if args.matrix:
            for line in _matrix(names):
                print(line, flush=True)
            return 0
        for _, block in _reproduction(names, projectors):
            print(f"\n{block}", flush=True)
        return 0
    # --write: the pages hold every scenario (and both projectors); check them before any run
    if args.matrix and args.scenario:
        raise InvalidArgumentError("--scenario", "none with --matrix --write (the matrix holds every scenario)", names)
    if args.projector and set(args.projector) != set(PROJECTORS):
        raise InvalidArgumentError("--projector", "every projector with --write (the pages show both)", args.projector)
    if args.matrix:
        page, blocks = MATRIX_PAGE, [MATRIX_BLOCK]
    else:
        page, blocks = REPRODUCTION_PAGE, [n for n in names if scenarios.load(n).paper is not None]
    check_pages(args.docs, {page: blocks})
    if args.matrix:
        generated = {MATRIX_BLOCK: "\n".join(_matrix(names))}
    else:
        generated = dict(_reproduction(names, projectors))
    write_blocks(args.docs / page, generated)
    print(f"wrote {', '.join(generated)} into {args.docs / page}")
    return 0
