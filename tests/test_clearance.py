"""Obstacles, the tool's body and the clearance task: geometry, the damper's bound, the backends' forms,
and the clearance over whole runs of every hqp solver (the rows' finite differences: ``fd_clearance.py``)."""

from __future__ import annotations

import math
import pathlib

import coal
import numpy as np
import pinocchio as pin
import pytest
from conftest import INCISION, TOOLS
from fd_clearance import _distances, placed
from fd_registry import check, twist_differences

import qpucm
from qpucm.geometry.tool_body import TOLERANCE, ToolBody
from qpucm.obstacles import Box, Capsule, Cylinder, Mesh, Sphere, ToolClearance, mesh_file, witness
from qpucm.obstacles.distance import transform

DATA = pathlib.Path(__file__).parent / "data"


def test_signed_distances_are_the_shapes_own() -> None:
    p = np.array([0.01, 0.002, -0.003])
    assert Sphere(2e-3, p).signed_distance([0.0, 0.0, 0.0]) == pytest.approx(np.linalg.norm(p) - 2e-3, abs=1e-12)
    capsule = Capsule(1e-3, [0.0, 0.01, -0.005], [0.0, 0.01, 0.005])
    assert capsule.signed_distance([0.003, 0.01, 0.002]) == pytest.approx(2e-3, abs=1e-12)
    box = Box([0.002, 0.004, 0.006], [0.0, 0.01, 0.0], [0.0, 0.0, math.pi / 2])  # turned: x and y swap
    assert box.signed_distance([0.005, 0.01, 0.0]) == pytest.approx(0.003, abs=1e-12)
    assert box.contains([0.0015, 0.01, 0.0]) and not box.contains([0.0025, 0.01, 0.0])
    cyl = Cylinder(1e-3, [0.0, 0.0, 0.01], [0.0, 0.0, 0.02])
    assert cyl.signed_distance([0.0, 0.0, 0.0]) == pytest.approx(0.01, abs=1e-9)
    cube = Mesh(np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * 1e-3, [0.0, 0.01, 0.0])
    assert cube.signed_distance([0.0, 0.015, 0.0]) == pytest.approx(0.004, abs=1e-12)


@pytest.mark.parametrize(
    ("build", "argument"),
    [
        (lambda: Sphere(-1e-3), "radius"),
        (lambda: Sphere(math.nan), "radius"),
        (lambda: Sphere(100.0), "radius"),
        (lambda: Sphere(1e-3, [0.0, math.inf, 0.0]), "center"),
        (lambda: Capsule(1e-3, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]), "a, b"),
        (lambda: Box([1e-3, 0.0, 1e-3]), "size[1]"),
        (lambda: Mesh(np.zeros((3, 3))), "vertices"),
        (lambda: Mesh(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]]) * 1e-3), "vertices"),
        (lambda: Sphere(1e-3, name=""), "name"),
    ],
)
def test_bad_obstacles_name_the_argument(build, argument: str) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(qpucm.InvalidArgumentError) as info:
        build()
    assert info.value.argument == argument


def test_mesh_files_unreadable_or_missing_are_clear_errors(tmp_path) -> None:  # type: ignore[no-untyped-def]
    bad = tmp_path / "organ.stl"
    bad.write_text("not a mesh")
    for path in (bad, tmp_path / "missing.obj"):
        with pytest.raises(qpucm.InvalidArgumentError, match="readable mesh file") as info:
            mesh_file(path)
        assert info.value.argument == "path"
    obj = tmp_path / "tetra.obj"
    obj.write_text("v 0 0 0\nv 10 0 0\nv 0 10 0\nv 0 0 10\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n")
    tetra = mesh_file(obj, center=[0.0, 0.02, 0.0])  # millimetres by default
    assert tetra.name == "tetra"
    assert tetra.signed_distance([0.0, 0.0, 0.0]) == pytest.approx(0.02, abs=1e-12)


def test_a_failed_penetration_query_reads_as_contact() -> None:
    """coal's EPA returns -DBL_MAX for a point exactly on a polytope's vertex: that is contact, not -1e308."""
    tetra = Mesh(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=float) * 1e-3)
    assert tetra.signed_distance([0.0, 0.0, 0.0]) == 0.0
    w = witness(coal.Sphere(0.0), transform(pin.SE3.Identity()), tetra.geometry, transform(pin.SE3.Identity()))
    assert w.distance == 0.0 and np.isfinite(w.normal).all()


