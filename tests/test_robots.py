"""Robot models (hexapod, Panda), their LOCAL Jacobians, IK within limits and base placement."""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from importlib import resources

import numpy as np
import pinocchio as pin
import pytest
from fd_registry import relative_error

import qpucm
from qpucm import robots
from qpucm.robots import ROBOTS, UnreachablePoseError, base_for, inverse_kinematics, load, place_for

MM = 1e-3
DEG = np.pi / 180


def random_q(robot: robots.Robot, rng: np.random.Generator, margin: float = 0.02) -> np.ndarray:
    """A random configuration strictly within the limits (a margin of the range on each side)."""
    span = robot.q_max - robot.q_min
    return rng.uniform(robot.q_min + margin * span, robot.q_max - margin * span)


def pose_error(a: pin.SE3, b: pin.SE3) -> float:
    return float(np.linalg.norm(pin.log6(a.actInv(b)).vector))


# --- hexapod -------------------------------------------------------------------------------


def test_hexapod_dimensions_and_limits() -> None:
    r = load("hexapod")
    assert (r.nq, r.nv) == (6, 6)
    half = np.array([25 * MM, 50 * MM, 6.35 * MM, 5 * DEG, 5 * DEG, 5 * DEG])
    np.testing.assert_allclose(r.q_max, half, rtol=0, atol=1e-15)
    np.testing.assert_allclose(r.q_min, -half, rtol=0, atol=1e-15)
    np.testing.assert_allclose(r.v_max, [0.01, 0.01, 0.01, 0.1, 0.1, 0.1])
    np.testing.assert_array_equal(r.q_nominal, np.zeros(6))
    assert r.model.frames[r.frame_id].name == "tool_mount"
    assert [r.model.joints[j].shortname() for j in range(1, 7)] == [
        "JointModelPX", "JointModelPY", "JointModelPZ", "JointModelRX", "JointModelRY", "JointModelRZ"
    ]  # fmt: skip


def test_hexapod_tool_mount_at_platform_centre() -> None:
    r = load("hexapod")
    assert r.pose(np.zeros(6)) == pin.SE3.Identity()
    for q in (np.zeros(6), random_q(r, np.random.default_rng(0))):
        data = r.data()
        oMe = r.pose(q, data)
        pin.updateFramePlacements(r.model, data)
        platform = data.oMf[r.model.getFrameId("platform")]
        np.testing.assert_array_equal(oMe.homogeneous, platform.homogeneous)
        np.testing.assert_array_equal(oMe.translation, data.oMi[r.model.getJointId("rz")].translation)


@pytest.mark.parametrize("axis", range(3))
def test_hexapod_prismatic_joints_translate_along_their_axis(axis: int) -> None:
    r = load("hexapod")
    q = np.zeros(6)
    q[axis] = 0.9 * r.q_max[axis]
    oMe = r.pose(q)
    np.testing.assert_allclose(oMe.translation, q[axis] * np.eye(3)[axis], atol=1e-15)
    np.testing.assert_allclose(oMe.rotation, np.eye(3), atol=1e-15)


def test_hexapod_urdf_ships_as_package_data() -> None:
    urdf = resources.files("qpucm.robots").joinpath("hexapod.urdf")
    assert urdf.is_file()
    text = urdf.read_text(encoding="utf-8")
    assert "our choice" in text.lower()
    model = pin.buildModelFromXML(text)
    assert model.nq == 6 and model.existFrame("tool_mount")


# --- panda ---------------------------------------------------------------------------------


