"""Reachability-map throughput: cells per second of an N x N map on 1 and 2 local workers and on a
2-worker Dask cluster, and how the wall time grows with the number of cells.

The map: a straight tool 40 mm long under RCM (hqp backend, no robot) beside a sphere of 3 mm on the
incision's axis 15 mm deep, in the plane of r_x and r_y: u in [-20, 20] mm, v (depth) in [0, 45] mm,
runs at 10 mm/s with dt = 0.01 s. Cells beyond the tool's reach are screened (no run); the others
each run the controller (about 0.05 s of CPU for a 20 mm insertion). Every configuration runs into a
fresh folder, so nothing is skipped. Not part of the test suite; run it on a quiet machine::

    python benchmarks/bench_reach.py [--cells 50] [--sizes 10,25,50]
    python benchmarks/bench_reach.py --quick      # a 10 x 10 map, sizes 5 and 10: checks it works

Prints the machine, the command and two Markdown tables: per configuration (N x N cells) the wall
time and cells/s (the pool's start-up or the cluster's connection included; the cluster itself is
started beforehand), then the wall time against the number of cells on 2 local workers.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import tempfile
import time
from typing import Any

from qpucm.reach import ReachMap, loads_spec, reach_map

SPEC = """\
name = "bench-reach"
mode = "rcm"
[tool]
kind = "straight"
length_mm = 40
diameter_mm = 1.0
[incision]
rpy_deg = [-90, 0, 0]
[[obstacle]]
kind = "sphere"
name = "tumour"
radius_mm = 3
center_mm = [0, 15, 0]
[gains]
dt = 0.01
stall_time = 1.0
[run]
backend = "hqp"
[region]
kind = "plane"
u_range_mm = [-20, 20]
v_range_mm = [0, 45]
cells = [{n}, {n}]
[reach]
speed_mm_s = 10.0
"""


def _run(n: int, folder: str, **options: Any) -> tuple[ReachMap, float]:
    spec = loads_spec(SPEC.format(n=n))
    t0 = time.perf_counter()
    m = reach_map(spec, folder, **options)
    return m, time.perf_counter() - t0


def _screened(m: ReachMap) -> int:
    return int(m.screened.sum())


def main() -> None:
    p = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    p.add_argument("--cells", type=int, default=50, help="cells per side of the throughput map (default 50)")
    p.add_argument("--sizes", default="10,25,50", help="cells per side of the scaling maps (default 10,25,50)")
    p.add_argument("--quick", action="store_true", help="--cells 10 --sizes 5,10")
    args = p.parse_args()
    cells, sizes = (10, [5, 10]) if args.quick else (args.cells, [int(s) for s in args.sizes.split(",")])
    print(f"machine: {platform.platform()}, {os.cpu_count()} cores, Python {platform.python_version()}")
    print("command: python " + " ".join(sys.argv))
    from distributed import LocalCluster

    rows, scaling = [], []
    with tempfile.TemporaryDirectory() as tmp:
        reach_map(loads_spec(SPEC.format(n=2)), os.path.join(tmp, "warm"), workers=0)  # compile the kernels once
        configs: list[tuple[str, dict[str, Any]]] = [
            ("local, 1 worker", {"workers": 1}),
            ("local, 2 workers", {"workers": 2}),
        ]
        with LocalCluster(n_workers=2, threads_per_worker=1, host="127.0.0.1", dashboard_address=None) as cluster:
            configs.append(("dask, 2 workers", {"dask": cluster.scheduler_address}))
            for i, (label, options) in enumerate(configs):
                m, wall = _run(cells, os.path.join(tmp, f"c{i}"), **options)
                assert m.outcome is not None
                rows.append((label, m.outcome.ran, _screened(m), m.outcome.failed, wall, m.outcome.ran / wall))
                print(f"{label}: {m.outcome.ran} cells in {wall:.1f} s, {m.outcome.ran / wall:.2f} cells/s", flush=True)
        for n in sizes:
            m, wall = _run(n, os.path.join(tmp, f"s{n}"), workers=2)
            assert m.outcome is not None
            per_run = [r["run"]["seconds"] for r in m.records if not r.get("screened")]
            mean = sum(per_run) / len(per_run) if per_run else float("nan")
            scaling.append((n, m.outcome.ran, _screened(m), wall, m.outcome.ran / wall, mean, m.reachable_area_mm2))
            print(f"{n} x {n}: {wall:.1f} s", flush=True)
    print(f"\n{cells} x {cells} cells:\n")
    print("| configuration | cells | screened | failed | wall time [s] | cells/s |\n|---|---|---|---|---|---|")
    for label, ran, screened, failed, wall, rate in rows:
        print(f"| {label} | {ran} | {screened} | {failed} | {wall:.1f} | {rate:.2f} |")
    print("\nwall time against the number of cells, local pool of 2 workers:\n")
    print("| map | cells | screened | wall time [s] | cells/s | mean run [s] | reachable [mm^2] |")
    print("|---|---|---|---|---|---|---|")
    for n, ran, screened, wall, rate, mean, area in scaling:
        print(f"| {n} x {n} | {ran} | {screened} | {wall:.1f} | {rate:.2f} | {mean:.3f} | {area:.0f} |")


if __name__ == "__main__":
    main()
