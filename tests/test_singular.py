"""docs/design.md erratum 7: singular configurations give a finite, bounded twist and say so."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import qpucm
from qpucm.paths import Line


def _controller(tool: qpucm.Tool, mode: str = "rcm") -> qpucm.Controller:
    """Without the lost-state check (``lost_distance`` 1 m): these states are singular, and reachable."""
    sc = qpucm.Scenario(
        tool=tool,
        incision=pin.SE3.Identity(),
        path=Line([0, 0, 0], [0, 0.01, 0]),
        mode=mode,  # type: ignore[arg-type]
        start=qpucm.aligned_start(tool, pin.SE3.Identity()),
        lost_distance=1.0,
    )
    return qpucm.Controller(sc)


def _bounded(cmd: qpucm.Command, sc: qpucm.Scenario) -> None:
    assert np.all(np.isfinite(cmd.velocity))
    assert np.linalg.norm(cmd.velocity[:3]) <= sc.max_linear_speed * (1 + 1e-9)  # controller.SPEED_TOL
    assert np.linalg.norm(cmd.velocity[3:]) <= sc.max_angular_speed * (1 + 1e-9)


@pytest.mark.parametrize("phase", ["outside", "inside"])
def test_incision_at_the_centre_of_curvature(phase: str) -> None:
    tool = qpucm.CurvedTool(0.02, 0.04)
    ctrl = _controller(tool)
    ctrl.phase = phase  # type: ignore[assignment]
    oMe = pin.SE3(np.eye(3), -tool.centre)  # O_r at (r, 0, 0) in R_e: 1 - d_rcm C_t = 0
    assert ctrl.rcm.geometry(oMe).status.startswith("near-singular")
    cmd = ctrl.step(oMe)
    _bounded(cmd, ctrl.scenario)
    assert cmd.status in ("degraded", "saturated")
    assert any("curvature" in note for note in cmd.notes)


def test_incision_at_the_end_effector_origin() -> None:
    tool = qpucm.StraightTool(0.1)
    ctrl = _controller(tool)
    cmd = ctrl.step(pin.SE3.Identity())  # O_e on O_r
    _bounded(cmd, ctrl.scenario)
    assert cmd.status in ("degraded", "saturated")
    assert any("coincides with O_e" in note for note in cmd.notes)


def test_near_singular_curvature_keeps_a_finite_jacobian() -> None:
    tool = qpucm.CurvedTool(0.02, 0.04)
    task = qpucm.RCMTask(tool, pin.SE3.Identity())
    for eps in (1e-3, 1e-6, 1e-9, 0.0):
        oMe = pin.SE3(np.eye(3), -(tool.centre + np.array([eps, 0.0, 0.0])))
        assert np.all(np.isfinite(task.jacobian(oMe)))
        assert np.all(np.isfinite(task.evaluate(qpucm.Kinematics(oMe)).jacobian))


def test_ucm_far_outside_the_wall_switches_to_alignment_first() -> None:
    tool = qpucm.StraightTool(0.1)
    ctrl = _controller(tool, "ucm")
    ctrl.phase = "inside"
    oMe = pin.SE3(np.eye(3), np.array([5e-3, 0.0, 0.0])) * qpucm.aligned_start(tool, pin.SE3.Identity(), -5e-3)
    cmd = ctrl.step(oMe)
    assert cmd.region == "critical" and cmd.stack == ("rcm", "path_following")
    _bounded(cmd, ctrl.scenario)
