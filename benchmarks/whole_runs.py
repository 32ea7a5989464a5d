"""Mean time of ``Controller.step`` over whole closed-loop runs, the best of three, for one configuration.

To compare two commits on one machine, run it in alternation from each checkout::

    git worktree add /tmp/before 02648ed
    (cd /tmp/before && PYTHONPATH=src python /path/to/benchmarks/whole_runs.py paper-rcm-helix hqp panda)
    python benchmarks/whole_runs.py paper-rcm-helix hqp panda

It imports ``qpucm`` from wherever ``PYTHONPATH`` points (only ``Controller``, ``scenarios`` and the
step's ``phase``, ``velocity`` and ``oMe``, which both sides have).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import pinocchio as pin

from qpucm import scenarios
from qpucm.controller import Controller


def whole_run(name: str, backend: str, robot: str | None) -> tuple[float, float, float]:
    """``(mean, outside mean, inside mean)`` [us] of ``Controller.step`` over one whole run, after one untimed run."""
    sc = scenarios.load(name)
    ctrl = Controller(sc, backend=backend, robot=robot)  # type: ignore[arg-type]
    model = None if ctrl.robot is None else ctrl.robot.model
    clock = time.perf_counter_ns
    for _ in range(2):
        ctrl.reset()
        state = ctrl.start_state
        outside: list[int] = []
        inside: list[int] = []
        for _ in range(int(sc.duration / sc.dt) + 1):
            t0 = clock()
            cmd = ctrl.step(state)
            t1 = clock()
            (outside if cmd.phase == "outside" else inside).append(t1 - t0)
            if cmd.phase == "done":
                break
            dx = cmd.velocity * sc.dt
            state = cmd.oMe * pin.exp6(dx) if model is None else pin.integrate(model, state, dx)
    total = outside + inside
    return float(np.mean(total)) / 1e3, float(np.mean(outside)) / 1e3, float(np.mean(inside)) / 1e3


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("scenario", default="paper-rcm-helix", nargs="?")
    p.add_argument("backend", default="hqp", nargs="?", choices=("projection", "hqp"))
    p.add_argument("robot", default="panda", nargs="?", choices=("none", "hexapod", "panda"))
    args = p.parse_args(argv)
    robot = None if args.robot == "none" else args.robot
    mean, out, ins = min((whole_run(args.scenario, args.backend, robot) for _ in range(3)), key=lambda r: r[0])
    print(f"{args.scenario} {args.backend} {args.robot}: mean {mean:.1f} us, outside {out:.1f}, inside {ins:.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