def _panda_urdf_limits() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(lower, upper, velocity) of panda_joint1..7, read from the URDF itself."""
    import example_robot_data as erd
    from example_robot_data.panda import PandaLoader as L

    urdf = os.path.join(erd.getModelPath(L.path), L.path, L.urdf_subpath, L.urdf_filename)
    limits: dict[str, dict[str, str]] = {}
    for joint in ET.parse(urdf).getroot().iter("joint"):
        limit = joint.find("limit")
        if limit is not None:
            limits[str(joint.get("name"))] = dict(limit.attrib)
    arm = [limits[f"panda_joint{i}"] for i in range(1, 8)]
    lower, upper, velocity = (np.array([float(j[key]) for j in arm]) for key in ("lower", "upper", "velocity"))
    return lower, upper, velocity


def test_panda_fingers_locked_and_limits_from_urdf() -> None:
    r = load("panda")
    assert (r.nq, r.nv) == (7, 7)
    assert not any("finger" in n for n in r.model.names)
    lower, upper, velocity = _panda_urdf_limits()
    np.testing.assert_array_equal(r.q_min, lower)
    np.testing.assert_array_equal(r.q_max, upper)
    np.testing.assert_array_equal(r.v_max, velocity)
    np.testing.assert_allclose(r.q_nominal, [0, -np.pi / 4, 0, -3 * np.pi / 4, 0, np.pi / 2, np.pi / 4])
    assert r.within_limits(r.q_nominal)


def test_panda_tool_mount_y_along_flange_z() -> None:
    r = load("panda")
    rng = np.random.default_rng(3)
    data = r.data()
    for _ in range(5):
        oMe = r.pose(random_q(r, rng), data)
        pin.updateFramePlacements(r.model, data)
        flange = data.oMf[r.model.getFrameId("panda_link8")]
        np.testing.assert_allclose(oMe.translation, flange.translation, atol=1e-15)
        np.testing.assert_allclose(oMe.rotation[:, 1], flange.rotation[:, 2], atol=1e-15)


def test_tool_tip_frame() -> None:
    tool = qpucm.CurvedTool(radius=25 * MM, arc_length=40 * MM)
    for name in ROBOTS:
        r = load(name, tool=tool)
        assert r.tool is tool and r.tip_frame_id is not None
        q = r.q_nominal
        data = r.data()
        oMe = r.pose(q, data)
        pin.updateFramePlacement(r.model, data, r.tip_frame_id)
        np.testing.assert_allclose(data.oMf[r.tip_frame_id].translation, oMe.act(tool.tip), atol=1e-15)
        assert load(name).tip_frame_id is None


# --- Jacobian, placement, limits -----------------------------------------------------------


@pytest.mark.parametrize("name", ROBOTS)
def test_local_jacobian_matches_finite_differences(name: str) -> None:
    r = load(name, base=pin.SE3(pin.exp3(np.array([0.3, -0.2, 0.5])), np.array([0.1, -0.2, 0.3])))
    rng = np.random.default_rng(11)
    h = 1e-6
    for _ in range(10):
        q = random_q(r, rng)
        oMe = r.pose(q)
        cols = []
        for i in range(r.nv):
            dq = np.zeros(r.nv)
            dq[i] = h
            plus = pin.log6(oMe.actInv(r.pose(pin.integrate(r.model, q, dq)))).vector
            minus = pin.log6(oMe.actInv(r.pose(pin.integrate(r.model, q, -dq)))).vector
            cols.append((plus - minus) / (2 * h))
        J = r.jacobian(q)
        assert J.shape == (6, r.nv)
        assert relative_error(J, np.array(cols).T) <= 1e-6


@pytest.mark.parametrize("name", ROBOTS)
def test_placed_moves_the_pose_and_keeps_the_original(name: str) -> None:
    r = load(name)
    rng = np.random.default_rng(5)
    q = random_q(r, rng)
    before = r.pose(q)
    base = pin.SE3(pin.exp3(rng.normal(size=3)), rng.normal(size=3))
    p = r.placed(base)
    assert pose_error(p.pose(q), base * before) < 1e-12
    np.testing.assert_array_equal(r.pose(q).homogeneous, before.homogeneous)  # the original is untouched
    np.testing.assert_array_equal(load(name).pose(q).homogeneous, before.homogeneous)
    assert r.base == pin.SE3.Identity() and p.base == base
    assert pose_error(p.placed(base).pose(q), base * before) < 1e-12  # placed() is absolute
    assert pose_error(load(name, base=base).pose(q), base * before) < 1e-12


def test_within_limits_and_violation() -> None:
    r = load("hexapod")
    q = np.zeros(6)
    assert r.within_limits(q) and r.limit_violation(q) == 0.0
    q[2] = r.q_max[2] + 1e-4
    q[4] = r.q_min[4] - 3e-4
    assert not r.within_limits(q)
    assert r.limit_violation(q) == pytest.approx(3e-4)
    assert r.within_limits(q, tol=3.1e-4)
    with pytest.raises(ValueError, match="q"):
        r.pose(np.zeros(5))


# --- inverse kinematics --------------------------------------------------------------------


@pytest.mark.parametrize("name", ROBOTS)
def test_ik_reaches_random_reachable_targets(name: str) -> None:
    r = load(name, base=pin.SE3(pin.exp3(np.array([0.0, 0.0, 0.7])), np.array([0.2, 0.1, -0.3])))
    rng = np.random.default_rng(2)
    for _ in range(30):
        target = r.pose(rng.uniform(r.q_min, r.q_max))
        q = inverse_kinematics(r, target)
        assert r.within_limits(q)
        assert pose_error(r.pose(q), target) < 1e-9


@pytest.mark.parametrize("name", ROBOTS)
def test_ik_unreachable_raises_with_residual(name: str) -> None:
    r = load(name)
    target = pin.SE3(np.eye(3), np.array([3.0, 0.0, 0.0])) * r.pose(r.q_nominal)  # beyond every arm's reach
    with pytest.raises(UnreachablePoseError, match="residual") as info:
        inverse_kinematics(r, target)
    err = info.value
    assert isinstance(err, qpucm.QpucmError)
    assert err.position > 0.1 and err.angle >= 0.0
    assert r.within_limits(err.q)
    assert f"{err.position:.3e} m" in str(err)


# --- per-scenario placement ----------------------------------------------------------------


@pytest.mark.parametrize("name", ROBOTS)
@pytest.mark.parametrize("scenario", qpucm.scenarios.names())
def test_place_for_every_scenario(name: str, scenario: str) -> None:
    sc = qpucm.scenarios.load(scenario)
    base = base_for(name, sc.start)
    assert pose_error(load(name, base=base).pose(load(name).q_nominal), sc.start) < 1e-12
    robot, q = place_for(name, sc)
    assert robot.within_limits(q)
    assert pose_error(robot.pose(q), sc.start) < 1e-9
    assert np.abs(q - robot.q_nominal).max() < 1e-10
    assert robot.tool is sc.tool


def test_place_for_with_another_base_goes_through_ik() -> None:
    sc = qpucm.scenarios.load("paper-rcm-helix")
    t = np.array([0.01, -0.02, 0.003])
    nominal = base_for("hexapod", sc.start)
    base = nominal * pin.SE3(np.eye(3), t)  # the base shifted by t along its own axes
    robot, q = place_for("hexapod", sc, base=base)
    np.testing.assert_allclose(q[:3], -t, atol=1e-9)  # the platform makes up the shift
    np.testing.assert_allclose(q[3:], 0.0, atol=1e-9)
    assert pose_error(robot.pose(q), sc.start) < 1e-9
    with pytest.raises(UnreachablePoseError):
        place_for("hexapod", sc, base=pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.5])) * base)


# --- errors --------------------------------------------------------------------------------


def test_unknown_robot_name() -> None:
    with pytest.raises(ValueError, match="hexapod") as info:
        load("kuka")
    assert "panda" in str(info.value) and "kuka" in str(info.value)
    assert isinstance(info.value, qpucm.UnknownNameError)
    with pytest.raises(ValueError, match="tool"):
        load("hexapod", tool="straight")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="base"):
        load("hexapod", base=np.ones((4, 4)))