def test_a_straight_tool_of_one_diameter_is_one_capsule_and_a_taper_is_within_the_tolerance() -> None:
    straight = qpucm.StraightTool(0.1)
    assert len(ToolBody(straight, (1e-3, 1e-3))) == 1
    tapered = ToolBody(straight)  # the paper's 2.4 -> 0.5 mm
    assert tapered.diameters == (2.4e-3, 0.5e-3)
    for seg in tapered.segments:  # each capsule holds the tube over its span, by at most the tolerance
        s0, s1 = (float(np.linalg.norm(x)) for x in (seg.a, seg.b))
        assert tapered.radius_at(s0) <= seg.radius + 1e-15 <= tapered.radius_at(s0) + TOLERANCE + 1e-12
        assert seg.radius >= tapered.radius_at(s1)


@pytest.mark.parametrize("name", ["curved-16mm", "curved-25mm", "spline"])
def test_a_curved_body_holds_the_tube_within_the_chord_tolerance(name: str) -> None:
    tool = TOOLS[name]
    body = ToolBody(tool)
    r = 0.5 * qpucm.geometry.tool_body.CURVED_DIAMETER
    worst = 0.0
    for s in np.linspace(0.0, tool.length, 400):
        p = tool.point(s)
        # the distance from the centre line to the nearest capsule's axis: the chord error there
        gaps = [_segment_distance(p, seg.a, seg.b) for seg in body.segments]
        i = int(np.argmin(gaps))
        worst = max(worst, gaps[i])
        assert gaps[i] + r <= body.segments[i].radius + 1e-12  # the tube's cross-section fits
    assert worst <= TOLERANCE
    if name == "curved-25mm":  # a 50 mm arc of 25 mm radius: sagitta <= 0.05 mm every 3.16 mm of arc
        assert len(body) == math.ceil(0.05 / (2 * 0.025 * math.acos(1 - TOLERANCE / 0.025)))


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    u = b - a
    t = min(max(float((p - a) @ u / (u @ u)), 0.0), 1.0)
    return float(np.linalg.norm(p - a - t * u))


def test_the_damper_bound_reaches_zero_at_the_safety_distance() -> None:
    task = qpucm.ClearanceTask(ToolBody(TOOLS["straight"]), [Sphere(1e-3, [0, 0.05, 0])], INCISION)
    lower = task.lower_bound(np.array([5e-3, 2.75e-3, 0.5e-3 + qpucm.tasks.clearance.MARGIN, 0.4e-3]))
    assert lower[0] == pytest.approx(-50e-3 * (4.5e-3 - 1e-6) / 4.5e-3)  # the default speed, 50 mm/s
    assert lower[1] == pytest.approx(-25e-3 * (1 - 1e-6 / 2.25e-3))
    assert lower[2] == pytest.approx(0.0, abs=1e-18) and lower[3] > 0.0


def test_only_pairs_within_the_influence_distance_get_rows() -> None:
    tool = TOOLS["straight"]
    rng = np.random.default_rng(3)
    for _ in range(20):
        wide, oMe = placed(tool, "sphere", rng)
        d_all = _distances(wide, oMe)
        task = qpucm.ClearanceTask(wide.clearance.body, wide.obstacles, INCISION, d_influence=2e-3)
        rec = task.evaluate(qpucm.Kinematics(oMe))
        assert np.allclose(np.sort(rec.error), np.sort(d_all[d_all < 2e-3]))
        if rec.bounds is None:  # no pair within reach: no rows at all
            assert len(rec.error) == 0 and rec.jacobian.shape == (0, 6)
        else:
            assert rec.rows == 0 and rec.bounds.G.shape == (len(rec.error), 6)


