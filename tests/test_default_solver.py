"""The default solver (DAQP's hierarchical mode) on the built-in scenarios: it never degrades, and its
redundancy resolution is the definition's (the cascade's), not whatever DAQP's working set leaves."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import qpucm


@pytest.mark.parametrize("robot", [None, "hexapod", "panda"])
@pytest.mark.parametrize("name", qpucm.scenarios.names())
def test_the_default_solver_never_degrades(name: str, robot: str | None) -> None:
    """Whole runs. Before: DAQP's setup read the UCM level's rows at ``alpha_obs`` ~ 1e-8 as zero rows
    with a non-zero target and called the step infeasible (12 steps of paper-ucm-murocs)."""
    r = qpucm.simulate(qpucm.scenarios.load(name), backend="hqp", robot=robot)
    assert r.solver == "daqp-hierarchical"
    degraded = int(np.count_nonzero(r.trajectory.status == "degraded"))
    assert degraded == 0, r.notes


@pytest.mark.parametrize("name", ["paper-rcm-helix", "paper-ucm-murocs"])
def test_the_panda_self_motion_is_the_cascades(name: str) -> None:
    """At every state of a whole Panda run, DAQP's joint velocities agree with the ProxQP cascade's.

    The 8 task rows over 7 joints (rcm, path following, no_spin) are dependent; DAQP's minimum-norm
    level did not act on them, and the self-motion differed by up to 30 % (811 of 2,635 steps beyond
    1 %). The cascades themselves differ by up to 1e-5 at some states (ProxQP against quadprog)."""
    sc = qpucm.scenarios.load(name)
    daqp = qpucm.Controller(sc, backend="hqp", robot="panda")
    cascade = qpucm.Controller(sc, backend="hqp", solver="proxqp", robot="panda")
    assert daqp.robot is not None
    q, worst, steps = daqp.start_state, 0.0, 0
    while steps < round(sc.duration / sc.dt):
        a, b = daqp.step(q), cascade.step(q)
        worst = max(worst, float(np.linalg.norm(a.velocity - b.velocity) / max(np.linalg.norm(b.velocity), 1e-9)))
        steps += 1
        if a.phase == "done":
            break
        q = pin.integrate(daqp.robot.model, q, a.velocity * sc.dt)
    assert a.phase == "done"
    assert worst <= 2e-3, worst
