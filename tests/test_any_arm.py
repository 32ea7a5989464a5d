"""Any arm: the example-robot-data arms by name, from_urdf, their tool mounts, errors, the CLI and
[robot] options, and every built-in scenario on the UR5 and the Kinova with hqp."""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from fd_registry import relative_error

import qpucm
from qpucm.cli import main
from qpucm.robots import ROBOTS, UnreachablePoseError, UrdfArm, from_urdf, load, mount_pose, place_for
from qpucm.robots.catalog import ARMS, robots_dir
from qpucm.robots.urdf import NUDGE_MARGIN, NUDGE_STEP, NUDGE_STEPS, manipulability, nominal_configuration
from qpucm.scenario_file import ScenarioFileError, loads_with_run

ARM_NAMES = tuple(ARMS)
TURN_X = pin.SE3(pin.exp3(np.array([np.pi / 2, 0.0, 0.0])), np.zeros(3))  # R_e's +y = the frame's +z

#: A small 6-joint arm: a continuous base joint (no <limit>), five revolute joints, a prismatic
#: finger to lock, and a fixed flange 50 mm past the last joint along its axis (x).
SIX_JOINTS = """<?xml version="1.0"?>
<robot name="six">
  <link name="base"/>
  <link name="l1"/><link name="l2"/><link name="l3"/><link name="l4"/><link name="l5"/><link name="l6"/>
  <link name="flange"/><link name="finger"/>
  <joint name="j1" type="continuous"><parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 0 1"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="0 0 0.2"/><axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="10" velocity="1.5"/></joint>
  <joint name="j3" type="revolute"><parent link="l2"/><child link="l3"/>
    <origin xyz="0.3 0 0"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="0.5" effort="10" velocity="1.5"/></joint>
  <joint name="j4" type="revolute"><parent link="l3"/><child link="l4"/>
    <origin xyz="0.25 0 0"/><axis xyz="1 0 0"/><limit lower="-3" upper="3" effort="5" velocity="2"/></joint>
  <joint name="j5" type="revolute"><parent link="l4"/><child link="l5"/>
    <origin xyz="0.05 0 0"/><axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="5" velocity="2"/></joint>
  <joint name="j6" type="revolute"><parent link="l5"/><child link="l6"/>
    <origin xyz="0.05 0 0"/><axis xyz="1 0 0"/><limit lower="-3" upper="3" effort="5" velocity="2"/></joint>
  <joint name="flange_joint" type="fixed"><parent link="l6"/><child link="flange"/>
    <origin xyz="0.05 0 0" rpy="0 1.5707963267948966 0"/></joint>
  <joint name="finger_joint" type="prismatic"><parent link="flange"/><child link="finger"/>
    <axis xyz="1 0 0"/><limit lower="0" upper="0.02" effort="1" velocity="0.1"/></joint>
</robot>
"""
SRDF = """<?xml version="1.0"?>
<robot name="six">
  <group_state name="ready" group="arm">
    <joint name="j1" value="0.3"/><joint name="j2" value="0.4"/><joint name="j3" value="-1.2"/>
    <joint name="j4" value="0.1"/><joint name="j5" value="0.8"/><joint name="j6" value="0.2"/>
    <joint name="finger_joint" value="0.01"/>
  </group_state>
</robot>
"""


@pytest.fixture
def six(tmp_path: Path) -> Path:
    path = tmp_path / "six.urdf"
    path.write_text(SIX_JOINTS, encoding="utf-8")
    return path


def random_q(robot: qpucm.robots.Robot, rng: np.random.Generator) -> np.ndarray:
    span = robot.q_max - robot.q_min
    return rng.uniform(robot.q_min + 0.02 * span, robot.q_max - 0.02 * span)


