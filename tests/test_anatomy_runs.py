"""The anatomy scenarios over whole runs: the clearance the ``hqp`` damper guarantees, Fig. 3's curved tool
around the organ and the straight tool it stops, the ``projection`` backend's clearance as it comes (no
guarantee), and the Fig. 3 table.

The obstacle scenarios are every built-in one with obstacles plus the straight variant of
``fig3-behind-obstacle`` (not in the registry: it does not reach the end of its path). Each run takes
one to three seconds; the runs are shared between the tests.
"""

from __future__ import annotations

import functools
import math
import pathlib

import numpy as np
import pinocchio as pin
import pytest

import qpucm
from qpucm import scenarios
from qpucm.errors import InvalidArgumentError
from qpucm.obstacles import ToolClearance
from qpucm.scenario_file import loads
from qpucm.sim import Result
from qpucm.tables import ANATOMY_BACKENDS, ANATOMY_COLUMNS, FIG3_BLOCK, REPRODUCTION_PAGE, anatomy_table, fig3_block

ROOT = pathlib.Path(__file__).resolve().parents[1]
STRAIGHT = "fig3-behind-obstacle-straight"
OBSTACLE_SCENARIOS = [n for n in scenarios.names() if scenarios.load(n).obstacles] + [STRAIGHT]
ROBOTS = [None, "panda"]
#: [mm] the rounding the damper's guarantee allows: it is first order in the step (tasks/clearance.py)
SLACK_MM = 1e-3


def _scenario(name: str) -> qpucm.Scenario:
    return scenarios.fig3_behind_obstacle("straight") if name == STRAIGHT else scenarios.load(name)


@functools.cache
def run(name: str, backend: str, robot: str | None) -> Result:
    return qpucm.simulate(_scenario(name), backend=backend, robot=robot)  # type: ignore[arg-type]


def test_the_obstacle_scenarios() -> None:
    assert OBSTACLE_SCENARIOS == ["fig3-behind-obstacle", "ucm-vessel", STRAIGHT]
    for name in OBSTACLE_SCENARIOS:
        sc = _scenario(name)
        assert sc.name == name and sc.mode == "ucm" and sc.stack == qpucm.CLEARANCE_STACK


# --- the geometry -------------------------------------------------------------------------------


def test_fig3_the_spiral_is_in_the_organs_shadow_for_a_straight_tool() -> None:
    """Every straight tool with its tip on the spiral and its axis through the hole (within d_cri of O_r,
    as the UCM allows) is closer than d_safety to the organ: the straight tool cannot reach the spiral."""
    sc = _scenario(STRAIGHT)
    clearance = ToolClearance(sc.tool_body, sc.obstacles, pin.SE3.Identity())
    spiral = sc.path.points[np.abs(sc.path.points[:, 1] - scenarios.FIG3_DEPTH) < 1e-12]
    assert len(spiral) > 100
    hole = [np.zeros(3)] + [sc.d_cri * np.array([math.cos(a), 0.0, math.sin(a)]) for a in np.arange(8) * math.pi / 4]
    worst = -math.inf
    for a in hole:
        for p in spiral[::10]:
            axis = (p - a) / np.linalg.norm(p - a)
            R = pin.Quaternion.FromTwoVectors(np.array([0.0, 1.0, 0.0]), axis).matrix()
            rMe = pin.SE3(R, p - R @ sc.tool.tip)
            pair = clearance.closest(rMe)
            assert pair is not None
            worst = max(worst, pair.distance)
    assert worst < sc.d_safety - 0.1e-3, f"a straight tool reaches the spiral {1e3 * worst:.3f} mm from the organ"


