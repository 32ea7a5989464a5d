"""Where limits bind: the projection backend violates them, the HQP backend never does."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

import qpucm
from qpucm.paths import Line, concat

MM = 1e-3


def _deep_helix() -> qpucm.Scenario:
    """paper-rcm-helix pushed 30 mm deeper: the hexapod's 100 mm y travel runs out near the end."""
    sc = qpucm.scenarios.load("paper-rcm-helix")
    shift = pin.SE3(np.eye(3), np.array([0.0, 30 * MM, 0.0]))
    return sc.replace(path=concat(Line([0, 0, 0], [0, 30 * MM, 0]), sc.path.transformed(shift)), duration=60.0)


@pytest.fixture(scope="module")
def hexapod_runs() -> dict[str, qpucm.Result]:
    sc = _deep_helix()
    return {b: qpucm.simulate(sc, backend=b, robot="hexapod") for b in ("projection", "hqp")}


def test_projection_backend_violates_the_hexapod_travel(hexapod_runs: dict[str, qpucm.Result]) -> None:
    assert hexapod_runs["projection"].metrics["joint_limit_violation"] > 5 * MM


def test_hqp_backend_keeps_the_hexapod_travel_and_the_rcm(hexapod_runs: dict[str, qpucm.Result]) -> None:
    r = hexapod_runs["hqp"]
    assert r.metrics["joint_limit_violation"] <= 1e-9
    assert r.metrics["rcm_angle_deg"]["mean"] <= 0.01
    assert not r.completed  # the path goes deeper than the travel allows: it stops at the limit
    q_y = r.trajectory.q[:, 1]
    assert q_y.max() == pytest.approx(r.robot.q_max[1], abs=1e-6)  # it reached the limit and stayed on it


@pytest.fixture(scope="module")
def panda_runs() -> dict[str, qpucm.Result]:
    sc = qpucm.scenarios.load("paper-rcm-helix")
    robot, q0 = qpucm.robots.place_for("panda", sc)
    # a safety range on joint 6, 0.06 rad above its start: the helix needs 0.12
    tight = dataclasses.replace(robot, q_max=np.where(np.arange(7) == 5, q0 + 0.06, robot.q_max))
    return {b: qpucm.simulate(sc, backend=b, robot=tight) for b in ("projection", "hqp")}


def test_panda_near_a_joint_limit(panda_runs: dict[str, qpucm.Result]) -> None:
    assert panda_runs["projection"].metrics["joint_limit_violation"] > 0.05
    hqp = panda_runs["hqp"]
    assert hqp.metrics["joint_limit_violation"] <= 1e-9
    assert hqp.completed  # the redundancy of the 7th joint takes over
    assert hqp.metrics["rcm_angle_deg"]["mean"] <= 0.01
    assert hqp.metrics["pf_mm"]["median"] <= 0.01


@pytest.mark.parametrize(
    "name,robot",
    [
        ("paper-ucm-murocs", None),
        ("bench-ucm-spiral-straight", None),
        ("bench-ucm-spiral-curved", None),
        ("bench-ucm-spiral-curved", "hexapod"),  # the hexapod's travel pushes the tool against the wall
    ],
)
def test_hqp_keeps_the_tool_inside_the_wall(name: str, robot: str | None) -> None:
    sc = qpucm.scenarios.load(name)
    r = qpucm.simulate(sc, backend="hqp", robot=robot)
    inside = r.trajectory.phase == "inside"
    assert r.completed or robot is not None
    assert r.trajectory.d_rcm_mm[inside].max() <= 1e3 * sc.d_cri


@pytest.mark.parametrize("solver", qpucm.hierarchy.SOLVERS)
def test_an_infeasible_step_is_safe_and_says_why(solver: str) -> None:
    sc = qpucm.scenarios.load("bench-ucm-spiral-straight", lost_distance=0.1)  # not a lost state here
    ctrl = qpucm.Controller(sc, backend="hqp", solver=solver)
    ctrl.phase = "inside"
    # 50 mm beyond a 1 mm wall: getting back within one period needs more than the twist bounds allow
    oMe = pin.SE3(np.eye(3), np.array([50 * MM, 0.0, 0.0])) * qpucm.aligned_start(sc.tool, sc.incision, -5 * MM)
    cmd = ctrl.step(oMe)
    np.testing.assert_array_equal(cmd.velocity, 0.0)
    assert cmd.status == "degraded"
    assert any(note.startswith("hqp: infeasible") and "exit" in note for note in cmd.notes), cmd.notes


