"""Parity: the HQP backend (every solver, qpsolvers' included) gives the projection backend's exact twist
when no limit binds."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import qpucm
from qpucm.hierarchy.hqp import solver_names

SCENARIOS = ["paper-rcm-helix", "paper-ucm-murocs", "bench-ucm-spiral-straight"]


def _states(sc: qpucm.Scenario, n: int, seed: int) -> list[pin.SE3]:
    """Random poses with the tip 4-12 mm inside, near the path's start, the tool near the incision."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        base = qpucm.aligned_start(sc.tool, sc.incision, offset=-rng.uniform(4e-3, 12e-3))
        out.append(base * pin.exp6(rng.normal(size=6) * np.r_[2e-4, 2e-4, 2e-4, 5e-3, 5e-3, 5e-3]))
    return out


def _inside(ctrl: qpucm.Controller) -> qpucm.Controller:
    ctrl.phase = "inside"
    return ctrl


@pytest.mark.parametrize("solver", solver_names())  # the native ones, then every qpsolvers:NAME installed
@pytest.mark.parametrize("name", SCENARIOS)
def test_hqp_twist_equals_the_exact_projection_twist(name: str, solver: str) -> None:
    sc = qpucm.scenarios.load(name)
    worst, compared = 0.0, 0
    for oMe in _states(sc, 25, seed=SCENARIOS.index(name)):
        ref = _inside(qpucm.Controller(sc)).step(oMe)
        cmd = _inside(qpucm.Controller(sc, backend="hqp", solver=solver)).step(oMe)
        assert cmd.stack == ref.stack
        if ref.status in ("saturated", "damped") or ref.region == "critical":
            continue  # a bound, the UCM wall or the adaptive damping is active: not a parity state
        assert cmd.status == ref.status, cmd.notes
        worst = max(worst, np.linalg.norm(cmd.velocity - ref.velocity) / np.linalg.norm(ref.velocity))
        compared += 1
    assert compared >= 10
    assert worst <= 1e-6


def test_paper_projector_difference_is_measured() -> None:
    """The paper's projector is not the strict hierarchy: report how far it is, do not hide it."""
    sc = qpucm.scenarios.load("paper-rcm-helix")
    diffs = []
    for oMe in _states(sc, 25, seed=5):
        exact = _inside(qpucm.Controller(sc)).step(oMe).velocity
        paper = _inside(qpucm.Controller(sc, projector="paper")).step(oMe).velocity
        hqp = _inside(qpucm.Controller(sc, backend="hqp")).step(oMe).velocity
        np.testing.assert_allclose(hqp, exact, rtol=1e-6, atol=1e-12)
        diffs.append(np.linalg.norm(paper - exact) / np.linalg.norm(exact))
    assert np.median(diffs) > 1e-3  # a real difference, printed in the README