def test_fig3_the_curved_tool_goes_around_the_organ() -> None:
    """The curved tool starts above the skin (r_y <= 0 along its whole centre line, the tip at O_r); its
    insertion is its own circle, which at the spiral is its body: it clears the organ by 1.5 mm."""
    sc = scenarios.load("fig3-behind-obstacle")
    rMe = sc.incision.inverse() * sc.start
    line = np.array([rMe.act(sc.tool.point(s)) for s in np.linspace(0.0, sc.tool.length, 500)])
    assert np.all(line[:-1, 1] < 0.0) and np.linalg.norm(line[-1]) < 1e-12
    insertion = sc.path.points[: int(np.argmax(np.abs(sc.path.points[:, 1] - scenarios.FIG3_DEPTH) < 1e-12))]
    radius, depth = scenarios.FIG3_ORGAN
    gap = np.linalg.norm(insertion - [0.0, depth, 0.0], axis=1) - radius - 0.5 * sc.tool_body.diameters[0]
    assert gap.min() == pytest.approx(1.5e-3, abs=0.02e-3)
    # the tool reaches the spiral with 3.4 mm of its arc still outside
    assert sc.tool.length - np.sum(np.linalg.norm(np.diff(insertion, axis=0), axis=1)) == pytest.approx(
        3.4e-3, abs=0.1e-3
    )


def test_ucm_vessel_the_path_passes_close_but_clear() -> None:
    """The path comes within d_influence of the vessel, and keeps more than d_safety + the tool's radius."""
    sc = scenarios.load("ucm-vessel")
    (vessel,) = sc.obstacles
    gap = np.array([vessel.signed_distance(p) for p in sc.path.points[::5]])
    tool_radius = 0.5 * max(sc.tool_body.diameters)
    assert sc.d_safety + tool_radius < gap.min() < sc.d_influence
    assert gap.min() == pytest.approx(1.25e-3, abs=0.01e-3)


def test_the_straight_variant_is_a_scenario_file_away() -> None:
    text = 'base = "fig3-behind-obstacle"\n[tool]\nkind = "straight"\nlength_mm = 100\n'
    from_file, built = loads(text), scenarios.fig3_behind_obstacle("straight")
    assert [repr(o) for o in from_file.obstacles] == [repr(o) for o in built.obstacles]
    assert np.array_equal(from_file.path.points, built.path.points)
    assert from_file.start.isApprox(built.start, 1e-12) and from_file.tool.length == built.tool.length
    with pytest.raises(InvalidArgumentError, match="curved, straight"):
        scenarios.fig3_behind_obstacle("bent")  # type: ignore[arg-type]


# --- hqp: the guarantee, over whole runs -----------------------------------------------------------


@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize("name", OBSTACLE_SCENARIOS)
def test_hqp_keeps_the_safety_distance_over_the_whole_run(name: str, robot: str | None) -> None:
    r = run(name, "hqp", robot)
    sc, c = r.scenario, r.trajectory.clearance_mm
    assert len(c) == len(r.trajectory) and np.all(np.isfinite(c))
    assert c.min() >= 1e3 * sc.d_safety - SLACK_MM, f"{c.min():.6f} mm at step {int(np.argmin(c))}"
    assert c.min() > 0.0 and r.metrics["collision_steps"] == 0
    assert r.metrics["clearance_mm"]["min"] == pytest.approx(c.min())
    assert r.metrics["joint_limit_violation"] <= 1e-9
    if name != STRAIGHT:
        assert r.completed, (r.metrics["outcome"], r.metrics["stop_reason"])
        assert r.trajectory.d_rcm_mm[r.trajectory.phase == "inside"].max() <= 1e3 * sc.d_cri + 1e-6


@pytest.mark.parametrize("robot", ROBOTS)
def test_fig3_the_curved_tool_reaches_and_follows_the_hidden_spiral(robot: str | None) -> None:
    r = run("fig3-behind-obstacle", "hqp", robot)
    assert r.completed and r.metrics["outcome"] == "completed"
    assert r.trajectory.progress[-1] == pytest.approx(r.scenario.path.length, abs=1e-9)
    assert r.metrics["pf_mm"]["median"] < 0.01
    assert r.metrics["clearance_mm"]["min"] > 0.7  # of the 1.5 mm the geometry leaves, with the UCM's slack


