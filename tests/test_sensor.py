"""The camera-like pose sensor, alone and in ``simulate`` (camera feedback at 20 Hz, as in the paper), with and
without a robot (on one, the camera measures R_e's pose; the joints keep their own q and J_e)."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

import qpucm
from qpucm import PoseSensor

CAMERA = {"rate": 20.0, "position_noise": 0.05e-3, "orientation_noise": math.radians(0.05), "latency": 0.05}
# with 0.05 mm of noise the measured tip is never within the default 10 um of the incision
TOLERANCES = {"approach_tolerance": 3e-4, "angle_tolerance": math.radians(0.5)}


def _pose(x: float) -> pin.SE3:
    return pin.SE3(np.eye(3), np.array([x, 0.0, 0.0]))


def test_frames_are_held_between_captures_and_arrive_late() -> None:
    s = PoseSensor(rate=20.0, latency=0.05)
    seen = {round(t, 3): s.measure(t, _pose(t)).translation[0] for t in np.arange(0.0, 0.5, 0.01)}
    assert seen[0.0] == 0.0 and seen[0.09] == 0.0  # at rest before the start; the t=0.05 frame is due at 0.1
    assert seen[0.1] == pytest.approx(0.05) and seen[0.14] == pytest.approx(0.05)  # held for 1/20 s
    assert seen[0.15] == pytest.approx(0.1) and seen[0.49] == pytest.approx(0.4)


def test_noise_has_the_stated_standard_deviation_and_is_reproducible() -> None:
    s = PoseSensor(rate=100.0, position_noise=1e-4, orientation_noise=1e-3, seed=3)
    M = pin.SE3(pin.exp3(np.array([0.1, 0.2, 0.3])), np.array([0.1, 0.0, 0.2]))
    frames = [s.measure(k * 0.01, M) for k in range(4000)]
    dp = np.array([f.translation - M.translation for f in frames])
    dr = np.array([pin.log3(M.rotation.T @ f.rotation) for f in frames])
    np.testing.assert_allclose(dp.std(axis=0), 1e-4, rtol=0.1)
    np.testing.assert_allclose(dr.std(axis=0), 1e-3, rtol=0.1)
    s.reset()
    assert s.measure(0.0, M) == frames[0]


def test_bad_sensor_arguments_are_named() -> None:
    with pytest.raises(qpucm.InvalidArgumentError, match="rate"):
        PoseSensor(rate=0.0)
    with pytest.raises(qpucm.InvalidArgumentError, match="position_noise"):
        PoseSensor(position_noise=-1.0)
    with pytest.raises(qpucm.InvalidArgumentError, match="latency"):
        PoseSensor(latency=math.nan)
    s = PoseSensor()
    s.measure(1.0, _pose(0.0))
    with pytest.raises(qpucm.InvalidArgumentError, match="t: expected"):
        s.measure(0.5, _pose(0.0))
    sc = qpucm.scenarios.load("paper-rcm-helix")
    with pytest.raises(qpucm.InvalidArgumentError, match="sensor"):
        qpucm.simulate(sc, robot="hexapod", sensor=CAMERA)  # type: ignore[arg-type]


def test_a_perfect_sensor_changes_nothing() -> None:
    sc = qpucm.scenarios.load("paper-rcm-helix", duration=8.0)
    ref = qpucm.simulate(sc)
    r = qpucm.simulate(sc, sensor=PoseSensor(rate=1e6))  # a frame at every step, no noise, no latency
    np.testing.assert_allclose(r.trajectory.d_pf_mm, ref.trajectory.d_pf_mm, rtol=1e-9, atol=1e-12, equal_nan=True)
    np.testing.assert_allclose(r.trajectory.oMe, ref.trajectory.oMe, atol=1e-12)


def test_a_perfect_sensor_changes_nothing_on_a_robot() -> None:
    sc = qpucm.scenarios.load("bench-rcm-spiral", duration=8.0)
    ref = qpucm.simulate(sc, backend="hqp", robot="hexapod")
    r = qpucm.simulate(sc, backend="hqp", robot="hexapod", sensor=PoseSensor(rate=1e6))
    np.testing.assert_allclose(r.trajectory.q, ref.trajectory.q, atol=1e-12)
    np.testing.assert_allclose(r.trajectory.d_pf_mm, ref.trajectory.d_pf_mm, rtol=1e-9, atol=1e-12, equal_nan=True)


def test_on_a_robot_the_controller_sees_the_camera_pose_with_the_true_joints() -> None:
    sc = qpucm.scenarios.load("bench-rcm-spiral", duration=3.0)
    r = qpucm.simulate(sc, backend="hqp", robot="hexapod", sensor=PoseSensor(rate=20.0, latency=0.1))
    robot, tr = r.robot, r.trajectory
    assert robot is not None
    # the trajectory logs the true pose, that of the logged joints
    for k in (0, 30, len(tr) - 1):
        np.testing.assert_allclose(tr.oMe[k], pin.SE3ToXYZQUAT(robot.pose(tr.q[k])), atol=1e-12)
    # what the controller saw at t = 0.5 s: the frame captured at 0.4 s (due at 0.5 s)
    ctrl = qpucm.Controller(sc, backend="hqp", robot=robot)
    sensor = PoseSensor(rate=20.0, latency=0.1)
    data = robot.data()
    for k in range(11):
        true, seen = qpucm.sensor.measured_kinematics(sensor, k * sc.dt, robot, tr.q[k], data)
    np.testing.assert_allclose(pin.SE3ToXYZQUAT(seen.oMe), tr.oMe[8], atol=1e-12)
    np.testing.assert_allclose(pin.SE3ToXYZQUAT(true), tr.oMe[10], atol=1e-12)
    np.testing.assert_array_equal(seen.q, tr.q[10])
    np.testing.assert_allclose(seen.J_e, robot.jacobian(tr.q[10]), atol=1e-12)
    assert ctrl.step(seen).oMe == seen.oMe


def test_a_given_kinematics_is_checked_against_the_robot() -> None:
    sc = qpucm.scenarios.load("bench-rcm-spiral")
    on_robot = qpucm.Controller(sc, robot="hexapod")
    q = on_robot.q_start
    assert q is not None and on_robot.robot is not None
    oMe, J_e = on_robot.robot.pose(q), on_robot.robot.jacobian(q)
    with pytest.raises(qpucm.InvalidArgumentError, match="state: expected a Kinematics with a finite J_e"):
        on_robot.step(qpucm.Kinematics(oMe))
    with pytest.raises(qpucm.InvalidArgumentError, match="state.q"):
        on_robot.step(qpucm.Kinematics(oMe, q[:3], J_e))
    with pytest.raises(qpucm.InvalidArgumentError, match="state: expected a Kinematics without q"):
        qpucm.Controller(sc).step(qpucm.Kinematics(oMe, q, J_e))
    assert on_robot.step(qpucm.Kinematics(oMe, q, J_e)).velocity.shape == (6,)


@pytest.mark.parametrize("name", ["paper-rcm-helix", "bench-ucm-spiral-curved"])
def test_camera_feedback_at_20_hz_stays_stable(name: str) -> None:
    sc = qpucm.scenarios.load(name, **TOLERANCES)
    r = qpucm.simulate(sc, sensor=PoseSensor(**CAMERA, seed=1))
    m = r.metrics
    assert r.completed  # no divergence: the path is followed to its end
    assert np.all(np.isfinite(r.trajectory.twist))
    # errors at the true pose: the noise costs accuracy, within the paper's experimental figures (sec. 7)
    assert m["pf_mm"]["median"] < 0.2 and m["pf_mm"]["max"] < 1.0
    if sc.mode == "rcm":
        assert m["rcm_angle_deg"]["mean"] < 0.04
    else:
        assert m["ucm_lateral_mm"]["max"] < 1e3 * sc.d_cri
