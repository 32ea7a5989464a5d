"""A user's own tasks, defined here and nowhere in the package (docs/design.md, "How to add a task"):
an inequality (the tool tip stays above a plane) and a joint-space task (hold one joint still), in a
custom stack, on both backends and every robot, with no change to the package."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from fd_registry import fd_case, joint_differences, record, twist_differences

import qpucm


class TipAbovePlane(qpucm.Task):
    """The tool tip stays on the side of a plane its normal points to (world frame): the height
    ``h = n . (O_t - p0)`` [m] keeps ``h >= 0`` through the velocity damper ``dh/dt >= -gain h``."""

    name = "above_plane"
    has_equality_rows = False
    has_inequality_rows = True

    def __init__(self, tool: qpucm.Tool, point: np.ndarray, normal: np.ndarray, gain: float = 5.0) -> None:
        self.tip = np.asarray(tool.tip, dtype=float)
        self.point = np.asarray(point, dtype=float)
        self.normal = np.asarray(normal, dtype=float) / np.linalg.norm(normal)
        self.gain = gain  # [1/s]; gain * dt <= 1 keeps the discrete approach monotone

    def height(self, oMe: pin.SE3) -> float:
        """``h`` [m] at the pose ``oMe``."""
        return float(self.normal @ (oMe.act(self.tip) - self.point))

    def evaluate(self, k: qpucm.Kinematics) -> qpucm.TaskRecord:
        # d O_t / dt (world) = oRe (v - [tip]x w): the row over the twist in R_e
        G = (self.normal @ k.oMe.rotation) @ np.hstack((np.eye(3), -pin.skew(self.tip)))
        h = self.height(k.oMe)
        bounds = qpucm.Bounds(G[None, :], np.array([-self.gain * h]), np.array([np.inf]))
        return qpucm.TaskRecord(self.name, np.array([h]), np.zeros((0, 6)), np.zeros(0), bounds=bounds)


class HoldJoint(qpucm.Task):
    """Joint ``index`` does not move: ``q_dot[index] = 0`` (one row over the joint velocities)."""

    name = "hold_joint"
    space = "joint"

    def __init__(self, nv: int, index: int) -> None:
        self.row = np.zeros((1, nv))
        self.row[0, index] = 1.0
        self.index = index

    def evaluate(self, k: qpucm.Kinematics) -> qpucm.TaskRecord:
        assert k.q is not None
        return qpucm.TaskRecord(self.name, k.q[self.index : self.index + 1], self.row, np.zeros(1), space="joint")


SC = qpucm.scenarios.load("paper-rcm-helix", duration=12.0)
DEPTH = 8e-3  # the plane 8 mm below the incision: the path's first line goes 13 mm deep
PLANE = TipAbovePlane(SC.tool, SC.incision.act(np.array([0.0, DEPTH, 0.0])), -SC.incision.rotation[:, 1])


@fd_case(TipAbovePlane, "plane row")
def _plane_row(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    oMe = SC.start * pin.exp6(rng.normal(size=6) * 0.1)
    bounds = record(PLANE, oMe).bounds
    assert bounds is not None
    return bounds.G, twist_differences(lambda M: np.array([PLANE.height(M)]), oMe)


@fd_case(HoldJoint, "joint row")
def _hold_row(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    model = pin.buildSampleModelManipulator()
    q = pin.randomConfiguration(model)
    task = HoldJoint(model.nv, 2)
    rec = task.evaluate(qpucm.Kinematics(pin.SE3.Identity(), q, None))
    return rec.jacobian, joint_differences(lambda x: x[2:3], model, q)


def _stack(robot: str | None) -> qpucm.Stack:
    joint = (("hold_joint",),) if robot else ()
    return qpucm.Stack(inside=(("rcm",), ("above_plane",), ("path_following",), *joint))


@pytest.mark.parametrize("robot", [None, "hexapod", "panda"])
def test_hqp_honours_both_user_tasks(robot: str | None) -> None:
    tasks: dict[str, qpucm.Task] = {"above_plane": PLANE}
    if robot:
        nv = qpucm.robots.load(robot).nv
        tasks["hold_joint"] = HoldJoint(nv, 0 if robot == "panda" else 4)
    r = qpucm.simulate(SC.replace(stack=_stack(robot)), backend="hqp", robot=robot, tasks=tasks)
    traj = r.trajectory
    poses = [pin.XYZQUATToSE3(x) for x in traj.oMe]
    heights = np.array([PLANE.height(M) for M in poses])
    inside = traj.phase == "inside"
    assert inside.sum() > 300
    assert heights.min() >= -1e-6  # never below the plane (1 um for the step's second-order error)
    assert heights[inside].min() <= 1e-4  # and the plane held the tip back: the path goes 5 mm deeper
    assert r.metrics["rcm_angle_deg"]["max"] < 0.05  # the alignment, above the plane, is kept
    if robot:
        dq = traj.dq[inside, tasks["hold_joint"].index]  # type: ignore[attr-defined]
        assert np.abs(dq).max() <= 1e-6 * max(1.0, np.abs(traj.dq[inside]).max())
        assert r.metrics["joint_limit_violation"] == 0.0


def test_without_the_plane_the_tip_goes_below_it() -> None:
    """The check above can fail: the same run without the user's task crosses the plane."""
    r = qpucm.simulate(SC, backend="hqp")
    heights = [PLANE.height(pin.XYZQUATToSE3(x)) for x in r.trajectory.oMe]
    assert min(heights) < -1e-3


