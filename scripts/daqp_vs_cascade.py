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
from qpucm.hierarchy.hierarchical_qp import HierarchicalQP
from qpucm.hierarchy.hqp import HardConstraints, Level


def main() -> None:
    sc = scenarios.load("paper-rcm-helix")
    ctrl = Controller(sc, backend="hqp", solver="daqp-hierarchical", robot="panda")
    assert ctrl.robot is not None
    cascade = HierarchicalQP("proxqp")
    seen: dict[str, tuple] = {}
    solve = qp_daqp.DirectSolve.solve

    def spy(self: qp_daqp.DirectSolve, n: int, levels: list[Level], hard: tuple) -> object:
        seen["problem"] = (levels, hard)
        return solve(self, n, levels, hard)

    qp_daqp.DirectSolve.solve = spy  # type: ignore[method-assign]
    state, tasks, joints = ctrl.start_state, [], []
    for _ in range(20_000):
        seen.clear()
        cmd = ctrl.step(state)
        if cmd.phase == "done":
            break
        if cmd.phase == "inside" and "problem" in seen:
            levels, (lo, up, G, g_lo, g_up) = seen["problem"]
            ref = cascade.solve(levels, HardConstraints(lo, up, G, g_up, g_lo)).x
            tasks.append(max(float(np.abs(lv.J @ (cmd.velocity - ref)).max() / max(np.abs(lv.target).max(), 1e-12))
                             for lv in levels[:2]))  # fmt: skip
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
