"""Finite-difference checks of every task Jacobian (docs/design.md: relative error <= 1e-5).

Every concrete Task subclass must have an entry in FEATURES, or the registry test fails.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin
import pytest
from conftest import INCISION, numeric_jacobian, pose_near_incision, relative_error

import qpucm
from qpucm.paths import Line
from qpucm.tasks import Task

TOLERANCE = 1e-5
STATES = 40

Pair = tuple[Callable[[pin.SE3], np.ndarray], Callable[[pin.SE3], np.ndarray]]


def _rcm(tool: qpucm.Tool) -> list[Pair]:
    t = qpucm.RCMTask(tool, INCISION.translation)
    return [(t.error, t.jacobian)]


def _ucm(tool: qpucm.Tool) -> list[Pair]:
    t = qpucm.UCMTask(tool, INCISION)
    return [(t.error, t.jacobian), (t.distance, t.distance_jacobian)]


def _approach(tool: qpucm.Tool) -> list[Pair]:
    t = qpucm.ApproachTask(tool, INCISION)
    return [(t.error, t.jacobian)]


def _path_following(tool: qpucm.Tool) -> list[Pair]:
    t = qpucm.PathFollowingTask(tool, INCISION, Line([0, 0, 0], [0, 0.02, 0]))
    return [(t.feature, t.jacobian)]


FEATURES: dict[type[Task], Callable[[qpucm.Tool], list[Pair]]] = {
    qpucm.RCMTask: _rcm,
    qpucm.UCMTask: _ucm,
    qpucm.ApproachTask: _approach,
    qpucm.PathFollowingTask: _path_following,
}


def _concrete_tasks(cls: type = Task) -> set[type]:
    out = set()
    for sub in cls.__subclasses__():
        if not getattr(sub, "__abstractmethods__", None):
            out.add(sub)
        out |= _concrete_tasks(sub)
    return out


def test_every_task_has_a_finite_difference_fixture() -> None:
    missing = _concrete_tasks() - set(FEATURES)
    assert not missing, f"tasks without a finite-difference test: {missing}"


@pytest.mark.parametrize("task_class", list(FEATURES), ids=lambda c: c.__name__)
def test_jacobian_matches_finite_differences(task_class: type[Task], tool: qpucm.Tool) -> None:
    rng = np.random.default_rng(7)
    pairs = FEATURES[task_class](tool)
    worst = 0.0
    for _ in range(STATES):
        oMe = pose_near_incision(tool, rng)
        for feature, jacobian in pairs:
            J = np.atleast_2d(jacobian(oMe))
            assert J.shape == (np.atleast_1d(feature(oMe)).size, 6)
            worst = max(worst, relative_error(J, numeric_jacobian(feature, oMe)))
    assert worst <= TOLERANCE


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
        g = task.geometry(oMe)
        assert g.d_norm > tool.radius
        assert relative_error(task.jacobian(oMe), numeric_jacobian(task.error, oMe)) <= TOLERANCE


def test_records_export_the_checked_jacobians(tool: qpucm.Tool) -> None:
    """What a backend reads (``evaluate``, computed by the compiled kernels) is what the
    finite differences above check: the full rows, or the alignment rows in the basis
    ``B`` normal to ``u_er`` (numpy reference :func:`orthonormal_complement`)."""
    from qpucm.tasks.task import orthonormal_complement

    rng = np.random.default_rng(11)
    rcm = qpucm.RCMTask(tool, INCISION.translation)
    ucm = qpucm.UCMTask(tool, INCISION)
    approach = qpucm.ApproachTask(tool, INCISION)
    for _ in range(STATES):
        oMe = pose_near_incision(tool, rng)
        B = orthonormal_complement(rcm.geometry(oMe).u_er)
        for task in (rcm, ucm):
            rec = task.evaluate(oMe)
            np.testing.assert_allclose(
                rec.jacobian, B.T @ task.jacobian(oMe), rtol=0, atol=1e-12 * (1 + abs(rec.jacobian).max())
            )
            np.testing.assert_allclose(rec.error, B.T @ task.error(oMe), rtol=0, atol=1e-15)
        assert ucm.evaluate(oMe).bounds is not None
        np.testing.assert_allclose(ucm.evaluate(oMe).bounds.G[0], ucm.distance_jacobian(oMe), atol=1e-12)
        np.testing.assert_allclose(approach.evaluate(oMe).jacobian, approach.jacobian(oMe), atol=1e-15)
        # the path task's record, on a path through the tip's neighbourhood
        tip = INCISION.actInv(oMe.act(tool.tip))
        pf = qpucm.PathFollowingTask(tool, INCISION, Line(tip - [0, 1e-3, 0], tip + [0, 0.02, 0]))
        d_pf = pf.error(oMe)
        rec = pf.evaluate(oMe)
        np.testing.assert_allclose(rec.jacobian, pf.jacobian(oMe), atol=1e-15)
        np.testing.assert_allclose(rec.error, d_pf, atol=1e-15)
