"""Finite-difference checks of every task's rows: the printed Jacobians (eqs 13, 5, 45), the rows each
record exports, the rows the pipeline chains with a robot's Jacobian, and the joint-space tasks.

Every concrete Task subclass must register a case in :mod:`fd_registry`, or the registry test fails.
"""

from __future__ import annotations

import fd_clearance  # noqa: F401  (registers the clearance rows' cases)
import fd_tilt_depth  # noqa: F401  (registers the tilt and depth rows' cases)
import numpy as np
import pinocchio as pin
import pytest
from conftest import INCISION, TOOLS, pose_near_incision
from fd_registry import (
    CASES,
    TOLERANCE,
    check,
    fd_case,
    joint_differences,
    record,
    relative_error,
    twist_differences,
)

import qpucm
from qpucm.paths import Line
from qpucm.tasks import Task
from qpucm.tasks.task import orthonormal_complement


def _alignment_record(task: qpucm.RCMTask, tool: qpucm.Tool):  # type: ignore[no-untyped-def]
    """The record's two rows against the derivative of ``B^T e_rcm``, ``B`` frozen at the state."""

    def case(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        oMe = pose_near_incision(tool, rng)
        B = orthonormal_complement(task.geometry(oMe).u_er)
        return record(task, oMe).jacobian, twist_differences(lambda M: B.T @ task.error(M), oMe)

    return case


for _name, _tool in TOOLS.items():
    _rcm = qpucm.RCMTask(_tool, INCISION.translation)
    _ucm = qpucm.UCMTask(_tool, INCISION)
    _wall = qpucm.UCMWallTask(_tool, INCISION)
    _approach = qpucm.ApproachTask(_tool, INCISION)

    def _eq13(rng: np.random.Generator, t: qpucm.RCMTask = _rcm, tool: qpucm.Tool = _tool):  # type: ignore[no-untyped-def]
        oMe = pose_near_incision(tool, rng)
        return t.jacobian(oMe), twist_differences(t.error, oMe)

    def _wall_row(rng: np.random.Generator, t: qpucm.UCMWallTask = _wall, tool: qpucm.Tool = _tool):  # type: ignore[no-untyped-def]
        oMe = pose_near_incision(tool, rng)
        bounds = record(t, oMe).bounds
        assert bounds is not None
        return bounds.G, twist_differences(lambda M: np.array([t.distance(M)]), oMe)

    def _wall_rate(rng: np.random.Generator, t: qpucm.UCMWallTask = _wall, tool: qpucm.Tool = _tool):  # type: ignore[no-untyped-def]
        oMe = pose_near_incision(tool, rng)
        rates = [t.rate(qpucm.Kinematics(oMe), x) for x in np.eye(6)]  # the look-ahead's rate, per unit twist
        return np.array([rates]), twist_differences(lambda M: np.array([t.distance(M)]), oMe)

    def _app(rng: np.random.Generator, t: qpucm.ApproachTask = _approach, tool: qpucm.Tool = _tool):  # type: ignore[no-untyped-def]
        oMe = pose_near_incision(tool, rng)
        return record(t, oMe).jacobian, twist_differences(t.error, oMe)

    def _pf(rng: np.random.Generator, tool: qpucm.Tool = _tool):  # type: ignore[no-untyped-def]
        oMe = pose_near_incision(tool, rng)
        tip = INCISION.actInv(oMe.act(tool.tip))  # a path through the tip's neighbourhood
        t = qpucm.PathFollowingTask(tool, INCISION, Line(tip - [0, 1e-3, 0], tip + [0, 0.02, 0]))
        return record(t, oMe).jacobian, twist_differences(t.feature, oMe)

    fd_case(qpucm.RCMTask, f"eq 13, {_name}")(_eq13)
    fd_case(qpucm.RCMTask, f"record, {_name}")(_alignment_record(_rcm, _tool))
    fd_case(qpucm.UCMTask, f"record, {_name}")(_alignment_record(_ucm, _tool))
    fd_case(qpucm.UCMWallTask, f"wall row, {_name}")(_wall_row)
    fd_case(qpucm.UCMWallTask, f"wall rate, {_name}")(_wall_rate)
    fd_case(qpucm.ApproachTask, f"record, {_name}")(_app)
    fd_case(qpucm.PathFollowingTask, f"record, {_name}")(_pf)


@fd_case(qpucm.NoSpinTask, "record: the rotation of R_e")
def _no_spin(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    oMe = pin.SE3.Random()
    R0 = oMe.rotation.copy()
    return record(qpucm.NoSpinTask(), oMe).jacobian, twist_differences(lambda M: pin.log3(R0.T @ M.rotation), oMe)


def _panda() -> tuple[qpucm.robots.Robot, np.ndarray]:
    return qpucm.robots.place_for("panda", qpucm.scenarios.load("paper-rcm-helix"))


@fd_case(qpucm.PostureTask, "record: over the Panda's joints")
def _posture(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    robot, q0 = _panda()
    task = qpucm.PostureTask(robot.model, q0, gain=2.0)
    q = q0 + rng.normal(size=robot.nq) * 0.1
    rec = task.evaluate(qpucm.Kinematics(robot.pose(q), q, robot.jacobian(q)))
    return rec.jacobian, joint_differences(
        lambda x: task.evaluate(qpucm.Kinematics(robot.pose(x), x, None)).error, robot.model, q
    )


@fd_case(qpucm.PathFollowingTask, "chained by the pipeline with the Panda's J_e")
def _chained(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """What the controller solves on a robot: a twist record times the LOCAL frame Jacobian ``J_e``."""
    sc = qpucm.scenarios.load("paper-rcm-helix")
    ctrl = qpucm.Controller(sc, backend="projection", robot="panda")
    q = ctrl.start_state + rng.normal(size=7) * 0.05
    robot = ctrl.robot
    assert robot is not None
    task = ctrl.path_following
    k = qpucm.Kinematics(robot.pose(q), q, robot.jacobian(q))
    chained = ctrl._record(task, k, {})
    return chained.jacobian, joint_differences(lambda x: task.feature(robot.pose(x)), robot.model, q)


@fd_case(qpucm.UCMWallTask, "wall rate over the Panda's joints")
def _wall_rate_joints(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """The look-ahead's rate on a robot: per unit joint velocity (the row chained with ``J_e``)."""
    sc = qpucm.scenarios.load("paper-ucm-murocs")
    ctrl = qpucm.Controller(sc, backend="projection", robot="panda")
    q = ctrl.start_state + rng.normal(size=7) * 0.05
    robot, wall = ctrl.robot, ctrl.tasks["ucm_wall"]
    assert robot is not None and isinstance(wall, qpucm.UCMWallTask)
    k = qpucm.Kinematics(robot.pose(q), q, robot.jacobian(q))
    rates = [wall.rate(k, x) for x in np.eye(robot.nv)]
    return np.array([rates]), joint_differences(lambda x: np.array([wall.distance(robot.pose(x))]), robot.model, q)


def _concrete_tasks(cls: type = Task) -> set[type]:
    out = set()
    for sub in cls.__subclasses__():
        if not getattr(sub, "__abstractmethods__", None):
            out.add(sub)
        out |= _concrete_tasks(sub)
    return out


def test_every_task_has_a_finite_difference_case() -> None:
    """Also the tasks other test modules define (they register their own cases)."""
    missing = {c.__qualname__ for c in _concrete_tasks() - set(CASES)}
    assert not missing, f"tasks without a finite-difference case in fd_registry: {missing}"


_BUILT_IN = [(cls, label, case) for cls, cases in CASES.items() for label, case in cases]


@pytest.mark.parametrize(
    ("task_class", "label", "case"), _BUILT_IN, ids=[f"{c.__name__}: {lb}" for c, lb, _ in _BUILT_IN]
)
def test_rows_match_finite_differences(task_class: type, label: str, case) -> None:  # type: ignore[no-untyped-def]
    states = 10 if "Panda" in label else None
    assert check(case, **({"states": states} if states else {})) <= TOLERANCE


def test_every_registered_case_passes() -> None:
    """The cases registered after this module was collected (tasks defined by other test modules)."""
    late = [(c, lb, case) for c, cases in CASES.items() for lb, case in cases if (c, lb, case) not in _BUILT_IN]
    for task_class, label, case in late:
        assert check(case, states=10) <= TOLERANCE, f"{task_class.__name__}: {label}"


def test_curved_tool_beyond_its_radius_is_still_exact() -> None:
    """Paper's untreated case d_rcm > r_Ct: the closest-point projection keeps eq 38 valid."""
    tool = qpucm.CurvedTool(0.01, 0.02)
    task = qpucm.RCMTask(tool, INCISION)
    rng = np.random.default_rng(3)
    for _ in range(10):
        # incision 2.5 radii from the centre of curvature, in the arc's plane: d_rcm = 1.5 r
        angle = rng.uniform(0.3, 1.2)
        p = tool.centre + 2.5 * tool.radius * np.array([-np.cos(angle), np.sin(angle), 0.0])
        R = pin.exp3(rng.normal(size=3))
        oMe = pin.SE3(R, INCISION.translation - R @ p)
        assert task.geometry(oMe).d_norm > tool.radius
        assert relative_error(task.jacobian(oMe), twist_differences(task.error, oMe)) <= TOLERANCE


def test_alignment_records_are_the_printed_rows_in_the_plane_normal_to_u_er(tool: qpucm.Tool) -> None:
    """The compiled record rows are eq 13's in the basis ``B`` normal to ``u_er`` (numpy reference)."""
    rng = np.random.default_rng(11)
    rcm = qpucm.RCMTask(tool, INCISION.translation)
    ucm = qpucm.UCMTask(tool, INCISION)
    for _ in range(20):
        oMe = pose_near_incision(tool, rng)
        B = orthonormal_complement(rcm.geometry(oMe).u_er)
        for task in (rcm, ucm):
            rec = record(task, oMe)
            np.testing.assert_allclose(
                rec.jacobian, B.T @ task.jacobian(oMe), rtol=0, atol=1e-12 * (1 + abs(rec.jacobian).max())
            )
            np.testing.assert_allclose(rec.error, B.T @ task.error(oMe), rtol=0, atol=1e-15)
