"""DAQP's hierarchical mode against the exact cascade on a redundant robot, step by step.

Runs ``paper-rcm-helix`` on the Panda with ``hqp`` / ``daqp-hierarchical`` and, at every inside-phase
step, solves the same levels and hard constraints with the ProxQP cascade. Prints how far the two
commands are apart on the tasks' rows (alignment, path following) and on the joint velocities.

Run: python scripts/daqp_vs_cascade.py
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from qpucm import scenarios
from qpucm.controller import Controller
from qpucm.hierarchy import qp_daqp
from qpucm.hierarchy.hqp import HardConstraints, HierarchicalQP, Level


def main() -> None:
    sc = scenarios.load("paper-rcm-helix")
    ctrl = Controller(sc, backend="hqp", solver="daqp-hierarchical", robot="panda")
    assert ctrl.robot is not None
    ctrl._inside = None  # the general path: every step's problem goes through DirectSolve.solve
    cascade = HierarchicalQP("proxqp")
    seen: dict[str, tuple] = {}
    solve = qp_daqp.DirectSolve.solve

    def spy(self: qp_daqp.DirectSolve, n: int, Js: list, ts: list, ws: list, mus: list, hard: tuple) -> object:
        seen["problem"] = (Js, ts, ws, mus, hard)
        return solve(self, n, Js, ts, ws, mus, hard)

    qp_daqp.DirectSolve.solve = spy  # type: ignore[method-assign]
    state, tasks, joints = ctrl.start_state, [], []
    for _ in range(20_000):
        seen.clear()
        cmd = ctrl.step(state)
        if cmd.phase == "done":
            break
        if cmd.phase == "inside" and "problem" in seen:
            Js, ts, ws, mus, (lo, up, G, g_lo, g_up) = seen["problem"]
            levels = [Level(f"l{i}", J, t, w, mu) for i, (J, t, w, mu) in enumerate(zip(Js, ts, ws, mus, strict=True))]
            ref = cascade.solve(levels, HardConstraints(lo, up, G, g_up, g_lo)).x
            tasks.append(max(float(np.abs(J @ (cmd.velocity - ref)).max() / max(np.abs(t).max(), 1e-12))
                             for J, t in zip(Js[:2], ts[:2], strict=True)))  # fmt: skip
            joints.append(float(np.abs(cmd.velocity - ref).max() / np.abs(ref).max()))
        state = pin.integrate(ctrl.robot.model, state, cmd.velocity * sc.dt)
    tasks_a, joints_a = np.array(tasks), np.array(joints)
    print(f"{len(joints_a)} inside steps compared")
    print(
        f"tasks' rows (alignment, path following), relative: median {np.median(tasks_a):.2g}, max {tasks_a.max():.2g}"
    )
    print(f"joint velocities, relative to the largest: median {np.median(joints_a):.2g}, max {joints_a.max():.2g}")
    for level in (1e-3, 1e-2, 1e-1):
        print(f"  steps apart by more than {level:g}: {int((joints_a > level).sum())}")


if __name__ == "__main__":
    main()
