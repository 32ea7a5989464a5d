"""A controller that notices when it is lost (a state jump) or stalled (no progress), stops safely and says so."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

import qpucm
from qpucm.progress import PROGRESS_STEP

MM = 1e-3
CURVED = qpucm.CurvedTool(0.025, 0.05)


def _inside(sc: qpucm.Scenario, robot: str | None = None) -> qpucm.Controller:
    ctrl = qpucm.Controller(sc, backend="hqp", robot=robot)
    ctrl.phase = "inside"
    return ctrl


@pytest.mark.parametrize("jump", [1.0, 1e3])
@pytest.mark.parametrize("tool", ["straight", "curved"])
def test_a_pose_jump_inside_is_a_fault_with_a_zero_command(tool: str, jump: float) -> None:
    """Before: a curved tool 1 km away got status "ok" and 0.93 rad/s."""
    sc = qpucm.scenarios.load("paper-rcm-helix")
    if tool == "curved":
        sc = sc.replace(tool=CURVED, start=qpucm.aligned_start(CURVED, sc.incision, -5 * MM))
    ctrl = _inside(sc)
    near = qpucm.aligned_start(sc.tool, sc.incision, -5 * MM)
    assert ctrl.step(near).status != "fault"
    cmd = ctrl.step(pin.SE3(np.eye(3), np.array([jump, 0.0, 0.0])) * near)
    assert cmd.status == "fault"
    np.testing.assert_array_equal(cmd.velocity, 0.0)
    np.testing.assert_array_equal(cmd.twist, 0.0)
    assert any(note.startswith("lost: ||d_rcm||") for note in cmd.notes), cmd.notes
    assert ctrl.step(near).status != "fault"  # back where it was: it goes on


def test_an_orientation_jump_inside_is_a_fault() -> None:
    sc = qpucm.scenarios.load("paper-ucm-murocs")
    ctrl = _inside(sc)
    near = qpucm.aligned_start(sc.tool, sc.incision, -5 * MM)
    spun = near * pin.SE3(pin.exp3(np.array([0.0, 0.0, 1.0])), np.zeros(3))  # 57 deg about O_e
    cmd = ctrl.step(spun)
    assert cmd.status == "fault" and not np.any(cmd.velocity)


def test_a_joint_jump_on_the_panda_is_a_fault() -> None:
    sc = qpucm.scenarios.load("paper-rcm-helix")
    ctrl = _inside(sc, robot="panda")
    q = ctrl.start_state
    q[0] += 0.5  # the base joint turned by 29 deg: the tool is centimetres off the incision
    cmd = ctrl.step(q)
    assert cmd.status == "fault" and cmd.velocity.shape == (7,) and not np.any(cmd.velocity)


def test_the_lost_limits_are_the_scenarios() -> None:
    sc = qpucm.scenarios.load("paper-rcm-helix", lost_distance=1.0, lost_angle=np.pi)
    ctrl = _inside(sc)
    near = qpucm.aligned_start(sc.tool, sc.incision, -5 * MM)
    assert ctrl.step(pin.SE3(np.eye(3), np.array([0.5, 0.0, 0.0])) * near).status != "fault"


@dataclasses.dataclass
class GlitchingCamera(qpucm.PoseSensor):
    """A camera whose frames between ``start`` and ``end`` [s] show the tool ``offset`` [m] away."""

    start: float = 6.0
    end: float = 6.2
    offset: float = 1.0

    def measure(self, t: float, oMe: pin.SE3) -> pin.SE3:
        frame = super().measure(t, oMe)
        if self.start <= t < self.end:
            return pin.SE3(np.eye(3), np.array([self.offset, 0.0, 0.0])) * frame
        return frame


def test_a_camera_glitch_is_ridden_out_and_counted() -> None:
    sc = qpucm.scenarios.load("paper-rcm-helix")
    r = qpucm.simulate(sc, backend="hqp", sensor=GlitchingCamera(rate=1e3))
    assert r.completed and r.metrics["outcome"] == "completed"
    assert r.metrics["fault_steps"] == 20  # 0.2 s at 100 Hz
    faults = r.trajectory.status == "fault"
    np.testing.assert_array_equal(r.trajectory.twist[faults], 0.0)


def test_a_lost_state_that_persists_ends_the_run_as_a_fault() -> None:
    sc = qpucm.scenarios.load("paper-rcm-helix", stall_time=1.0)
    r = qpucm.simulate(sc, backend="hqp", sensor=GlitchingCamera(rate=1e3, start=6.0, end=1e9))
    assert not r.completed
    assert r.metrics["outcome"] == "fault"
    assert r.metrics["stop_reason"].startswith("no progress for 1 s"), r.metrics["stop_reason"]
    assert r.trajectory.t[-1] == pytest.approx(7.0, abs=0.1)  # the last progress before 6 s, then 1 s


def _across(sc: qpucm.Scenario) -> pin.SE3:
    """The tool's tip exactly at the incision, its axis across ``r_y`` (turned 90 deg about ``r_z``)."""
    at = qpucm.aligned_start(sc.tool, sc.incision, offset=0.0)
    turn = pin.SE3(pin.exp3(np.array([0.0, 0.0, np.pi / 2])), np.zeros(3))
    return sc.incision * turn * sc.incision.inverse() * at


