"""The robot's body against the obstacles (qpucm.robots.RobotClearance): its geometry, its rows (finite
differences over the joint velocities), the clearance task's rows on a robot, and closed-loop runs."""

from __future__ import annotations

import math
import os

import coal
import numpy as np
import pinocchio as pin
import pytest
from fd_registry import TOLERANCE, joint_differences, relative_error

import qpucm
from qpucm import CLEARANCE_STACK, Controller, Kinematics
from qpucm.errors import InvalidArgumentError, UnknownNameError
from qpucm.kinematics import chained
from qpucm.obstacles import Box, Sphere, ToolClearance, witness
from qpucm.paths import Line, concat
from qpucm.robots import RobotClearance, from_urdf, load, place_for, robot_body
from qpucm.robots import body_clearance as bc
from qpucm.robots.catalog import robots_dir
from qpucm.scenario import aligned_start
from qpucm.tasks import ClearanceTask, registry

MM = 1e-3
PANDA_URDF = "panda_description/urdf/panda.urdf"
#: An incision frame that is not the world's, so that R_r -> world is exercised.
INCISION = pin.SE3(pin.rpy.rpyToMatrix(-1.4, 0.2, 0.3), np.array([0.35, 0.1, 0.25]))
#: A base placement that is not the identity.
BASE = pin.SE3(pin.rpy.rpyToMatrix(0.0, 0.0, 0.4), np.array([-0.2, 0.1, -0.3]))
KEPT = tuple(f"panda_link{i}" for i in range(1, 8))


@pytest.fixture(scope="module")
def panda() -> qpucm.robots.Robot:
    return load("panda", tool=qpucm.StraightTool(0.1), base=BASE)


def world_obstacles(kind: str) -> list[qpucm.obstacles.Obstacle]:
    """An obstacle beside the Panda's workspace, given in R_r = INCISION (its centre in the world)."""
    rMo = INCISION.inverse()
    centre = BASE.act(np.array([0.45, -0.35, 0.3]))
    if kind == "box":
        return [Box([0.25, 0.15, 0.3], rMo.act(centre), rpy=[0.3, -0.2, 0.7], name="box")]
    return [Sphere(0.12, rMo.act(centre), name="sphere")]


def test_panda_keeps_its_arm_links_and_leaves_out_the_base_and_the_gripper(panda):
    body = RobotClearance(panda, world_obstacles("box"), INCISION)
    assert body.links == KEPT
    assert len(body) == 7
    assert body.excluded["panda_link0"] == "fixed to the base"
    for link in ("panda_hand", "panda_leftfinger", "panda_rightfinger"):
        assert body.excluded[link].startswith("beyond the tool mount's link 'panda_link8'")
    gripper = {"panda_hand", "panda_leftfinger", "panda_rightfinger"}
    assert set(body.excluded) | set(body.links) == {"panda_link0", *KEPT, *gripper}


def test_geometry_placements_are_example_robot_data_ones_moved_by_the_base(panda):
    """The geometry is built against the placed model: every kept geometry sits where
    example-robot-data's own collision model puts it, moved by the base placement."""
    import example_robot_data as erd

    ref = erd.load("panda")
    ref_data, ref_geom = ref.model.createData(), pin.GeometryData(ref.collision_model)
    body = RobotClearance(panda, world_obstacles("box"), INCISION)
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = rng.uniform(panda.q_min, panda.q_max)
        pin.forwardKinematics(ref.model, ref_data, np.concatenate((q, [0.0, 0.0])))  # fingers locked at 0
        pin.updateGeometryPlacements(ref.model, ref_data, ref.collision_model, ref_geom)
        for name, M in zip(body.geometry_names, body.placements(q), strict=True):
            M_ref = BASE * ref_geom.oMg[ref.collision_model.getGeometryId(name)]
            assert np.allclose(M.homogeneous, M_ref.homogeneous, atol=1e-12), name


