"""The public surface of docs/design.md."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

import qpucm


def test_star_import_and_sorted_all() -> None:
    namespace: dict[str, object] = {}
    exec("from qpucm import *", namespace)
    for name in qpucm.__all__:
        assert name in namespace
    assert qpucm.__all__ == sorted(qpucm.__all__)
    assert qpucm.paths.__all__ == sorted(qpucm.paths.__all__)


def test_scenarios_listing_and_overrides() -> None:
    names = qpucm.scenarios.names()
    assert names == [
        "paper-outside",
        "paper-rcm-helix",
        "paper-ucm-murocs",
        "bench-rcm-spiral",
        "bench-ucm-spiral-straight",
        "bench-ucm-spiral-curved",
        "fig3-behind-obstacle",
        "ucm-vessel",
    ]
    sc = qpucm.scenarios.load("paper-rcm-helix", lam=0.1)
    assert isinstance(sc, qpucm.Scenario) and sc.lam == 0.1
    assert qpucm.scenarios.load().name == "paper-rcm-helix"


def test_rcm_task_returns_the_three_printed_rows() -> None:
    task = qpucm.RCMTask(qpucm.StraightTool(0.1), np.array([0.0, 0.08, 0.001]))
    assert task.error(pin.SE3.Identity()).shape == (3,)
    assert task.jacobian(pin.SE3.Identity()).shape == (3, 6)
    assert task.evaluate(qpucm.Kinematics(pin.SE3.Identity())).jacobian.shape == (2, 6)


def test_controller_step_and_simulate_metrics() -> None:
    sc = qpucm.scenarios.load("paper-rcm-helix", duration=1.0)
    ctrl = qpucm.Controller(sc, backend="projection", projector="exact")
    cmd = ctrl.step(sc.start)
    assert cmd.velocity.shape == (6,) and cmd.phase in ("outside", "inside", "done")
    r = qpucm.simulate(sc)
    for key in ("rcm_angle_deg", "ucm_lateral_mm", "pf_mm"):
        assert set(r.metrics[key]) == {"median", "mean", "std", "max"}
    assert r.metrics["joint_limit_violation"] == 0.0
    assert r.metrics["steps"] == len(r.trajectory) == 101