def fd_jacobian(robot: qpucm.robots.Robot, q: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """Central differences of log6(oMe(q)^-1 oMe(q + dq)): the LOCAL Jacobian of R_e."""
    oMe = robot.pose(q)
    cols = []
    for i in range(robot.nv):
        dq = np.zeros(robot.nv)
        dq[i] = h
        plus = pin.log6(oMe.actInv(robot.pose(pin.integrate(robot.model, q, dq)))).vector
        minus = pin.log6(oMe.actInv(robot.pose(pin.integrate(robot.model, q, -dq)))).vector
        cols.append((plus - minus) / (2 * h))
    return np.array(cols).T


def pose_error(a: pin.SE3, b: pin.SE3) -> float:
    return float(np.linalg.norm(pin.log6(a.actInv(b)).vector))


# --- the example-robot-data arms -------------------------------------------------------------


def test_every_catalog_arm_is_a_robot_name() -> None:
    assert set(ROBOTS) == {"hexapod", *ARMS}
    for name in ("ur3", "ur5", "ur10", "kinova", "xarm7", "z1", "bravo7", "so100", "panda"):
        assert name in ROBOTS


@pytest.mark.parametrize("name", ARM_NAMES)
def test_arm_loads_with_one_coordinate_per_joint(name: str) -> None:
    r = load(name)
    assert r.nq == r.nv and r.nv >= 5
    assert r.model.frames[r.frame_id].name == "tool_mount"
    assert np.all(r.q_min < r.q_max) and np.all(np.isfinite(r.q_min)) and np.all(np.isfinite(r.q_max))
    assert r.within_limits(r.q_nominal)
    assert manipulability(r.model, r.data(), r.frame_id, r.q_nominal) > 1e-3  # away from singularities
    assert not any(j in r.model.names for j in ARMS[name].locked)


def test_ur3_is_the_ur3() -> None:
    """example-robot-data's loader table maps "ur3" to the UR5's loader; ours reads the UR3's URDF."""
    reach = {n: np.linalg.norm(load(n).pose(np.zeros(6)).translation) for n in ("ur3", "ur5", "ur10")}
    assert reach["ur3"] < reach["ur5"] < reach["ur10"]


@pytest.mark.parametrize("name", ARM_NAMES)
def test_tool_axis_along_the_last_joint_away_from_the_wrist(name: str) -> None:
    """R_e sits on the flange, its +y parallel to the last joint's axis, pointing outward."""
    arm, r = ARMS[name], load(name)
    rng = np.random.default_rng(4)
    data = r.data()
    last = r.model.njoints - 1
    flange_id = next(i for i, f in enumerate(r.model.frames) if f.name == arm.flange and f.type == pin.FrameType.BODY)
    for q in (r.q_nominal, random_q(r, rng)):
        oMe = r.pose(q, data)
        pin.updateFramePlacements(r.model, data)
        flange = data.oMf[flange_id]
        np.testing.assert_allclose(oMe.translation, flange.translation, atol=1e-12)
        pin.computeJointJacobians(r.model, data, q)
        axis_world = data.J[3:, r.model.joints[last].idx_v]  # the last (revolute) joint's axis, in the world
        y = oMe.rotation[:, 1]
        assert abs(abs(y @ axis_world) - 1.0) < 1e-9
        outward = oMe.translation - data.oMi[r.model.parents[last]].translation
        assert y @ outward > 0


@pytest.mark.parametrize("name", [n for n in ROBOTS if n not in ("hexapod", "panda")])
def test_new_arm_local_jacobian_matches_finite_differences(name: str) -> None:
    r = load(name, base=pin.SE3(pin.exp3(np.array([0.3, -0.2, 0.5])), np.array([0.1, -0.2, 0.3])))
    rng = np.random.default_rng(7)
    for q in (r.q_nominal, *(random_q(r, rng) for _ in range(8))):
        J = r.jacobian(q)
        assert J.shape == (6, r.nv)
        assert relative_error(J, fd_jacobian(r, q)) <= 1e-6


def test_nominal_from_the_srdf_reference_nudged() -> None:
    """kinova, xarm7, z1, bravo7 start from their SRDF's reference, within the nudge's reach of it."""
    for name in ("kinova", "xarm7", "z1", "bravo7"):
        arm, r = ARMS[name], load(name)
        assert arm.srdf is not None and arm.reference is not None
        full = pin.buildModelFromUrdf(os.path.join(robots_dir(), arm.urdf))
        pin.loadReferenceConfigurations(full, os.path.join(robots_dir(), arm.srdf), False)
        ref_q = full.referenceConfigurations[arm.reference]
        ref = []
        for j in range(1, full.njoints):
            if full.names[j] in r.model.names:
                i, nq = full.joints[j].idx_q, full.joints[j].nq
                ref.append(ref_q[i] if nq == 1 else np.arctan2(ref_q[i + 1], ref_q[i]))  # continuous: cos, sin
        margin = NUDGE_MARGIN * (r.q_max - r.q_min)
        start = np.clip(ref, r.q_min + margin, r.q_max - margin)
        assert np.abs(r.q_nominal - start).max() <= NUDGE_STEPS * NUDGE_STEP + 1e-12, name
        data = r.data()
        assert manipulability(r.model, data, r.frame_id, r.q_nominal) >= manipulability(
            r.model, data, r.frame_id, start
        )


# --- from_urdf -----------------------------------------------------------------------------


def test_from_urdf_six_joints(six: Path) -> None:
    r = from_urdf(six, "flange", TURN_X, locked_joints=("finger_joint",))
    assert (r.nq, r.nv) == (6, 6) and r.name == "six"
    assert list(r.model.names)[1:] == ["j1", "j2", "j3", "j4", "j5", "j6"]
    np.testing.assert_allclose([r.q_min[0], r.q_max[0]], [-2 * np.pi, 2 * np.pi])  # continuous: two turns
    assert r.v_max[0] == np.inf  # no <limit>: no velocity limit
    np.testing.assert_array_equal(r.q_min[1:], [-2, -2.5, -3, -2, -3])
    np.testing.assert_array_equal(r.v_max[1:], [1.5, 1.5, 2, 2, 2])
    # at q = 0 the arm is stretched along x: flange at (0.3 + 0.25 + 0.05 + 0.05 + 0.05, 0, 0.3)
    oMe = r.pose(np.zeros(6))
    np.testing.assert_allclose(oMe.translation, [0.7, 0.0, 0.3], atol=1e-12)
    np.testing.assert_allclose(oMe.rotation[:, 1], [1.0, 0.0, 0.0], atol=1e-12)  # tool +y along the last link
    rng = np.random.default_rng(1)
    for _ in range(10):
        q = random_q(r, rng)
        assert relative_error(r.jacobian(q), fd_jacobian(r, q)) <= 1e-6


def test_from_urdf_mount_is_composed_with_the_frame(six: Path) -> None:
    mount = mount_pose([10.0, -5.0, 20.0], [30.0, -20.0, 45.0])
    np.testing.assert_allclose(mount.translation, [0.01, -0.005, 0.02])
    plain, mounted = from_urdf(six, "flange"), from_urdf(six, "flange", mount)
    q = random_q(plain, np.random.default_rng(2))
    assert pose_error(mounted.pose(q), plain.pose(q) * mount) < 1e-12
    assert pose_error(from_urdf(six, "flange_joint").pose(q), plain.pose(q)) < 1e-12  # a joint frame too


def test_from_urdf_nominal(six: Path, tmp_path: Path) -> None:
    srdf = tmp_path / "six.srdf"
    srdf.write_text(SRDF, encoding="utf-8")
    middle = from_urdf(six, "flange", locked_joints=("finger_joint",))
    mid = (middle.q_min + middle.q_max) / 2
    data = middle.data()
    assert manipulability(middle.model, data, middle.frame_id, middle.q_nominal) > manipulability(
        middle.model, data, middle.frame_id, mid
    )
    assert np.abs(middle.q_nominal - mid).max() <= NUDGE_STEPS * NUDGE_STEP + 1e-12
    ref = np.array([0.3, 0.4, -1.2, 0.1, 0.8, 0.2])
    r = from_urdf(six, "flange", locked_joints=("finger_joint",), srdf=srdf)
    assert np.abs(r.q_nominal - ref).max() <= NUDGE_STEPS * NUDGE_STEP + 1e-12
    np.testing.assert_allclose(r.q_nominal, nominal_configuration(r.model, r.frame_id, ref))
    assert r.within_limits(r.q_nominal)
    # the finger is locked at its reference value, 10 mm along the flange's x
    unlocked = from_urdf(six, "finger")
    locked = from_urdf(six, "finger", locked_joints=("finger_joint",), srdf=srdf)
    q = random_q(locked, np.random.default_rng(3))
    expected = unlocked.pose(np.r_[q, 0.01])
    assert pose_error(locked.pose(q), expected) < 1e-12
    given = from_urdf(six, "flange", locked_joints=("finger_joint",), q_nominal=ref)
    np.testing.assert_array_equal(given.q_nominal, ref)


def test_from_urdf_panda_by_path_matches_load() -> None:
    arm = ARMS["panda"]
    path = os.path.join(robots_dir(), arm.urdf)
    r = from_urdf(path, "panda_link8", TURN_X, locked_joints=("panda_finger_joint1", "panda_finger_joint2"))
    p = load("panda")
    assert (r.nq, r.nv) == (p.nq, p.nv) == (7, 7)
    np.testing.assert_array_equal(r.q_min, p.q_min)
    np.testing.assert_array_equal(r.q_max, p.q_max)
    np.testing.assert_array_equal(r.v_max, p.v_max)
    rng = np.random.default_rng(9)
    for q in (p.q_nominal, *(random_q(p, rng) for _ in range(10))):
        assert pose_error(r.pose(q), p.pose(q)) < 1e-12
        np.testing.assert_allclose(r.jacobian(q), p.jacobian(q), atol=1e-12)


def test_a_urdf_arm_finds_its_package_meshes_in_its_package_dirs(tmp_path: Path) -> None:
    from qpucm.robots.body_clearance import MeshNotFoundError, RobotClearance

    urdf = tmp_path / "panda.urdf"  # the Panda's URDF away from its meshes (package://example-robot-data/...)
    urdf.write_text(Path(robots_dir(), ARMS["panda"].urdf).read_text(encoding="utf-8"), encoding="utf-8")
    share = os.path.normpath(os.path.join(robots_dir(), "..", ".."))
    fingers = ("panda_finger_joint1", "panda_finger_joint2")
    table = [qpucm.obstacles.Box((0.5, 0.5, 0.02), (0.0, 0.0, -0.3), name="table")]
    with pytest.raises(MeshNotFoundError, match="^robot: expected a URDF whose collision meshes can be read"):
        RobotClearance(UrdfArm(str(urdf), "panda_link8", locked_joints=fingers).load(), table, pin.SE3.Identity())
    arm = UrdfArm(str(urdf), "panda_link8", locked_joints=fingers, package_dirs=(share,))
    assert len(RobotClearance(arm.load(), table, pin.SE3.Identity())) > 0
    assert arm.table()["package_dirs"] == [share]


def test_from_urdf_robot_runs_a_scenario(six: Path) -> None:
    sc = qpucm.scenarios.load("bench-rcm-spiral")
    robot, q = place_for(UrdfArm(str(six), "flange", mount_rpy_deg=(90.0, 0.0, 0.0)), sc)
    assert robot.tool is sc.tool and robot.tip_frame_id is not None
    assert pose_error(robot.pose(q), sc.start) < 1e-9
    r = qpucm.simulate(sc, backend="hqp", robot=robot)
    assert r.completed and r.metrics["joint_limit_violation"] <= 1e-9


# --- errors --------------------------------------------------------------------------------


def test_unknown_name_lists_the_known_ones() -> None:
    with pytest.raises(qpucm.UnknownNameError) as info:
        load("kuka_iiwa")
    message = str(info.value)
    assert message.startswith("name:") and "kuka_iiwa" in message
    for name in ROBOTS:
        assert repr(name) in message


def test_missing_frame(six: Path) -> None:
    with pytest.raises(qpucm.UnknownNameError, match=r"^mount_frame: .*'flange'.*got 'tool0'") as info:
        from_urdf(six, "tool0")
    assert "l6" in info.value.valid
    with pytest.raises(qpucm.UnknownNameError, match=r"^locked_joints: .*'j1'.*got 'gripper'"):
        from_urdf(six, "flange", locked_joints=("gripper",))


def test_unparsable_urdf(six: Path, tmp_path: Path) -> None:
    cases = {
        "missing.urdf": None,
        "broken.urdf": "<robot name='x'><link name='a'></robot>",
        "not_urdf.urdf": "<sdf version='1.6'/>",
        "no_links.urdf": "<robot name='x'><joint name='j' type='revolute'/></robot>",
        "floating.urdf": SIX_JOINTS.replace('name="j1" type="continuous"', 'name="j1" type="floating"'),
    }
    for file, text in cases.items():
        path = tmp_path / file
        if text is not None:
            path.write_text(text, encoding="utf-8")
        with pytest.raises(qpucm.InvalidArgumentError, match=r"^path: expected ") as info:
            from_urdf(path, "a")
        assert info.value.argument == "path" and file in str(info.value)
    with pytest.raises(qpucm.InvalidArgumentError, match="^srdf:"):
        from_urdf(six, "flange", srdf=tmp_path / "none.srdf")


def test_unreachable_start_names_the_argument() -> None:
    sc = qpucm.scenarios.load("paper-rcm-helix")
    far = pin.SE3(np.eye(3), np.array([0.0, 0.0, 5.0]))  # the base 5 m above the start
    with pytest.raises(UnreachablePoseError, match=r"^scenario\.start: pose out of reach of the ur5") as info:
        place_for("ur5", sc, base=far)
    assert info.value.argument == "scenario.start" and info.value.position > 3.0


# --- CLI and scenario files ----------------------------------------------------------------


def test_cli_robot_by_name_and_by_urdf(six: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    args = ["run", "bench-rcm-spiral", "--single", "--backend", "hqp"]
    assert main([*args, "--robot", "ur5", "--out", str(tmp_path / "a")]) == 0
    assert "ur5]" in capsys.readouterr().out
    urdf = [*args, "--robot", str(six), "--mount-frame", "flange", "--mount-rpy-deg", "90", "0", "0"]
    assert main([*urdf, "--lock-joint", "finger_joint", "--out", str(tmp_path / "b")]) == 0
    assert "six]" in capsys.readouterr().out
    assert main([*args, "--robot", str(six), "--out", str(tmp_path / "c")]) == 2
    assert "--mount-frame: expected" in capsys.readouterr().err
    assert main([*args, "--robot", "ur5", "--mount-frame", "tool0", "--out", str(tmp_path / "d")]) == 2
    assert "--mount-frame: expected only with --robot FILE.urdf" in capsys.readouterr().err
    assert main([*args, "--robot", "ur5", "--package-dir", str(tmp_path), "--out", str(tmp_path / "f")]) == 2
    assert "--package-dir: expected only with --robot FILE.urdf" in capsys.readouterr().err
    assert main([*urdf, "--package-dir", str(tmp_path / "gone"), "--out", str(tmp_path / "g")]) == 2
    assert "package_dirs: expected existing directories" in capsys.readouterr().err
    assert main([*args, "--robot", str(six), "--mount-frame", "nope", "--out", str(tmp_path / "e")]) == 2
    assert "mount_frame: expected one of" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main([*args, "--robot", "kuka"])
    assert "ur5" in capsys.readouterr().err


BASE = 'base = "bench-rcm-spiral"\n'


def test_robot_table(six: Path) -> None:
    folder = six.parent
    _, run = loads_with_run(BASE + '[robot]\nname = "kinova"\n', str(folder / "a.toml"))
    assert run.robot == "kinova"
    text = BASE + '[robot]\nurdf = "six.urdf"\nmount_frame = "flange"\nmount_rpy_deg = [90, 0, 0]\n'
    sc, run = loads_with_run(text + 'locked_joints = ["finger_joint"]\n', str(folder / "b.toml"))
    assert run.robot == UrdfArm(str(six), "flange", (0.0, 0.0, 0.0), (90.0, 0.0, 0.0), ("finger_joint",))
    _, run = loads_with_run(text + 'package_dirs = ["."]\n', str(folder / "b.toml"))  # relative: to the file
    assert isinstance(run.robot, UrdfArm) and run.robot.package_dirs == (str(folder / "."),)
    assert sc.paper is not None  # [robot] changes the scenario no more than [run] does
    bad = {
        '[robot]\nname = "kuka"\n': "robot.name",
        '[robot]\nname = "ur5"\nmount_frame = "x"\n': "robot.mount_frame",
        '[robot]\nurdf = "six.urdf"\nmount_frame = "nope"\n': "robot.mount_frame",
        '[robot]\nurdf = "missing.urdf"\nmount_frame = "flange"\n': "robot.urdf",
        '[robot]\nurdf = "six.urdf"\n': "robot.mount_frame",
        '[robot]\nurdf = "six.urdf"\nmount_frame = "flange"\nlocked_joints = ["x"]\n': "robot.locked_joints",
        '[robot]\nurdf = "six.urdf"\nmount_frame = "flange"\nmount_offset_mm = [1, 2]\n': "robot.mount_offset_mm",
        '[robot]\nurdf = "six.urdf"\nmount_frame = "flange"\nlocked_joints = "x"\n': "robot.locked_joints",
        '[robot]\nurdf = "six.urdf"\nmount_frame = "flange"\npackage_dirs = ["gone"]\n': "robot.package_dirs",
        '[robot]\nurdf = "six.urdf"\nmount_frame = "flange"\npackage_dirs = "."\n': "robot.package_dirs",
        "[robot]\nmass = 3\n": "robot.mass",
        '[run]\nrobot = "ur5"\n[robot]\nname = "ur5"\n': "run.robot",
    }
    for table, field in bad.items():
        with pytest.raises(ScenarioFileError) as info:
            loads_with_run(BASE + table, str(folder / "c.toml"))
        assert info.value.field == field, (table, str(info.value))


# --- every built-in scenario on the UR5 and the Kinova -------------------------------------


@pytest.mark.parametrize("scenario", qpucm.scenarios.names())
@pytest.mark.parametrize("name", ["ur5", "kinova"])
def test_every_scenario_on_ur5_and_kinova_with_hqp(name: str, scenario: str) -> None:
    sc = qpucm.scenarios.load(scenario)
    t = time.perf_counter()
    r = qpucm.simulate(sc, backend="hqp", robot=name)
    seconds = time.perf_counter() - t
    m = r.metrics
    print(f"{name} {scenario}: completed {r.completed} ({m['outcome']}) in {seconds:.1f} s, {len(r.trajectory)} steps")
    assert m["joint_limit_violation"] <= 1e-9
    assert r.completed, (m["outcome"], m["stop_reason"])