def test_mesh_hulls_hold_their_meshes(panda):
    """Conservative: every vertex of a link's collision mesh is inside (or on) the convex hull used."""
    full = bc._geometry_model(panda)
    point = coal.Sphere(0.0)
    for g in full.geometryObjects:
        if not isinstance(g.geometry, coal.BVHModelBase):
            continue
        hull = bc._hull(g)
        assert hull is not g.geometry and isinstance(hull, coal.Convex)
        for v in np.asarray(g.geometry.vertices())[::7]:
            d = witness(point, coal.Transform3s(np.eye(3), v), hull, coal.Transform3s()).distance
            assert d <= 1e-9, (g.name, d)


@pytest.mark.parametrize("kind", ["box", "sphere"])
def test_rows_are_the_rates_of_the_distances(panda, kind):
    """``row @ q_dot`` is the rate of the distance: central differences over the joint velocities at
    random configurations (pairs apart by more than 1 mm), relative error <= 1e-5 per row."""
    body = RobotClearance(panda, world_obstacles(kind), INCISION)
    rng = np.random.default_rng(11)
    checked, worst, states = 0, 0.0, 0
    while states < 20:
        q = rng.uniform(panda.q_min, panda.q_max)
        pairs = body.pairs(q)
        if min(p[0] for p in pairs) <= 1 * MM:
            continue
        states += 1
        keys = [(p[2], p[3]) for p in pairs]

        def distances(q_: np.ndarray, keys: list[tuple[int, str]] = keys) -> np.ndarray:
            out = body.pairs(q_)
            assert [(p[2], p[3]) for p in out] == keys
            return np.array([p[0] for p in out])

        fd = joint_differences(distances, panda.model, q)
        for (_, row, _, link), row_fd in zip(pairs, fd, strict=True):
            err = relative_error(row, row_fd)
            assert err <= TOLERANCE, (link, err)
            worst, checked = max(worst, err), checked + 1
    assert checked == 20 * len(body)
    assert worst > 0.0


