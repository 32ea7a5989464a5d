"""The tilt and depth limits (``TiltLimitTask``, ``DepthLimitTask``): their bounds' signs and zeros at the
limits, degenerate states, argument checks, the scenario's fields and registry, and closed-loop runs on the
hqp backend where a path that would pass a limit is stopped there. Their rows' finite differences are in
``fd_tilt_depth.py`` (run by ``test_jacobians.py``)."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from conftest import INCISION, TOOLS, pose_near_incision
from fd_registry import check, record, twist_differences

import qpucm
from qpucm.paths import Line, concat
from qpucm.scenario_file import ScenarioFileError, loads
from qpucm.tasks.registry import BUILTIN_TASKS, WALL_GAIN
from qpucm.tasks.tilt_limit import MARGIN, tilt_margin

MM = 1e-3
BASE = qpucm.scenarios.load("paper-rcm-helix")  # straight tool, RCM
TILT = math.radians(15.0)
DEPTH = 12 * MM
#: 10 mm in along r_y, then 10 mm sideways: 45 deg of tilt at its end
SIDEWAYS = concat(Line([0, 0, 0], [0, 10 * MM, 0]), Line([0, 10 * MM, 0], [10 * MM, 10 * MM, 0]))
#: 20 mm in along r_y
INWARD = Line([0, 0, 0], [0, 20 * MM, 0])
TILT_STACK = qpucm.Stack(inside=(("rcm",), ("tilt",), ("path_following",)))
DEPTH_STACK = qpucm.Stack(inside=(("rcm",), ("depth",), ("path_following",)))
BOTH_HARD = qpucm.Stack(hard={"inside": ("tilt", "depth")})


def tilted(tool: qpucm.Tool, incision: pin.SE3, tilt: float, depth: float = 5 * MM) -> pin.SE3:
    """``oMe`` with the tool ``depth`` [m] in and its axis at the incision ``tilt`` [rad] from ``r_y``."""
    aligned = qpucm.aligned_start(tool, incision, offset=-depth)
    turn = pin.SE3(pin.exp3(np.array([0.0, 0.0, tilt])), np.zeros(3))  # about r_z, through O_r
    return incision * turn * incision.inverse() * aligned


def poses(result: qpucm.Result) -> list[pin.SE3]:
    return [pin.XYZQUATToSE3(x) for x in result.trajectory.oMe]


# --- the bounds ---------------------------------------------------------------------------------


@pytest.mark.parametrize("name", list(TOOLS))
def test_tilt_bound_is_zero_at_the_limit_and_signed_about_it(name: str) -> None:
    tool = TOOLS[name]
    task = qpucm.TiltLimitTask(tool, INCISION, TILT, gain=20.0, margin=1e-4)
    edge = TILT - task.margin
    for tilt in (0.0, 0.5 * edge, edge, edge + 0.05, 1.0):
        oMe = tilted(tool, INCISION, tilt)
        assert task.tilt(oMe) == pytest.approx(tilt, abs=1e-9)
        rec = record(task, oMe)
        assert rec.bounds is not None and rec.status == "ok"
        assert rec.rows == 0 and rec.bounds.G.shape == (1, 6) and rec.bounds.upper[0] == np.inf
        lower = rec.bounds.lower[0]
        assert lower == pytest.approx(-20.0 * (math.cos(tilt) - math.cos(edge)), abs=1e-12)
        if tilt < edge:
            assert lower < 0.0  # inside the cone: c may fall, toward the limit
        elif tilt > edge:
            assert lower > 0.0  # outside: c must rise, back into the cone
        else:
            assert abs(lower) <= 1e-12
        assert rec.error[0] == pytest.approx(math.cos(tilt), abs=1e-9)


@pytest.mark.parametrize("name", list(TOOLS))
def test_depth_bound_is_zero_at_the_limit_and_signed_about_it(name: str) -> None:
    tool = TOOLS[name]
    task = qpucm.DepthLimitTask(tool, INCISION, DEPTH, gain=20.0, margin=1e-6)
    edge = DEPTH - task.margin
    for depth in (-2 * MM, 0.5 * edge, edge, edge + 1 * MM):
        if depth >= tool.length:
            continue
        oMe = qpucm.aligned_start(tool, INCISION, offset=-depth)
        assert task.depth(oMe) == pytest.approx(depth, abs=1e-9)
        rec = record(task, oMe)
        assert rec.bounds is not None and rec.status == "ok"
        assert rec.rows == 0 and rec.bounds.lower[0] == -np.inf
        upper = rec.bounds.upper[0]
        assert upper == pytest.approx(20.0 * (edge - depth), abs=1e-9)
        if depth < edge:
            assert upper > 0.0  # shallower: it may go deeper
        elif depth > edge:
            assert upper < 0.0  # deeper: it must come out
        else:
            assert abs(upper) <= 1e-9
        # sliding along the tool's axis at the incision, toward the tip, goes deeper at that speed
        k_t = tool.project(oMe.actInv(INCISION.translation)).tangent
        assert rec.bounds.G[0] @ np.r_[k_t, 0, 0, 0] == pytest.approx(1.0, rel=1e-9)


def test_the_spline_tools_arc_length_table_is_close_to_the_exact_rate() -> None:
    """The depth row is the rate of the true arc length (``fd_tilt_depth.py``); a SplineTool's ``s`` is
    read from a table, linear between dense samples, whose slope is off it by about 1e-4."""
    tool = TOOLS["spline"]
    task = qpucm.DepthLimitTask(tool, INCISION, DEPTH)

    def case(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        oMe = pose_near_incision(tool, rng)
        bounds = record(task, oMe).bounds
        assert bounds is not None
        return bounds.G, twist_differences(lambda M: np.array([task.depth(M)]), oMe)

    assert check(case) <= 5e-4


def test_a_curved_tool_with_the_incision_on_its_axis_of_curvature_is_reported() -> None:
    tool = qpucm.CurvedTool(0.025, 0.05)
    r = tool.centre + np.array([0.0, 0.0, 0.01])  # the incision in R_e, on the circle's axis
    R = pin.exp3(np.array([0.3, -0.2, 0.1]))
    oMe = pin.SE3(R, INCISION.translation - R @ r)
    for task in (qpucm.TiltLimitTask(tool, INCISION, TILT), qpucm.DepthLimitTask(tool, INCISION, DEPTH)):
        rec = record(task, oMe)
        assert "near-singular" in rec.status and "axis of curvature" in rec.status
        assert rec.bounds is not None
        assert np.isfinite(rec.bounds.G).all() and np.isfinite(rec.error).all()
        assert np.isfinite(np.r_[rec.bounds.lower, rec.bounds.upper]).sum() == 1


def test_an_incision_behind_the_tool_is_reported() -> None:
    tool = TOOLS["straight"]
    oMe = pin.SE3(np.eye(3), INCISION.translation - np.array([1e-3, -5e-3, 0.0]))  # O_r at y = -5 mm in R_e
    for task in (qpucm.TiltLimitTask(tool, INCISION, TILT), qpucm.DepthLimitTask(tool, INCISION, DEPTH)):
        assert "behind O_e" in record(task, oMe).status
    assert qpucm.DepthLimitTask(tool, INCISION, DEPTH).depth(oMe) == pytest.approx(tool.length + 5e-3)


def test_close_to_a_limit_the_record_says_so() -> None:
    tool = TOOLS["straight"]
    tilt = qpucm.TiltLimitTask(tool, INCISION, TILT)
    assert record(tilt, tilted(tool, INCISION, TILT - 0.1)).note == ""
    assert "close to the tilt limit" in record(tilt, tilted(tool, INCISION, TILT - 1e-3)).note
    depth = qpucm.DepthLimitTask(tool, INCISION, DEPTH)
    assert record(depth, qpucm.aligned_start(tool, INCISION, offset=-DEPTH + 2 * MM)).note == ""
    assert "close to the depth limit" in record(depth, qpucm.aligned_start(tool, INCISION, offset=-DEPTH)).note


def test_tilt_margin_covers_a_steps_second_order_turn() -> None:
    """Along the cone a first-order bound lets ``c`` settle ``phi^2 (1 + c) / (4 fraction)`` below it."""
    assert tilt_margin(TILT, 0.0, 0.5) == MARGIN
    phi = 0.01
    assert tilt_margin(TILT, phi, 0.5) == pytest.approx(phi**2 / (2 * math.tan(TILT / 2)))
    assert tilt_margin(0.01, 0.1, 0.5) == 0.005  # at most half the cone
    # the worst turn axis at the cone's edge: c drops by phi^2 (1 + c) / 4 beyond its first-order rate
    k = np.array([math.sin(TILT), math.cos(TILT), 0.0])
    r_y = np.array([0.0, 1.0, 0.0])
    a = np.cross(k, r_y)
    a = np.array([0.0, 0.0, 1.0]) if np.linalg.norm(a) < 1e-12 else a / np.linalg.norm(a)
    bisector = (k - r_y) / np.linalg.norm(k - r_y)
    for axis in (a, bisector, np.cross(a, bisector)):
        turned = pin.exp3(phi * axis) @ k
        second = turned @ r_y - (k @ r_y + phi * np.cross(axis, k) @ r_y)
        assert second >= -(phi**2) * (1 + k @ r_y) / 4 - 1e-12


# --- arguments ------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "argument", "fragment"),
    [
        ({"max_tilt": 0.0}, "max_tilt", "a tilt angle in (0, 3.14159] rad"),
        ({"max_tilt": -0.1}, "max_tilt", "in (0, 3.14159] rad"),
        ({"max_tilt": 30.0}, "max_tilt", "is 30 in deg? that is 0.5236 rad"),
        ({"max_tilt": math.nan}, "max_tilt", "a finite real number"),
        ({"max_tilt": "steep"}, "max_tilt", "a finite real number"),
        ({"max_tilt": 0.2, "margin": 0.2}, "margin", "a margin in [0, 0.2) rad"),
        ({"max_tilt": 0.2, "margin": -1e-6}, "margin", "a margin in [0, 0.2) rad"),
        ({"max_tilt": 0.2, "gain": -1.0}, "gain", "a gain >= 0 1/s"),
    ],
)
def test_tilt_arguments_are_checked(kwargs: dict[str, object], argument: str, fragment: str) -> None:
    with pytest.raises(qpucm.InvalidArgumentError, match=argument) as err:
        qpucm.TiltLimitTask(TOOLS["straight"], INCISION, **kwargs)  # type: ignore[arg-type]
    assert err.value.argument == argument and fragment in err.value.expected


@pytest.mark.parametrize(
    ("kwargs", "argument", "fragment"),
    [
        ({"max_depth": 0.0}, "max_depth", "a depth > 0 m"),
        ({"max_depth": math.inf}, "max_depth", "a finite real number"),
        ({"max_depth": 0.01, "margin": 0.02}, "margin", "a margin in [0, 0.01) m"),
        ({"max_depth": 0.01, "gain": math.nan}, "gain", "a gain >= 0 1/s"),
    ],
)
def test_depth_arguments_are_checked(kwargs: dict[str, object], argument: str, fragment: str) -> None:
    with pytest.raises(qpucm.InvalidArgumentError, match=argument) as err:
        qpucm.DepthLimitTask(TOOLS["straight"], INCISION, **kwargs)  # type: ignore[arg-type]
    assert err.value.argument == argument and fragment in err.value.expected


def test_scenario_fields_defaults_ranges_and_file_keys() -> None:
    assert BASE.max_tilt == math.pi / 2 and BASE.max_depth == 1.0  # no limit in practice
    assert BASE.replace(max_tilt=TILT, max_depth=DEPTH).max_tilt == TILT
    with pytest.raises(qpucm.InvalidArgumentError, match=r"max_tilt.*a tilt angle <= 3.14159 rad \(is 20 in deg"):
        BASE.replace(max_tilt=20.0)
    with pytest.raises(qpucm.InvalidArgumentError, match=r"max_depth.*an insertion depth <= 1 m \(is 15 in mm"):
        BASE.replace(max_depth=15.0)
    with pytest.raises(qpucm.InvalidArgumentError, match="max_depth"):
        BASE.replace(max_depth=0.0)
    sc = loads(
        'base = "paper-rcm-helix"\n[gains]\nmax_tilt_deg = 15\nmax_depth_mm = 12\n'
        '[stack]\ninside = ["rcm", ["tilt", "depth"], "path_following"]\n'
    )
    assert sc.max_tilt == pytest.approx(TILT) and sc.max_depth == pytest.approx(DEPTH)
    assert sc.stack["inside"] == (("rcm",), ("tilt", "depth"), ("path_following",))
    with pytest.raises(ScenarioFileError, match=r"max_tilt.*in deg"):
        loads('base = "paper-rcm-helix"\n[gains]\nmax_tilt = 15\n')


def test_the_registry_builds_both_from_the_scenario() -> None:
    sc = BASE.replace(max_tilt=TILT, max_depth=DEPTH)
    tilt = BUILTIN_TASKS["tilt"](sc, None, None)
    depth = BUILTIN_TASKS["depth"](sc, None, None)
    assert isinstance(tilt, qpucm.TiltLimitTask) and isinstance(depth, qpucm.DepthLimitTask)
    assert tilt.name == "tilt" and depth.name == "depth"
    assert tilt.max_tilt == TILT and depth.max_depth == DEPTH
    assert tilt.gain == depth.gain == pytest.approx(WALL_GAIN / sc.dt)
    assert tilt.margin == tilt_margin(TILT, sc.max_angular_speed * sc.dt, WALL_GAIN)
    for task in (tilt, depth):
        assert task.space == "twist" and not task.has_equality_rows and task.has_inequality_rows
        assert task.equality_form() is None


def test_the_projection_backend_refuses_them() -> None:
    for stack, name in ((TILT_STACK, "tilt"), (DEPTH_STACK, "depth")):
        with pytest.raises(qpucm.InvalidArgumentError, match=rf"'{name}' has inequality rows only; use backend='hqp'"):
            qpucm.Controller(BASE.replace(stack=stack), backend="projection")
    with pytest.raises(qpucm.InvalidArgumentError, match=r"stack.hard.*no hard task with the projection backend"):
        qpucm.Controller(BASE.replace(stack=BOTH_HARD), backend="projection")


def test_on_a_robot_the_pipeline_chains_the_rows_with_J_e() -> None:
    sc = BASE.replace(max_tilt=TILT, max_depth=DEPTH, stack=qpucm.Stack(inside=(("rcm",), ("tilt", "depth"))))
    ctrl = qpucm.Controller(sc, backend="hqp", robot="panda")
    robot = ctrl.robot
    assert robot is not None
    q = ctrl.start_state + np.random.default_rng(2).normal(size=robot.nv) * 0.02
    k = qpucm.Kinematics(robot.pose(q), q, robot.jacobian(q))
    for name in ("tilt", "depth"):
        task = ctrl._stack.tasks[name]
        twist = record(task, k.oMe).bounds
        chained = ctrl._record(task, k, {}).bounds
        assert twist is not None and chained is not None
        np.testing.assert_allclose(chained.G, twist.G @ k.J_e, rtol=0, atol=1e-15)


# --- closed loop -----------------------------------------------------------------------------------


def _tilts(result: qpucm.Result, limit: float) -> np.ndarray:
    task = qpucm.TiltLimitTask(result.scenario.tool, result.scenario.incision, limit)
    return np.array([task.tilt(M) for M in poses(result)])


def _depths(result: qpucm.Result, limit: float) -> np.ndarray:
    task = qpucm.DepthLimitTask(result.scenario.tool, result.scenario.incision, limit)
    return np.array([task.depth(M) for M in poses(result)])


@pytest.mark.parametrize("stack", [TILT_STACK, BOTH_HARD], ids=["level", "hard"])
def test_a_sideways_path_is_stopped_at_the_tilt_limit(stack: qpucm.Stack) -> None:
    sc = BASE.replace(path=SIDEWAYS, duration=40.0, max_tilt=TILT, stack=stack)
    r = qpucm.simulate(sc, backend="hqp")
    assert r.metrics["outcome"] == "stalled", r.metrics["stop_reason"]
    tilts = _tilts(r, TILT)
    assert tilts.max() <= TILT + 1e-6
    assert tilts[-1] >= TILT - 2e-3  # it stopped at the limit, not short of it
    assert 12 * MM < r.trajectory.progress[-1] < 13.5 * MM  # 10 mm in, then 10 mm tan(15 deg) sideways
    assert r.metrics["rcm_angle_deg"]["max"] < 0.05  # the alignment, above it, is kept
    assert r.notes.get("tilt: close to the tilt limit", 0) > 100


def test_without_the_tilt_limit_the_sideways_path_tilts_past_it() -> None:
    r = qpucm.simulate(BASE.replace(path=SIDEWAYS, duration=40.0), backend="hqp")
    assert r.metrics["outcome"] == "completed"
    assert _tilts(r, TILT).max() > math.radians(40.0)


@pytest.mark.parametrize("stack", [DEPTH_STACK, BOTH_HARD], ids=["level", "hard"])
def test_an_inward_path_is_stopped_at_the_depth_limit(stack: qpucm.Stack) -> None:
    sc = BASE.replace(path=INWARD, duration=40.0, max_depth=DEPTH, stack=stack)
    r = qpucm.simulate(sc, backend="hqp")
    assert r.metrics["outcome"] == "stalled", r.metrics["stop_reason"]
    depths = _depths(r, DEPTH)
    assert depths.max() <= DEPTH + 1e-6
    assert depths[-1] >= DEPTH - 0.01 * MM
    assert r.trajectory.progress[-1] == pytest.approx(DEPTH, abs=0.05 * MM)
    assert r.metrics["rcm_angle_deg"]["max"] < 0.05


def test_without_the_depth_limit_the_inward_path_goes_deeper() -> None:
    r = qpucm.simulate(BASE.replace(path=INWARD, duration=40.0), backend="hqp")
    assert r.metrics["outcome"] == "completed"
    assert _depths(r, DEPTH).max() > 19 * MM