@pytest.mark.parametrize("robot", ROBOTS)
def test_fig3_the_straight_tool_stalls_against_the_organ(robot: str | None) -> None:
    """The damper holds the straight tool at d_safety from the organ, on the insertion; the run stops
    "stalled" and says why, the step notes say the clearance binds."""
    r = run(STRAIGHT, "hqp", robot)
    m, sc, c = r.metrics, r.scenario, r.trajectory.clearance_mm
    assert not r.completed and m["outcome"] == "stalled"
    assert "no progress for 5 s" in m["stop_reason"], m["stop_reason"]
    assert r.trajectory.progress[-1] < 0.7 * sc.path.length  # before the spiral, at the organ
    assert m["closest_obstacle"] == "organ" and r.trajectory.closest_obstacle[-1] == "organ"
    assert c.min() >= 1e3 * sc.d_safety - SLACK_MM
    last = c[-round(sc.stall_time / sc.dt) :]  # while it stalled
    assert np.all(np.abs(last - 1e3 * sc.d_safety) < 0.01), (last.min(), last.max())
    assert r.notes.get("clearance: close to an obstacle", 0) > 100, r.notes


# --- projection: as it comes ---------------------------------------------------------------------------


@pytest.mark.parametrize("name", OBSTACLE_SCENARIOS)
def test_projection_clearance_is_computed(name: str) -> None:
    r = run(name, "projection", None)
    m, c = r.metrics, r.trajectory.clearance_mm
    assert np.all(np.isfinite(c)) and math.isfinite(m["clearance_mm"]["min"])
    assert m["clearance_mm"]["min"] == pytest.approx(c.min())
    assert m["collision_steps"] == int(np.count_nonzero(c < 0.0))
    clearance, collisions = m["clearance_mm"]["min"], m["collision_steps"]
    print(f"{name} projection: {m['outcome']}, clearance min {clearance:.3f} mm, {collisions} collisions")


@pytest.mark.parametrize("robot", ROBOTS)
def test_fig3_the_straight_tool_on_projection_collides_or_stalls(robot: str | None) -> None:
    m = run(STRAIGHT, "projection", robot).metrics
    assert m["collision_steps"] > 0 or m["outcome"] == "stalled", m


# --- the Fig. 3 table ---------------------------------------------------------------------------------


def _runs() -> list[dict[str, Result]]:
    return [{b: run(n, b, None) for b in ANATOMY_BACKENDS} for n in ("fig3-behind-obstacle", STRAIGHT, "ucm-vessel")]


def test_the_fig3_table() -> None:
    table = anatomy_table(_runs())
    lines = table.splitlines()
    assert len(lines) == 5 and len(lines[0].split(" | ")) == 2 + len(ANATOMY_BACKENDS) * len(ANATOMY_COLUMNS)
    assert lines[0].startswith("| scenario | tool | hqp: outcome |") and "| projection: outcome |" in lines[0]
    curved, straight, vessel = (line.split(" | ") for line in lines[2:])
    assert curved[:3] == ["| fig3-behind-obstacle", "curved r 16 mm, 25 mm, 1 mm", "completed"]
    assert straight[1] == "straight 100 mm, 2.4 -> 0.5 mm" and straight[2].startswith("stalled at 16.")
    assert straight[3] in ("0.5", "0.501") and vessel[2] == "completed"  # d_safety, held
    print("\n" + table)


def test_the_docs_and_the_readme_hold_the_fig3_table(monkeypatch: pytest.MonkeyPatch, tmp_path: pathlib.Path) -> None:
    """``qpucm tables --write`` writes the Fig. 3 block (from these runs here); the page's and the README's
    tables have its header and rows (the numbers are regenerated, not tested here)."""
    from qpucm import tables
    from qpucm.cli import main

    runs = _runs()
    monkeypatch.setattr(tables, "anatomy_runs", lambda robot=None: runs)
    page = (ROOT / "docs" / REPRODUCTION_PAGE).read_text(encoding="utf-8")
    (tmp_path / REPRODUCTION_PAGE).write_text(page, encoding="utf-8")
    assert main(["tables", "--write", "--docs", str(tmp_path), "--scenario", FIG3_BLOCK]) == 0
    written = (tmp_path / REPRODUCTION_PAGE).read_text(encoding="utf-8")
    assert f"<!-- qpucm tables: {FIG3_BLOCK} -->\n{fig3_block(runs)}\n<!-- /qpucm tables: {FIG3_BLOCK} -->" in written
    header = fig3_block(runs).splitlines()[2]
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    for text in (page, readme):
        assert header in text
        for name in ("fig3-behind-obstacle", STRAIGHT, "ucm-vessel"):
            assert f"\n| {name} | " in text
