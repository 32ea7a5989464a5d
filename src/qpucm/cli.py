"""Command line: ``qpucm list``, ``qpucm run [SCENARIO]``, ``qpucm tables``.

Exit codes: 0 success, 2 bad usage or bad input, 1 a run that failed.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys
import time
from collections.abc import Sequence

from . import scenarios
from .errors import QpucmError
from .hierarchy import BACKENDS, PROJECTORS, SOLVERS
from .report import format_number, metric, rows_for, table
from .robots import ROBOTS
from .sim import Result, simulate

# Scenario fields a user may override from the command line, with their units.
OVERRIDES = {
    "lam": "alignment gain lambda [1/s]",
    "gamma": "approach gain gamma [1/s]",
    "v_tis": "tissue speed [m/s]",
    "beta": "return gain beta [1/s], < 0",
    "d_min": "UCM free radius [m]",
    "d_max": "UCM safe radius [m]",
    "d_cri": "UCM critical radius [m]",
    "dt": "control period [s]",
    "duration": "time limit [s]",
}


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="qpucm", description="Constrained motion (RCM/UCM) of surgical tools.")
    sub = p.add_subparsers(dest="command", required=True)
    sub.add_parser("list", help="list the built-in scenarios")
    run = sub.add_parser("run", help="simulate a scenario, print its metrics beside the paper's, write plots")
    run.add_argument(
        "scenario", nargs="?", default=scenarios.DEFAULT, help=f"scenario name (default {scenarios.DEFAULT})"
    )
    run.add_argument("--backend", default="projection", choices=BACKENDS, help="hierarchy backend (default projection)")
    run.add_argument("--solver", default=None, choices=SOLVERS, help="QP solver of the hqp backend")
    run.add_argument(
        "--robot", default=None, choices=ROBOTS, help="robot model (default: none, the twist is the command)"
    )
    run.add_argument("--projector", default="exact", choices=PROJECTORS, help="projector of the projection backend")
    run.add_argument("--out", default="out", type=pathlib.Path, help="output folder (default ./out)")
    run.add_argument(
        "--single", action="store_true", help="run only the scenario's defaults, not the paper's sweep of it"
    )
    for name, text in OVERRIDES.items():
        run.add_argument(f"--{name.replace('_', '-')}", dest=name, type=float, help=text)
    tables = sub.add_parser("tables", help="print the reproduction tables (Markdown) of every paper scenario")
    tables.add_argument("--projector", action="append", choices=PROJECTORS, help="projector(s) (default both)")
    tables.add_argument(
        "--matrix", action="store_true", help="instead: every scenario on every robot with both backends"
    )
    return p


def _variants(args: argparse.Namespace, overrides: dict[str, float]) -> list[dict[str, float]]:
    """The paper's sweep of the scenario (e.g. lam = 0.1, 1, 10) unless its parameter is overridden."""
    sc = scenarios.load(args.scenario)
    if args.single or sc.paper is None or not sc.paper.parameter or sc.paper.parameter in overrides:
        return [overrides]
    return [{**overrides, sc.paper.parameter: v} for v in sc.variants[sc.paper.parameter]]


def _run(args: argparse.Namespace) -> int:
    overrides = {k: getattr(args, k) for k in OVERRIDES if getattr(args, k) is not None}
    results: list[Result] = []
    variants = _variants(args, overrides)
    for variant in variants:
        sc = scenarios.load(args.scenario, **variant)
        t0 = time.perf_counter()
        r = simulate(sc, backend=args.backend, solver=args.solver, robot=args.robot, projector=args.projector)
        wall = time.perf_counter() - t0
        label = ", ".join(f"{k}={v:g}" for k, v in variant.items()) or "defaults"
        print(f"{sc.name} ({label}): {r.metrics['steps']} steps in {wall:.2f} s", file=sys.stderr)
        results.append(r)
    paper = results[0].scenario.paper
    print(f"\n{results[0].scenario.name}: ours / paper ({paper.source if paper else 'no paper figures'})")
    print(table(rows_for(results)))
    from .plots import save_plots

    written = []
    for r, variant in zip(results, variants, strict=True):
        # one sub-folder per swept value, e.g. out/lam=0.1/
        swept = {k: v for k, v in variant.items() if k not in overrides}
        folder = args.out.joinpath(*(f"{k}={v:g}" for k, v in swept.items()))
        folder.mkdir(parents=True, exist_ok=True)
        (folder / "metrics.json").write_text(json.dumps(r.metrics, indent=2) + "\n")
        written += [folder / "metrics.json", *save_plots(r, folder)]
    print("\nwrote " + ", ".join(str(p) for p in written))
    return 0 if all(r.completed for r in results) else 1


def _matrix() -> int:
    """Every scenario at its defaults, on robot None / hexapod / panda, with projection and hqp (DAQP)."""
    cols = ("rcm_angle_deg.mean", "ucm_lateral_mm.max", "pf_mm.median", "joint_limit_violation", "completed")
    print("| scenario | robot | backend | " + " | ".join(cols) + " | paper |")
    print("|" + "---|" * (len(cols) + 4))
    for name in scenarios.names():
        sc = scenarios.load(name)
        paper = sc.paper.by_variant.get(sc.lam, sc.paper.values) if sc.paper else {}
        ref = ", ".join(f"{k} {v:g}" for k, v in paper.items() if k.endswith(("mean", "median")))
        for robot in (None, *ROBOTS):
            for backend in BACKENDS:
                r = simulate(sc, backend=backend, robot=robot)
                m = r.metrics
                cells = [
                    format_number(metric(r, "rcm_angle_deg.mean")),
                    format_number(metric(r, "ucm_lateral_mm.max")) if sc.mode == "ucm" else "-",
                    format_number(metric(r, "pf_mm.median")),
                    format_number(float(m["joint_limit_violation"])),
                    "yes" if r.completed else "no",
                ]
                print(
                    f"| {name} | {robot or 'none'} | {backend} | " + " | ".join(cells) + f" | {ref or '-'} |",
                    flush=True,
                )
    return 0


def _tables(args: argparse.Namespace) -> int:
    if args.matrix:
        return _matrix()
    for name in scenarios.names():
        sc = scenarios.load(name)
        if sc.paper is None:
            continue
        variants = sc.variants.get(sc.paper.parameter, ()) if sc.paper.parameter else ()
        runs = [
            simulate(sc.replace(**{sc.paper.parameter: v}) if variants else sc, projector=proj)
            for proj in (args.projector or PROJECTORS)
            for v in (variants or (None,))
        ]
        print(f"\n**{name}** — ours / paper, {sc.paper.source}\n")
        print(table(rows_for(runs), markdown=True))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``qpucm`` command."""
    args = _parser().parse_args(argv)
    try:
        if args.command == "list":
            for name in scenarios.names():
                print(f"{name:28s} {scenarios.load(name).description}")
            return 0
        if args.command == "run":
            return _run(args)
        return _tables(args)
    except QpucmError as exc:
        print(f"qpucm: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
