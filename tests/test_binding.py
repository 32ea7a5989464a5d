"""The ``hqp`` backend's closed form where an inequality level binds (``qpucm.hierarchy.binding``).

Where the hierarchy's point crosses rows of an inequality-only level, the default solver's direct path holds
those rows as equality rows and takes the point when the next level's multipliers say the rows bind. These
tests check it against the cascade (quadprog, which never takes it) on random hierarchies, that it steps aside
where the next level does not press on the rows, and, over a whole run past obstacles, that the tool no
longer spins at the angular bound when the clearance binds (it did, as the QP's answer, before).
"""

from __future__ import annotations

import numpy as np
import pytest

import qpucm
from qpucm.hierarchy import binding
from qpucm.hierarchy.backend import HQPBackend, _explicit, _stacked_bounds
from qpucm.hierarchy.hqp import HardConstraints
from qpucm.hierarchy.qp_daqp import closed_form_point
from qpucm.tasks import Bounds, TaskRecord

N = 7
WIDE = HardConstraints(lower=np.full(N, -1e3), upper=np.full(N, 1e3))


def _binding(records: list[TaskRecord], hard: HardConstraints) -> tuple[bool, np.ndarray]:
    """``(holds, x)``: the closed form, then the binding rows held, as the direct path runs them."""
    backend = HQPBackend()
    Gl, lo, up, ends = _stacked_bounds(records, N)
    info, x = np.empty((len(records), 5)), np.empty(N)
    args = (tuple(r.jacobian for r in records), tuple(r.target for r in records), tuple(r.damping for r in records))
    holds, _ = closed_form_point(*args, Gl, lo, up, _explicit(hard, N), backend._damping, info, x)
    assert not holds  # the rows bind: the plain closed form steps aside
    holds, _ = binding.binding_point(*args, Gl, lo, up, ends, _explicit(hard, N), backend._damping, info, x)
    return holds, x


def _floor(rng: np.random.Generator, rows: int, through: np.ndarray) -> TaskRecord:
    """An inequality-only level ``G x >= lower`` that ``through`` (the point the levels below want) crosses."""
    G = rng.standard_normal((rows, N))
    lower = G @ through + rng.uniform(0.1, 1.0, rows)
    return TaskRecord(
        "floor", np.zeros(0), np.zeros((0, N)), np.zeros(0), bounds=Bounds(G, lower, np.full(rows, np.inf))
    )


def _task(rng: np.random.Generator, rows: int, name: str) -> TaskRecord:
    return TaskRecord(name, np.zeros(rows), rng.standard_normal((rows, N)), rng.standard_normal(rows))


def _pressing(seed: int) -> list[TaskRecord]:
    """A floor of 1 or 2 rows that the point of the tasks below it crosses: the first, of 7 or 6 rows, cannot
    be met on the floor's face (8 rows over 7 variables), so it presses on the floor; then a 2-row task."""
    rng = np.random.default_rng(seed)
    rows = 1 + seed % 2
    tasks = [_task(rng, 8 - rows, "task"), _task(rng, 2, "below")]
    free = HQPBackend("quadprog").solve(tasks, WIDE).velocity
    return [_floor(rng, rows, free), *tasks]


@pytest.mark.parametrize("seed", range(30))
def test_held_rows_give_the_cascades_answer(seed: int) -> None:
    """A floor of 1 or 2 rows, then a task that presses on it, then a 2-row task: where the held point
    is taken, it is quadprog's to 1e-9 (relative) and it meets the floor; the backend's answer is quadprog's
    either way."""
    levels = _pressing(seed)
    holds, x = _binding(levels, WIDE)
    reference = HQPBackend("quadprog").solve(levels, WIDE)
    assert not reference.problem
    scale = 1.0 + float(np.linalg.norm(reference.velocity))
    if holds:
        np.testing.assert_allclose(x, reference.velocity, atol=1e-9 * scale, rtol=0.0)
        floor = levels[0].bounds
        assert floor is not None and np.all(floor.G @ x >= floor.lower - 1e-12)
    backend = HQPBackend().solve(levels, WIDE)  # whichever path it took (DAQP's: to its own tolerance)
    np.testing.assert_allclose(backend.velocity, reference.velocity, atol=1e-8 * scale, rtol=0.0)


def test_held_rows_are_taken_on_most_draws() -> None:
    """Where the task presses on the floor, its multipliers are positive for the rows it crosses, unless a
    held row is one it does not press on (then the QP answers)."""
    taken = sum(_binding(_pressing(seed), WIDE)[0] for seed in range(30))
    assert taken >= 20, taken  # 23 of 30 when written


def test_rows_the_next_level_does_not_press_on_are_left_to_the_qp() -> None:
    """The next level is met without the floor (its target is already reached at 0), and the level below it
    crosses the floor: the next level's multipliers are zero, so the held point is not certified and the QP
    path answers (it then agrees with the cascade)."""
    rng = np.random.default_rng(3)
    idle = TaskRecord("idle", np.zeros(2), rng.standard_normal((2, N)), np.zeros(2))
    below = _task(rng, 3, "below")
    free = HQPBackend("quadprog").solve([idle, below], WIDE).velocity
    levels = [_floor(rng, 1, free), idle, below]
    holds, _ = _binding(levels, WIDE)
    assert not holds
    reference = HQPBackend("quadprog").solve(levels, WIDE)
    np.testing.assert_allclose(HQPBackend().solve(levels, WIDE).velocity, reference.velocity, atol=1e-8, rtol=0.0)


def _behind_obstacles() -> qpucm.Scenario:
    """The speed benchmark's anatomy case: paper-ucm-murocs with three obstacles by the path and an
    8-capsule curved tool, where the clearance binds for about 60 steps."""
    base = qpucm.scenarios.load("paper-ucm-murocs")
    tool = qpucm.CurvedTool(0.025, 0.025)
    obstacles = (
        qpucm.obstacles.Capsule(1e-3, (-0.01, 0.008, 0.004), (0.01, 0.008, 0.004), name="vessel"),
        qpucm.obstacles.Sphere(2e-3, (0.006, 0.012, -0.004), name="nodule"),
        qpucm.obstacles.Box((0.012, 0.002, 0.012), (0.0, 0.018, 0.0), name="membrane"),
    )
    return base.replace(tool=tool, start=qpucm.aligned_start(tool, base.incision), obstacles=obstacles)


@pytest.mark.parametrize("robot", [None, "panda"])
def test_a_binding_clearance_does_not_spin_the_tool(robot: str | None) -> None:
    """Before: where the clearance bound the path following (its tip motion nearly along the obstacle's
    normal), the QP met the last few micrometres per second of path error by turning the tool at its angular
    bound (1 rad/s, on 24 steps; 18 of them 'degraded' when DAQP failed a level). Now the held rows make
    that level near-singular, and it is damped: no step turns faster than 0.5 rad/s (0.24-0.29 when written),
    none degrades, and
    the clearance keeps d_safety."""
    sc = _behind_obstacles()
    r = qpucm.simulate(sc, backend="hqp", robot=robot)
    assert r.completed, r.notes
    fastest = float(np.max(np.linalg.norm(r.trajectory.twist[:, 3:], axis=1)))
    assert fastest < 0.5, fastest
    statuses = set(r.trajectory.status.tolist())
    assert "degraded" not in statuses and "failed" not in statuses, statuses
    assert any("path_following: damped" in note for note in r.notes), r.notes  # the held rows did bind
    assert float(np.nanmin(r.trajectory.clearance_mm)) >= 1e3 * sc.d_safety - 1e-3
