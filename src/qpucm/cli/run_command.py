"""``qpucm run`` (a scenario, or its paper sweep) and ``qpucm compare`` (one scenario, several backends)."""

from __future__ import annotations

import argparse
import json

from ..backend_options import parse_backends
from ..metrics import for_mode
from ..replay import run_record
from ..scenario_file import load_any
from ..sim import Result
from ..tables import rows_for, table
from .options import load_scenario, robot_option, robot_record, sensor_of, simulate_options
from .outcome import exit_code, explain, simulate_with_bar, write_run


def run_command(args: argparse.Namespace) -> int:
    """``qpucm run``: simulate a scenario (its paper sweep unless ``--single``), print its table, write its folders."""
    base, defaults, overrides = load_scenario(args.scenario, args)
    options = {**simulate_options(args, defaults, base), "sensor": sensor_of(args)}
    swept = base.paper.parameter if base.paper is not None else ""
    values = base.variants.get(swept, ()) if swept and swept not in overrides and not args.single else ()
    runs = [(base.replace(**{swept: v}), {swept: v}) for v in values] or [(base, {})]
    results: dict[str, Result] = {}
    written, robot = [], robot_record(args, defaults)
    for sc, variant in runs:
        label = sc.name + "".join(f" {k}={v:g}" for k, v in variant.items())
        r = results[label] = simulate_with_bar(sc, label, **options)
        record = run_record(args.scenario, {**overrides, **variant}, options["backend"], robot)
        written += write_run(r, args.out.joinpath(*(f"{k}={v:g}" for k, v in variant.items())), record)
    paper = base.paper
    print(f"\n{base.name}: ours / paper ({paper.source if paper else 'no paper figures'})")
    print(table(rows_for(list(results.values()))))
    print("\nwrote " + ", ".join(str(p) for p in written))
    explain(results)
    return exit_code(list(results.values()))


def compare_command(args: argparse.Namespace) -> int:
    """``qpucm compare``: one scenario with several backends, one table and the overlaid errors plot."""
    sc, defaults = load_any(args.scenario)
    robot = robot_option(args, defaults, sc)
    results: dict[str, Result] = {}
    for options in parse_backends(args.backends):
        label = options["backend"] + ":" + str(options.get("solver") or options.get("projector") or "")
        results[label.rstrip(":")] = simulate_with_bar(sc, label, robot=robot, **options)
    print(f"\n{sc.name}: backends side by side (ours / paper where the paper has a figure)")
    print(table(rows_for(list(results.values()))))
    from ..plots import compare_errors

    args.out.mkdir(parents=True, exist_ok=True)
    fig = compare_errors(results)
    fig.savefig(args.out / "compare_errors.png", dpi=120)
    summary = {label: for_mode(r.metrics, r.scenario.mode) for label, r in results.items()}
    (args.out / "compare.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(f"\nwrote {args.out / 'compare_errors.png'}, {args.out / 'compare.json'}")
    explain({f"{sc.name} with {label}": r for label, r in results.items()})
    return exit_code(list(results.values()))