def test_projection_runs_a_user_equality_task() -> None:
    nv = qpucm.robots.load("panda").nv
    sc = SC.replace(stack=qpucm.Stack(inside=(("rcm",), ("path_following",), ("hold_joint",))))
    r = qpucm.simulate(sc, backend="projection", robot="panda", tasks={"hold_joint": HoldJoint(nv, 0)})
    inside = r.trajectory.phase == "inside"
    assert np.abs(r.trajectory.dq[inside, 0]).max() <= 1e-9
    assert r.metrics["pf_mm"]["median"] < 0.01


def test_projection_refuses_an_inequality_only_stack() -> None:
    with pytest.raises(qpucm.InvalidArgumentError, match=r"above_plane.*inequality rows only.*hqp"):
        qpucm.Controller(SC.replace(stack=_stack(None)), backend="projection", tasks={"above_plane": PLANE})


def test_a_joint_task_needs_a_robot_and_names_must_be_known() -> None:
    sc = SC.replace(stack=qpucm.Stack(inside=(("rcm",), ("path_following",), ("hold_joint",))))
    with pytest.raises(qpucm.InvalidArgumentError, match="joint task"):
        qpucm.Controller(sc, backend="hqp", tasks={"hold_joint": HoldJoint(6, 0)})
    with pytest.raises(qpucm.UnknownNameError, match="'hold_joint'") as err:
        qpucm.Controller(sc, backend="hqp")
    assert "path_following" in err.value.valid and "posture" in err.value.valid


@pytest.mark.parametrize("backend", ["projection", "hqp"])
def test_tasks_sharing_a_level_are_solved_together(backend: str) -> None:
    """One level of the alignment and the path following (5 rows over the 6 twist components, full rank):
    the step meets both, as one level (the controller merges the records of a level before the backend)."""
    sc = SC.replace(stack=qpucm.Stack(inside=(("rcm", "path_following"),)))
    ctrl = qpucm.Controller(sc, backend=backend)  # type: ignore[arg-type]
    ctrl.phase = "inside"
    state = ctrl.start_state
    cmd = ctrl.step(state)
    assert cmd.stack == ("rcm", "path_following") and cmd.status in ("ok", "damped")
    k = qpucm.Kinematics(cmd.oMe)
    ctrl.path_following.reset()  # the record the step solved (its evaluation advanced the path)
    for name in ("rcm", "path_following"):
        rec = ctrl.tasks[name].evaluate(k)
        np.testing.assert_allclose(rec.jacobian @ cmd.velocity, rec.target, atol=1e-9)
