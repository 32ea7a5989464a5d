"""Sweep throughput: cases per second on 1 and 2 local workers and on a 2-worker Dask cluster.

The sweep: 200 cases of ``paper-rcm-helix`` (the projection backend, no robot), a Monte Carlo
block over lambda (log-uniform in [0.1, 10]) and beta (uniform in [-8, -2]), each run to the
path's end or the scenario's 60 s limit. Every configuration runs the same cases into a fresh
folder, so nothing is skipped. Not part of the test suite; run it on a quiet machine::

    python benchmarks/bench_sweep.py [--cases 200] [--duration SECONDS]

Prints the machine, the command, and per configuration the wall time and cases/s (start-up of
the pool or the cluster's connection included; the cluster itself is started beforehand).
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import tempfile
import time

from qpucm.sweep import loads_spec, run_sweep

SPEC = """\
scenario = "paper-rcm-helix"
backends = ["projection"]
{grid}
[random]
n = {n}
seed = 0
lam = {{ low = 0.1, high = 10.0, log = true }}
beta = {{ low = -8.0, high = -2.0 }}
"""


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--cases", type=int, default=200, help="number of cases (default 200)")
    p.add_argument("--duration", type=float, help="override the scenario's time limit [s] (default: its own, 60 s)")
    args = p.parse_args()
    grid = f"[grid]\nduration = [{args.duration}]" if args.duration else ""
    spec = loads_spec(SPEC.format(grid=grid, n=args.cases))
    print(f"machine: {platform.platform()}, {os.cpu_count()} cores, Python {platform.python_version()}")
    print("command: python " + " ".join(sys.argv))
    from distributed import LocalCluster

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        configs: list[tuple[str, dict[str, object]]] = [
            ("local, 1 worker", {"workers": 1}),
            ("local, 2 workers", {"workers": 2}),
        ]
        with LocalCluster(n_workers=2, threads_per_worker=1, host="127.0.0.1", dashboard_address=None) as cluster:
            configs.append(("dask, 2 workers", {"dask": cluster.scheduler_address}))
            for i, (label, options) in enumerate(configs):
                t0 = time.perf_counter()
                outcome = run_sweep(spec, os.path.join(tmp, str(i)), progress=False, **options)  # type: ignore[arg-type]
                wall = time.perf_counter() - t0
                rows.append((label, outcome.ran, outcome.failed, wall, outcome.ran / wall))
                print(f"{label}: {outcome.ran} cases in {wall:.1f} s, {outcome.ran / wall:.2f} cases/s", flush=True)
    print("\n| configuration | cases | failed | wall time [s] | cases/s |\n|---|---|---|---|---|")
    for label, ran, failed, wall, rate in rows:
        print(f"| {label} | {ran} | {failed} | {wall:.1f} | {rate:.2f} |")


if __name__ == "__main__":
    main()