@pytest.mark.parametrize("kind", ["box", "sphere"])
def test_reach_keeps_the_closer_pairs(panda, kind):
    """The bounding-sphere and box prefilter drops no pair closer than ``reach``."""
    body = RobotClearance(panda, world_obstacles(kind), INCISION)
    rng = np.random.default_rng(5)
    for _ in range(20):
        q = rng.uniform(panda.q_min, panda.q_max)
        every = body.pairs(q)
        d = sorted(p[0] for p in every)
        for reach in (d[len(d) // 2], d[0] + 1 * MM, d[1] + 1e-9):
            near = body.pairs(q, reach)
            assert [p[3] for p in near] == [p[3] for p in every if p[0] < reach]
            for p in near:
                match = next(e for e in every if e[3] == p[3])
                assert p[0] == match[0] and np.array_equal(p[1], match[1])


@pytest.mark.parametrize("kind", ["box", "sphere"])
def test_a_check_skipped_for_a_small_motion_misses_no_pair(panda, kind):
    """After a full check, a call whose joint motion cannot close the least gap found by more than the reach
    returns no pair without any kinematics; along small random walks the pairs are those of a fresh check."""
    walker = RobotClearance(panda, world_obstacles(kind), INCISION)
    rng = np.random.default_rng(9)
    skipped = 0
    for _ in range(10):
        q = rng.uniform(panda.q_min, panda.q_max)
        for _ in range(30):
            q = np.clip(q + rng.normal(size=panda.nv) * 0.01, panda.q_min, panda.q_max)
            last = walker._last_q
            got = walker.pairs(q, 20 * MM)
            skipped += walker._last_q is last
            fresh = RobotClearance(panda, world_obstacles(kind), INCISION).pairs(q, 20 * MM)
            assert [(p[0], p[3]) for p in got] == [(p[0], p[3]) for p in fresh]
    assert skipped > 0  # the walks start far from the obstacle: most checks are skipped


@pytest.mark.parametrize("kind", ["box", "sphere"])
def test_a_check_skipped_by_the_closest_geometry_s_pose_misses_no_pair(panda, kind, monkeypatch):
    """Walks that start near the obstacle, where the joints' motion may close the least gap but only its own
    geometry's could: the pose test skips the full check, and the pairs are those of a fresh check."""
    shifts: list[float] = []
    real = bc._shift
    monkeypatch.setattr(bc, "_shift", lambda *a: shifts.append(real(*a)) or shifts[-1])
    walker = RobotClearance(panda, world_obstacles(kind), INCISION)
    rng = np.random.default_rng(5)
    reach, checked, pose_skips = 30 * MM, 0, 0
    while checked < 300:
        q = rng.uniform(panda.q_min, panda.q_max)
        walker.pairs(q, reach)
        if walker._last_gap > 80 * MM:  # far: try another start
            continue
        for _ in range(30):
            q = np.clip(q + rng.normal(size=panda.nv) * 0.002, panda.q_min, panda.q_max)
            last, tested = walker._last_q, len(shifts)
            got = walker.pairs(q, reach)
            pose_skips += len(shifts) > tested and walker._last_q is last
            fresh = RobotClearance(panda, world_obstacles(kind), INCISION).pairs(q, reach)
            assert [(p[0], p[3]) for p in got] == [(p[0], p[3]) for p in fresh]
            checked += 1
    assert pose_skips > 0  # the pose test did skip full checks


def test_levers_bound_how_far_the_kept_geometries_move(panda):
    """The skip test's levers: no point of a kept geometry's bounding sphere moves farther than
    ``lever . |difference(q0, q1)|``, and a revolute joint's lever is its reach, not a floor of 1 m."""
    body = RobotClearance(panda, world_obstacles("box"), INCISION)
    objs = [g for g in body._geom.geometryObjects]
    rng = np.random.default_rng(4)
    units = rng.normal(size=(20, 3))
    units /= np.linalg.norm(units, axis=1)[:, None]
    data = panda.model.createData()

    def points(q):
        pin.forwardKinematics(panda.model, data, q)
        out = []
        for g in objs:
            M = data.oMi[g.parentJoint] * g.placement
            local = np.asarray(g.geometry.aabb_center) + g.geometry.aabb_radius * units
            out.append((M.rotation @ local.T).T + M.translation)
        return np.concatenate(out)

    tightest = 1.0
    for _ in range(50):
        q0 = rng.uniform(panda.q_min, panda.q_max)
        q1 = np.clip(q0 + rng.normal(size=panda.nv) * rng.choice([0.01, 0.3]), panda.q_min, panda.q_max)
        bound = body._lever.dot(np.abs(pin.difference(panda.model, q0, q1)))
        moved = float(np.max(np.linalg.norm(points(q1) - points(q0), axis=1)))
        assert moved <= bound * (1 + 1e-12)
        tightest = min(tightest, bound / max(moved, 1e-300))
    assert body._lever[-1] < 0.5  # the wrist's lever: its links' reach
    assert tightest < 3.0  # a bound, not a blanket


def test_clearance_task_rows_on_a_robot_are_the_tool_rows_chained_then_the_links(panda):
    """ClearanceTask.evaluate(Kinematics(oMe, q, J_e)): the tool's rows chained with J_e, then the
    robot's; together the rates of the record's distances (finite differences over the joint
    velocities)."""
    sc = qpucm.scenarios.load("paper-rcm-helix")
    robot, q0 = place_for("panda", sc)
    # one obstacle ahead of the tool's tip (its closest point on the tip's cap: smooth there; beside the
    # shaft a capsule chain's distance has kinks where the closest point crosses a capsule's end), one
    # beside the arm's shoulder (in the world, then R_r)
    rMw = sc.incision.inverse()
    beside_tool = Sphere(2 * MM, rMw.act(np.array([3 * MM, 0.0, -8 * MM])), name="vessel")
    beside_arm = Box([0.1, 0.1, 0.1], rMw.act(np.array([-0.05, -0.33, -0.1])), name="cart")
    obstacles = [beside_tool, beside_arm]
    body = RobotClearance(robot, obstacles, sc.incision, tool_body=sc.tool_body)
    task = ClearanceTask(sc.tool_body, obstacles, sc.incision, d_influence=10.0, d_safety=1 * MM, robot=body)
    tool = ToolClearance(sc.tool_body, obstacles, sc.incision)
    data = robot.data()

    def kinematics(q: np.ndarray) -> Kinematics:
        oMe, J_e = robot.kinematics(q, data)
        return Kinematics(oMe, q, np.array(J_e))

    rng = np.random.default_rng(2)
    for _ in range(10):
        q = q0 + rng.normal(scale=0.02, size=robot.nv)
        k = kinematics(q)
        rec = task.evaluate(k)
        tool_pairs, link_pairs = tool.pairs(k.oMe), body.pairs(q)
        n_tool = len(tool_pairs)
        assert n_tool == len(obstacles) * len(sc.tool_body.segments)
        assert len(link_pairs) == len(obstacles) * len(body)
        assert rec.space == "joint" and rec.bounds is not None
        G = rec.bounds.G
        assert G.shape == (n_tool + len(link_pairs), robot.nv)
        assert np.allclose(G[:n_tool], chained(np.array([p.row() for p in tool_pairs]), k.J_e), rtol=0, atol=1e-15)
        assert np.allclose(G[n_tool:], np.array([p[1] for p in link_pairs]), rtol=0, atol=1e-15)
        assert np.allclose(rec.error[n_tool:], [p[0] for p in link_pairs], rtol=0, atol=0)
        fd = joint_differences(lambda q_: task.evaluate(kinematics(q_)).error, robot.model, q)
        for i, (row, row_fd) in enumerate(zip(G, fd, strict=True)):
            assert relative_error(row, row_fd) <= TOLERANCE, (i, relative_error(row, row_fd))


def test_links_argument_chooses_the_links(panda):
    obstacles = world_obstacles("box")
    body = RobotClearance(panda, obstacles, INCISION, links=["panda_link3", "panda_hand"])
    assert body.links == ("panda_link3", "panda_hand")
    assert body.excluded["panda_link5"] == "not in links"
    q = panda.q_nominal
    assert {p[3] for p in body.pairs(q)} == {"panda_link3", "panda_hand"}
    with pytest.raises(UnknownNameError) as err:
        RobotClearance(panda, obstacles, INCISION, links=["panda_link8"])  # no collision geometry
    assert "panda_link3" in str(err.value)
    with pytest.raises(InvalidArgumentError, match="not fixed to the base"):
        RobotClearance(panda, obstacles, INCISION, links=["panda_link0"])
    with pytest.raises(InvalidArgumentError, match="sequence of link names"):
        RobotClearance(panda, obstacles, INCISION, links="panda_link3")


def test_a_link_on_the_tool_s_body_is_left_out():
    """With R_e on the hand, the hand moves with R_e and overlaps the tool's shaft: left out; the
    fingers hang below it: left out; the wrist (link 7) touches the tool only at O_e: kept."""
    root = robots_dir()
    arm = from_urdf(
        os.path.join(root, PANDA_URDF),
        "panda_hand",
        pin.SE3(pin.exp3(np.array([np.pi / 2, 0.0, 0.0])), np.zeros(3)),  # R_e's +y along the hand's +z
        ("panda_finger_joint1", "panda_finger_joint2"),
        package_dirs=[os.path.join(root, "..", "..")],
        tool=qpucm.StraightTool(0.1),
    )
    body = RobotClearance(arm, world_obstacles("box"), INCISION)
    assert body.links == KEPT
    assert body.excluded["panda_hand"].startswith("on the tool's body")
    assert body.excluded["panda_leftfinger"].startswith("beyond the tool mount's link 'panda_hand'")
    # without a tool body, the hand is kept
    bare = from_urdf(os.path.join(root, PANDA_URDF), "panda_hand", package_dirs=[os.path.join(root, "..", "..")])
    assert "panda_hand" in RobotClearance(bare, world_obstacles("box"), INCISION).links


def test_budgets_are_checked_before_building(panda, monkeypatch):
    monkeypatch.setattr(bc, "MAX_GEOMETRIES", 10)  # the Panda has 17 collision elements
    with pytest.raises(InvalidArgumentError, match="at most 10 collision geometries"):
        RobotClearance(panda, world_obstacles("box"), INCISION)
    monkeypatch.setattr(bc, "MAX_GEOMETRIES", 128)
    monkeypatch.setattr(bc, "MAX_VERTICES", 500)
    monkeypatch.setattr(bc, "_hull", lambda g: pytest.fail("a hull was built"))
    with pytest.raises(InvalidArgumentError, match="at most 500 vertices"):
        RobotClearance(panda, world_obstacles("box"), INCISION)


def test_meshes_that_cannot_be_found():
    """A URDF arm loaded without its package_dirs: RobotClearance raises, the run's clearance task
    goes without the robot's rows (with a warning)."""
    arm = from_urdf(os.path.join(robots_dir(), PANDA_URDF), "panda_link8")
    obstacles = world_obstacles("box")
    with pytest.raises(bc.MeshNotFoundError, match="could not be found"):
        RobotClearance(arm, obstacles, INCISION)
    sc = qpucm.scenarios.load("paper-rcm-helix").replace(obstacles=tuple(obstacles), stack=CLEARANCE_STACK)
    with pytest.warns(UserWarning, match="not kept clear"):
        assert robot_body(arm, sc) is None


def test_robot_body_is_none_without_robot_obstacles_or_geometry():
    sc = qpucm.scenarios.load("paper-rcm-helix")
    panda, _ = place_for("panda", sc)
    hexapod, _ = place_for("hexapod", sc)
    with_obstacles = sc.replace(obstacles=(Sphere(0.01, [0.05, 0.0, 0.0]),), stack=CLEARANCE_STACK)
    assert robot_body(None, with_obstacles) is None
    assert robot_body(panda, sc) is None
    assert robot_body(hexapod, with_obstacles) is None
    assert bc.collision_count(hexapod) == 0
    assert RobotClearance(hexapod, with_obstacles.obstacles, sc.incision).pairs(hexapod.q_nominal) == []
    assert isinstance(robot_body(panda, with_obstacles), RobotClearance)


# ---- closed loop -------------------------------------------------------------------------------


def _table(edge: float, incision: pin.SE3) -> Box:
    """A patient table (R_r) under the incision: its top 30 mm below ``O_r``, reaching toward the
    Panda (placed for the scenario, its base 0.49 m below the incision, at -x -y) up to ``edge`` [m]
    on the world's x and y, so that its corner faces the arm's shoulder (links 1 and 2)."""
    far, top, bottom = 0.4, -0.03, -0.3
    centre = np.array([(edge + far) / 2, (edge + far) / 2, (top + bottom) / 2])
    size = np.array([far - edge, far - edge, top - bottom])
    return Box(np.abs(incision.rotation.T) @ size, incision.inverse().act(centre), name="table")


def _table_scenario(start_gap: float) -> tuple[qpucm.Scenario, RobotClearance]:
    """A short RCM run on the Panda (a 6 mm insertion then 4 mm aside, which swings the arm about
    its shoulder), with the table placed ``start_gap`` [m] from the closest link at the start."""
    base = qpucm.scenarios.load("paper-rcm-helix")
    sc = base.replace(
        path=concat(Line([0.0, 0.0, 0.0], [0.0, 6 * MM, 0.0]), Line([0.0, 6 * MM, 0.0], [-4 * MM, 8 * MM, 4 * MM])),
        v_tis=4 * MM,
        gamma=2.0,
        start=aligned_start(base.tool, base.incision, 0.3 * MM),
        duration=6.0,
    )
    robot, q0 = place_for("panda", sc)

    def gap(edge: float) -> float:
        return min(p[0] for p in RobotClearance(robot, [_table(edge, sc.incision)], sc.incision).pairs(q0))

    lo, hi = -0.20, -0.15  # the gap grows with the edge: bisection
    assert gap(lo) < start_gap < gap(hi)
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if gap(mid) < start_gap else (lo, mid)
    table = _table(hi, sc.incision)
    sc = sc.replace(obstacles=(table,), stack=CLEARANCE_STACK)
    return sc, RobotClearance(robot, [table], sc.incision, tool_body=sc.tool_body)


def _link_distances(result: qpucm.Result, body: RobotClearance) -> tuple[np.ndarray, list[str]]:
    closest = [min(body.pairs(q), key=lambda p: p[0]) for q in result.trajectory.q]
    return np.array([p[0] for p in closest]), [p[3] for p in closest]


def test_the_panda_keeps_its_links_off_the_table(monkeypatch):
    """The table starts 1.5 mm from the arm's shoulder. Without the robot's rows (the tool's only)
    the arm swings into it; with them (the built-in clearance task) its closest link stays beyond
    d_safety all along, and the run still follows the path to its end."""
    sc, body = _table_scenario(1.5 * MM)
    with_rows = qpucm.simulate(sc, backend="hqp", robot="panda")
    assert isinstance(Controller(sc, backend="hqp", robot="panda").tasks["clearance"].robot, RobotClearance)

    def tool_only(sc_: qpucm.Scenario, robot: object, q: object) -> ClearanceTask:
        return ClearanceTask(
            sc_.tool_body, sc_.obstacles, sc_.incision, sc_.d_influence, sc_.d_safety, sc_.clearance_speed
        )

    monkeypatch.setitem(registry.BUILTIN_TASKS, "clearance", tool_only)
    without = qpucm.simulate(sc, backend="hqp", robot="panda")

    d_free, links_free = _link_distances(without, body)
    d_kept, links_kept = _link_distances(with_rows, body)
    assert without.completed and with_rows.completed
    # the design: at the start 1.5 mm from the shoulder; without the robot's rows a collision
    assert d_free[0] == pytest.approx(1.5 * MM, abs=1e-9)
    assert d_free.min() < 0.0, (d_free.min(), links_free[int(np.argmin(d_free))])
    assert {links_free[int(np.argmin(d_free))], links_kept[int(np.argmin(d_kept))]} <= {"panda_link1", "panda_link2"}
    # with them: never within d_safety
    assert d_kept.min() >= sc.d_safety - 1e-6, (d_kept.min(), links_kept[int(np.argmin(d_kept))])
    assert d_kept.min() < sc.d_influence  # the rows were active
    # the run's own clearance log measures the same links (the tool is far from the table)
    assert np.nanmin(with_rows.trajectory.clearance_mm) == pytest.approx(1e3 * d_kept.min(), abs=1e-9)
    assert with_rows.metrics["pf_mm"]["max"] < 0.5


def test_the_hexapod_runs_with_obstacles():
    """The hexapod's URDF has no collision geometry: the clearance task has the tool's rows only."""
    base = qpucm.scenarios.load("paper-rcm-helix")
    vessel = Sphere(3 * MM, [5.5 * MM, 4 * MM, 0.0], name="vessel")  # R_r: beside the insertion
    sc = base.replace(
        path=Line([0.0, 0.0, 0.0], [0.0, 6 * MM, 0.0]),
        v_tis=4 * MM,
        gamma=2.0,
        start=aligned_start(base.tool, base.incision, 0.3 * MM),
        duration=4.0,
        obstacles=(vessel,),
        stack=CLEARANCE_STACK,
    )
    ctrl = Controller(sc, backend="hqp", robot="hexapod")
    assert isinstance(ctrl.tasks["clearance"], ClearanceTask) and ctrl.tasks["clearance"].robot is None
    res = qpucm.simulate(sc, backend="hqp", robot="hexapod")
    assert res.completed
    clearance = res.trajectory.clearance_mm
    assert np.all(np.isfinite(clearance))
    assert clearance.min() >= 1e3 * sc.d_safety - 1e-3
    assert clearance.min() < 1e3 * sc.d_influence  # the tool's rows were in play
    assert math.isfinite(res.metrics["clearance_mm"]["min"])