def test_finite_differences_catch_a_wrong_row() -> None:
    """The check is not vacuous: rows without the rotation's part fail it."""

    def wrong(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        task, oMe = placed(TOOLS["curved-16mm"], "box", rng)
        G = task.evaluate(qpucm.Kinematics(oMe)).bounds.G.copy()  # type: ignore[union-attr]
        G[:, 3:] = 0.0
        return G, twist_differences(lambda M: _distances(task, M), oMe)

    assert check(wrong, states=5) > 1e-2


def test_a_cylinder_rows_match_finite_differences_to_gjk_accuracy() -> None:
    """GJK converges slowly on a smooth, edged shape: coal's distance to a cylinder is within ~1e-11 m,
    so its rows match finite differences to 1e-3 (exact pairs and polytopes: 1e-5, test_jacobians)."""
    rng = np.random.default_rng(11)

    def case(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        task, oMe = placed(TOOLS["curved-16mm"], "sphere", rng)
        at = task.obstacles[0].placement.translation
        cyl = Cylinder(1.5e-3, at - [0, 0, 3e-3], at + [0, 0, 3e-3])
        t = qpucm.ClearanceTask(task.clearance.body, [cyl], INCISION, d_influence=0.5)
        if np.min(_distances(t, oMe)) <= 1e-4:  # keep clear of contact, where GJK's error dominates
            return np.zeros((1, 6)), np.zeros((1, 6))
        return t.evaluate(qpucm.Kinematics(oMe)).bounds.G, twist_differences(lambda M: _distances(t, M), oMe, h=1e-5)  # type: ignore[union-attr]

    assert check(case, states=20, seed=int(rng.integers(1000))) <= 1e-3


def _vessel(base: str = "paper-ucm-murocs") -> qpucm.Scenario:
    vessel = Capsule(1e-3, [-0.01, 0.008, 0.004], [0.01, 0.008, 0.004], name="vessel")
    return qpucm.scenarios.load(base).replace(obstacles=(vessel,), duration=60.0)


def test_obstacles_bring_the_clearance_stack_and_a_stack_without_it_is_refused() -> None:
    sc = _vessel()
    assert sc.stack is qpucm.CLEARANCE_STACK
    assert sc.replace(stack=qpucm.PAPER_STACK).stack is qpucm.CLEARANCE_STACK  # the default: with obstacles, this
    with pytest.raises(qpucm.InvalidArgumentError, match="naming 'clearance'") as info:
        sc.replace(stack=qpucm.Stack(inside=(("rcm",), ("path_following",))))
    assert info.value.argument == "stack"


def test_each_backend_gets_its_form_of_the_task() -> None:
    sc = _vessel()
    assert isinstance(qpucm.Controller(sc, backend="hqp").tasks["clearance"], qpucm.ClearanceTask)
    projection = qpucm.Controller(sc, backend="projection").tasks["clearance"]
    assert isinstance(projection, qpucm.tasks.ClearanceRepulsionTask)
    assert projection.weight(sc.d_influence) == 0.0 and projection.weight(sc.d_safety) == 1.0
    assert 0.0 < projection.weight(0.5 * (sc.d_influence + sc.d_safety)) < 1.0
    hard = sc.replace(stack=qpucm.Stack(qpucm.CLEARANCE_STACK, hard={"inside": ("clearance",)}))
    with pytest.raises(qpucm.InvalidArgumentError, match="no hard task with the projection backend"):
        qpucm.Controller(hard, backend="projection")


def test_the_scenario_refuses_an_obstacle_on_the_incision_or_in_the_tool_at_start() -> None:
    base = qpucm.scenarios.load("paper-ucm-murocs")
    with pytest.raises(qpucm.InvalidArgumentError, match="leaves the incision point O_r free") as info:
        base.replace(obstacles=(Sphere(1e-3, [0.0, 0.0005, 0.0], name="on the incision"),))
    assert info.value.argument == "obstacles[0] ('on the incision')"
    with pytest.raises(qpucm.InvalidArgumentError, match="clear of the tool at start") as info:
        base.replace(obstacles=(Sphere(1e-3, [0.0, 0.02, 0.0]), Sphere(2e-3, [0.0, -0.004, 0.0], name="above")))
    assert info.value.argument == "obstacles[1] ('above')"


@pytest.mark.parametrize("solver", ["daqp-hierarchical", "daqp", "proxqp", "osqp"])
def test_every_hqp_solver_keeps_the_clearance_and_they_agree(solver: str) -> None:
    sc = _vessel()
    result = qpucm.simulate(sc, backend="hqp", solver=solver)
    clearance = result.trajectory.clearance_mm
    assert np.nanmin(clearance) >= 1e3 * sc.d_safety - 1e-3
    assert result.metrics["collision_steps"] == 0 and result.metrics["closest_obstacle"] == "vessel"
    reference = qpucm.simulate(sc, backend="hqp")  # the default solver
    assert result.metrics["outcome"] == reference.metrics["outcome"] == "completed"
    assert result.metrics["clearance_mm"]["min"] == pytest.approx(reference.metrics["clearance_mm"]["min"], abs=0.02)
    assert result.metrics["pf_mm"]["median"] == pytest.approx(reference.metrics["pf_mm"]["median"], abs=0.01)


def test_projection_reports_its_clearance_beside_hqp() -> None:
    sc = _vessel()
    hqp, projection = (qpucm.simulate(sc, backend=b) for b in ("hqp", "projection"))
    for r in (hqp, projection):
        assert set(r.metrics["clearance_mm"]) == {"min", "median"} and "collision_steps" in r.metrics
    assert hqp.metrics["clearance_mm"]["min"] >= 1e3 * sc.d_safety - 1e-3
    # the soft repulsion keeps this vessel clear too, but closer (it holds the distance, it bounds nothing)
    assert 0.0 < projection.metrics["clearance_mm"]["min"] < hqp.metrics["clearance_mm"]["min"]


def test_a_clearance_that_binds_is_reported_and_not_a_degraded_step() -> None:
    base = qpucm.scenarios.load("paper-ucm-murocs")
    tip = qpucm.simulate(base, backend="hqp").trajectory.tip
    blocking = Sphere(1.5e-3, tip[len(tip) // 2] + [0.003, 0.0, 0.0], name="ball")
    result = qpucm.simulate(base.replace(obstacles=(blocking,), duration=40.0), backend="hqp")
    assert result.metrics["outcome"] == "stalled"
    assert result.notes.get("clearance: close to an obstacle", 0) > 0
    near = result.trajectory.clearance_mm < 1e3 * base.d_safety + 0.05
    assert set(result.trajectory.status[near]) <= {"ok", "damped", "stalled"}
    assert np.min(result.trajectory.clearance_mm) >= 1e3 * base.d_safety - 1e-3


def test_no_obstacles_no_clearance_metrics() -> None:
    result = qpucm.simulate(qpucm.scenarios.load("paper-ucm-murocs").replace(duration=1.0), backend="hqp")
    assert "clearance_mm" not in result.metrics and np.isnan(result.trajectory.clearance_mm).all()
    assert ToolClearance(ToolBody(TOOLS["straight"]), [], INCISION).closest(pin.SE3.Identity()) is None


@pytest.mark.parametrize("tool_name", ["straight", "curved-25mm"])
def test_the_remembered_distances_skip_only_pairs_beyond_reach(tool_name: str) -> None:
    """The prefilter's second bound (each pair's last coal distance less how far the tool moved since) never
    drops a pair within reach: along a walk of small steps, with jumps, one ToolClearance that remembers gives
    the pairs of a fresh one at each pose, and ``closest`` (best-first by the bounds) the least of all pairs."""
    tool = TOOLS[tool_name]
    body = ToolBody(tool)
    obstacles = [
        Sphere(1.5e-3, (0.004, 0.012, 0.0)),
        Capsule(1e-3, (-0.01, 0.02, 0.003), (0.01, 0.02, 0.003)),
        Box((0.02, 0.002, 0.02), (0.0, 0.03, 0.0)),
    ]
    remembering = ToolClearance(body, obstacles, INCISION)
    rng = np.random.default_rng(11)
    oMe = qpucm.aligned_start(tool, INCISION)
    skipped = 0
    for step in range(300):
        jump = step % 50 == 49
        scale = np.repeat((5e-3, 0.2) if jump else (2e-4, 5e-3), 3)  # [m, rad] per step
        dx = rng.normal(scale=scale)
        oMe = oMe * pin.exp6(dx)
        fresh = ToolClearance(body, obstacles, INCISION)
        for reach in (2e-3, 5e-3):
            a, b = remembering.near(oMe, reach), fresh.near(oMe, reach)
            assert np.array_equal(a.distance, b.distance) and np.array_equal(a.points, b.points)
            assert np.array_equal(a.obstacle, b.obstacle) and np.array_equal(a.segment, b.segment)
        everything = fresh.near(oMe)
        best = remembering.closest(oMe)
        assert best is not None and best.distance == float(np.min(everything.distance))
        skipped += len(everything.distance) - len(remembering._candidates(oMe, 5e-3)[0])
    assert skipped > 0  # the bounds do skip pairs


def test_a_pair_query_made_once_answers_afresh_each_step() -> None:
    """coal's distance functor keeps its last result unless cleared: in penetration it then returned the
    first depth for every later pose. Each query must equal a fresh one, in and out of contact."""
    from qpucm.obstacles.distance import PairDistance

    capsule, box = coal.Capsule(0.5e-3, 0.01), Box([4e-3, 4e-3, 4e-3]).geometry
    query = PairDistance(capsule, box)
    at_box = transform(pin.SE3.Identity())
    for x in (2.3e-3, 2.2e-3, 2.1e-3, 5e-3, 2.2e-3, 1e-3):  # depths 0.2, 0.3, 0.4 mm; clear; again
        M = transform(pin.SE3(pin.exp3(np.array([0.0, 0.3, 0.0])), np.array([x, 0.0, 0.0])))
        fresh = witness(capsule, M, box, at_box)
        d = query.distance(M, at_box)
        assert d == pytest.approx(fresh.distance, abs=1e-12)
        assert np.allclose(query.witness(d, M, at_box).normal, fresh.normal)


def test_a_false_contact_of_the_tight_request_is_checked() -> None:
    """With the duality gap asked below 1e-15 m, GJK stopped at a false contact (distance 0) between a
    Kinova finger's hull (277 points) and a 1.5 mm sphere 129 mm away, at the pose of a run; a claimed
    contact is now checked with coal's default request."""
    from qpucm.obstacles.distance import PairDistance

    finger = Mesh(np.load(DATA / "kinova_finger_hull.npy"))
    pose = np.array(KINOVA_FINGER_POSE)
    at_finger = coal.Transform3s(pose[:, :3], pose[:, 3])
    ball, at_ball = (
        coal.Sphere(0.0015),
        transform(pin.SE3(pin.rpy.rpyToMatrix(-np.pi / 2, 0, 0), np.array([0.0, 0.0, -0.01]))),
    )
    res = coal.DistanceResult()
    reference = coal.distance(finger.geometry, at_finger, ball, at_ball, coal.DistanceRequest(), res)
    assert reference > 0.1  # the hull and the ball are 0.12 m apart
    assert witness(finger.geometry, at_finger, ball, at_ball).distance == pytest.approx(reference, rel=1e-4)
    query = PairDistance(finger.geometry, ball)
    assert query.distance(at_finger, at_ball) == pytest.approx(reference, rel=1e-4)


#: The finger hull's pose (R | p) where the tight request claimed the contact.
KINOVA_FINGER_POSE = [
    [-0.8954885936933384, 0.42547164643298774, 0.1306677337628898, -0.04473692189196418],
    [-0.09818097332055956, 0.09751687103888412, -0.9903791982572197, -0.009056929905541041],
    [-0.4341205766177807, -0.8997023607529263, -0.045552025340893434, 0.11839528442205176],
]


def test_a_failed_lower_level_leaves_no_free_motion_that_cuts_into_the_clearance() -> None:
    """On the Panda, DAQP fails the last level (no_spin) a few steps in 20 as the tool slides along a sphere;
    the point before that level left the robot's freedom below it at the speed bounds, and the second-order
    motion of those steps took the tool 4.5 um inside d_safety. The levels above alone now give the command."""
    vessel = Capsule(1e-3, a=(-0.01, 0.008, 0.004), b=(0.01, 0.008, 0.004), name="vessel")
    sc = qpucm.scenarios.load("paper-ucm-murocs").replace(obstacles=(vessel, Sphere(2e-3, (0.006, 0.012, -0.004))))
    result = qpucm.simulate(sc, backend="hqp", robot="panda")
    assert result.metrics["outcome"] == "completed"
    assert result.metrics["clearance_mm"]["min"] >= 1e3 * sc.d_safety - 1e-3
