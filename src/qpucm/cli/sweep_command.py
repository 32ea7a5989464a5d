"""``qpucm sweep``: run a sweep spec on a local pool or a Dask cluster, or summarise a sweep folder."""

from __future__ import annotations

import argparse
import sys

from ..errors import InvalidArgumentError


def sweep_command(args: argparse.Namespace) -> int:
    """``qpucm sweep``: run a spec's cases not yet recorded (exit 1 if a case failed, 130 if interrupted), or
    ``--report`` a sweep folder."""
    from ..sweep import SweepInterrupted, load_spec, run_sweep

    if args.report is not None:
        names = ("SPEC", "--out", "--workers", "--dask", "--max-cases")
        given = [name for name in names if getattr(args, name.strip("-").lower().replace("-", "_")) is not None]
        if given:
            raise InvalidArgumentError(
                "--report", "no SPEC, --out, --workers, --dask or --max-cases beside it", " ".join(given)
            )
        from ..sweep.report import write_report

        text, written = write_report(args.report)
        print(text)
        print("\nwrote " + ", ".join(str(p) for p in written))
        return 0
    if args.spec is None or args.out is None:
        raise InvalidArgumentError("sweep", "SPEC --out DIR (run a sweep) or --report DIR", None)
    spec = load_spec(args.spec) if args.max_cases is None else load_spec(args.spec, args.max_cases)
    try:
        outcome = run_sweep(spec, args.out, workers=args.workers, dask=args.dask, retry_failed=args.retry_failed)
    except SweepInterrupted as e:
        print(f"qpucm: {e}", file=sys.stderr)
        return 130
    rate = f", {outcome.rate:.2f} cases/s" if outcome.ran else ""
    print(
        f"{outcome.total} cases: {outcome.ran} run now, {outcome.skipped} already recorded (skipped), "
        f"{outcome.failed} failed{rate}"
    )
    if outcome.failed:
        from ..sweep.store import read_records

        for r in read_records(args.out, outcome.failed_keys[:5]).values():
            print(f"  failed {r['key']} ({r['backend']}, {r['robot']}, {r['params']}): {r['error']}")
    print(f"wrote {outcome.table} (qpucm sweep --report {args.out} for the summary and plots)")
    return 1 if outcome.failed else 0