def test_a_joint_beyond_its_limit_is_driven_back_and_reported() -> None:
    sc = qpucm.scenarios.load("paper-rcm-helix", lost_distance=0.1)  # 50 mm off the incision: not lost here
    ctrl = qpucm.Controller(sc, backend="hqp", robot="hexapod")
    q = ctrl.start_state
    q[2] = ctrl.robot.q_max[2] + 0.05  # 50 mm beyond the z travel
    ctrl.phase = "inside"
    cmd = ctrl.step(q)
    assert cmd.velocity[2] == pytest.approx(-ctrl.robot.v_max[2])
    assert np.all(np.abs(cmd.velocity) <= ctrl.robot.v_max + 1e-12)
    assert cmd.status == "degraded" and any("beyond its limit" in n for n in cmd.notes)


@pytest.mark.parametrize("robot", [None, "hexapod", "panda"])
@pytest.mark.parametrize("backend", ["projection", "hqp"])
@pytest.mark.parametrize("name", qpucm.scenarios.names())
def test_every_scenario_runs_on_every_robot_and_backend(name: str, backend: str, robot: str | None) -> None:
    """A short run (3 s) of each combination; the README table has the full runs."""
    sc = qpucm.scenarios.load(name, duration=3.0)
    r = qpucm.simulate(sc, backend=backend, robot=robot)  # type: ignore[arg-type]
    assert np.all(np.isfinite(r.trajectory.twist))
    if robot is not None:
        assert r.trajectory.q.shape == (len(r.trajectory), r.robot.nq)
    if backend == "hqp":
        assert r.metrics["joint_limit_violation"] <= 1e-9


@pytest.mark.parametrize("robot", [None, "panda"])
def test_the_final_check_zeroes_a_non_finite_command_and_scales_a_fast_one(robot: str | None) -> None:
    """The last bound of every step (``Limits.bounded``): with and without a robot, a NaN command becomes
    zero ("failed"), one beyond the speed bounds is scaled onto them ("saturated"), one within is left."""
    from qpucm.command import StepEvents
    from qpucm.limits import Limits

    sc = qpucm.scenarios.load("paper-rcm-helix")
    ctrl = qpucm.Controller(sc, robot=robot)
    limits = Limits(sc, ctrl.robot)
    J_e = None if ctrl.robot is None else ctrl.robot.jacobian(ctrl.start_state)
    n = 6 if J_e is None else J_e.shape[1]
    twist_of = (lambda x: x) if J_e is None else (lambda x: J_e @ x)

    events = StepEvents()
    v, twist = limits.bounded(np.full(n, np.nan), J_e, events)
    assert events.status == "failed" and not v.any() and not twist.any()

    rng = np.random.default_rng(3)
    slow = rng.normal(size=n)
    slow *= 0.5 * min(
        sc.max_linear_speed / np.linalg.norm(twist_of(slow)[:3]),
        sc.max_angular_speed / np.linalg.norm(twist_of(slow)[3:]),
    )
    if ctrl.robot is not None:
        slow *= min(1.0, 0.5 * np.min(ctrl.robot.v_max / np.abs(slow)))
    events = StepEvents()
    v, twist = limits.bounded(slow, J_e, events)
    assert events.status == "ok" and np.array_equal(v, slow)
    np.testing.assert_allclose(twist, twist_of(slow), rtol=1e-12)

    fast = 40.0 * slow  # beyond a bound
    events = StepEvents()
    v, twist = limits.bounded(fast, J_e, events)
    assert events.status == "saturated"
    scale = v[0] / fast[0]
    np.testing.assert_allclose(v, scale * fast, rtol=1e-12)
    binding = [
        np.linalg.norm(twist[:3]) / sc.max_linear_speed,
        np.linalg.norm(twist[3:]) / sc.max_angular_speed,
        *([] if ctrl.robot is None else np.abs(v) / ctrl.robot.v_max),
    ]
    assert max(binding) == pytest.approx(1.0, rel=1e-12)  # on the tightest bound, within every other
