"""Where a control step spends its time: a pyinstrument call tree of the inside phase.

``python benchmarks/profile_step.py --scenario paper-rcm-helix --backend hqp --robot panda``
(needs ``pip install qpucm[bench]``). The profiler's own overhead inflates the Python-heavy
parts; read the shares, and take the times from ``bench_step.py``.
"""

from __future__ import annotations

import argparse

import pinocchio as pin
from pyinstrument import Profiler

from qpucm import scenarios
from qpucm.controller import Controller


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--scenario", default="paper-rcm-helix")
    p.add_argument("--backend", default="projection", choices=("projection", "hqp"))
    p.add_argument("--solver", default=None)
    p.add_argument("--robot", default="none", choices=("none", "hexapod", "panda"))
    p.add_argument("--steps", type=int, default=20_000)
    args = p.parse_args(argv)
    sc = scenarios.load(args.scenario)
    robot = None if args.robot == "none" else args.robot
    ctrl = Controller(sc, backend=args.backend, solver=args.solver, robot=robot)
    model = None if ctrl.robot is None else ctrl.robot.model
    state = ctrl.start_state

    def run(steps: int) -> None:
        nonlocal state
        for _ in range(steps):
            cmd = ctrl.step(state)
            if cmd.phase == "done":
                ctrl.reset()
                state = ctrl.start_state
                continue
            dx = cmd.velocity * sc.dt
            state = cmd.oMe * pin.exp6(dx) if model is None else pin.integrate(model, state, dx)

    run(1000)  # warm-up: compiled kernels loaded, caches filled
    profiler = Profiler(interval=1e-4)
    profiler.start()
    run(args.steps)
    profiler.stop()
    print(profiler.output_text(unicode=False, color=False))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