@pytest.mark.parametrize("backend", ["projection", "hqp"])
def test_a_tool_entering_across_the_incision_stalls(backend: str) -> None:
    """Before: "ok" for 2,000 steps with progress 0."""
    sc = qpucm.scenarios.load("paper-rcm-helix")
    r = qpucm.simulate(sc.replace(start=_across(sc)), backend=backend)  # type: ignore[arg-type]
    assert not r.completed
    assert r.metrics["outcome"] == "stalled"
    assert r.metrics["stop_reason"].startswith("no progress for 5 s (inside, at 0 of"), r.metrics
    assert r.trajectory.status[-1] == "stalled" and not np.any(r.trajectory.twist[-1])
    assert r.trajectory.t[-1] == pytest.approx(sc.stall_time, abs=2 * sc.dt)


def test_the_stall_time_is_the_scenarios_and_a_stalled_controller_stays_stopped() -> None:
    sc = qpucm.scenarios.load("paper-rcm-helix", stall_time=0.5)
    sc = sc.replace(start=_across(sc))
    ctrl = qpucm.Controller(sc)
    statuses = [ctrl.step(sc.start).status for _ in range(60)]
    assert statuses.index("stalled") == 50  # 0.5 s at 100 Hz
    assert set(statuses[50:]) == {"stalled"}
    ctrl.reset()
    assert ctrl.step(sc.start).status != "stalled"


def test_slow_progress_is_not_a_stall() -> None:
    """A slow approach (its exponential tail) and a path that moves on by PROGRESS_STEP in half the
    stall time are not stopped."""
    sc = qpucm.scenarios.load("paper-rcm-helix", gamma=0.3, v_tis=2 * PROGRESS_STEP, stall_time=1.0)
    r = qpucm.simulate(sc.replace(duration=30.0), backend="hqp")
    assert np.count_nonzero(r.trajectory.phase == "inside") > 500
    assert r.metrics["outcome"] == "time limit" and r.metrics["stop_reason"] == ""


@pytest.mark.parametrize(
    "field,value,needle",
    [
        ("lost_distance", 1e-3, "lost_distance"),  # not above d_cri (UCM)
        ("lost_distance", -1.0, "lost_distance"),
        ("lost_angle", 4.0, "lost_angle"),
        ("stall_time", 0.0, "stall_time"),
        ("stall_time", float("inf"), "stall_time"),
    ],
)
def test_bad_lost_and_stall_settings_name_the_field(field: str, value: float, needle: str) -> None:
    with pytest.raises(qpucm.InvalidArgumentError, match=needle):
        qpucm.scenarios.load("paper-ucm-murocs", **{field: value})
