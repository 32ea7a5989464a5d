"""Inequality rows inside a priority level: closed-form answers, the rule for the levels below,
parity of the solver paths, DAQP's direct path, validation."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

import qpucm.hierarchy.qp_daqp as qp_daqp
from qpucm.errors import InvalidArgumentError
from qpucm.hierarchy.hierarchical_qp import HierarchicalQP
from qpucm.hierarchy.hqp import SOLVERS, HardConstraints, HQPResult, Level, solver_names

INF = np.inf

TOLERANCE = {  # absolute, on x, for the closed-form problems (unit-sized answers)
    "daqp-hierarchical": 1e-8,
    "proxqp": 1e-8,
    "osqp": 1e-8,
    "daqp": 1e-8,
    "quadprog": 1e-8,
    **{s: 1e-8 for s in solver_names() if s not in SOLVERS},  # qpsolvers:NAME
}


def _ok(res: HQPResult) -> np.ndarray:
    assert res.status == "ok", res.message
    return res.x


def _eq(name: str, J: list[list[float]], t: list[float], weight: float = 1.0, damping: float = 0.0) -> Level:
    return Level(name, np.array(J, dtype=float), np.array(t, dtype=float), weight, damping)


def _ineq(
    name: str, G: list[list[float]], lower: list[float], upper: list[float], weight: float = 1.0, damping: float = 0.0
) -> Level:
    n = len(G[0])
    return Level(name, np.zeros((0, n)), np.zeros(0), weight, damping, np.array(G, dtype=float), lower, upper)


def _e(n: int, *idx: int) -> list[float]:
    """The row with ones at ``idx``."""
    row = [0.0] * n
    for i in idx:
        row[i] = 1.0
    return row


def _golden() -> dict[str, tuple[list[Level], HardConstraints | None, np.ndarray]]:
    """Problems with a closed-form answer: ``(levels, hard, x)``."""
    a = np.array([1.0, 2.0, -2.0, 0.0])
    w, mu = 0.6, 0.3
    return {
        # a'x >= 3: the min-norm point of the half-space, 3 a / ||a||^2
        "feasible inequality-only level": (
            [Level("half", np.zeros((0, 4)), np.zeros(0), G=a[None], lower=[3.0])],
            None,
            3.0 * a / (a @ a),
        ),
        # x0 + x1 = 2 above x0 <= 0, x1 <= 0: least violation x0 = x1 = 1
        "infeasible under a higher equality level": (
            [_eq("sum", [_e(4, 0, 1)], [2.0]), _ineq("nonpositive", [_e(4, 0), _e(4, 1)], [-INF, -INF], [0.0, 0.0])],
            None,
            np.array([1.0, 1.0, 0.0, 0.0]),
        ),
        # x0 = 1 against x0 <= 0 in one level: x0 = 1/2; x1 >= 2 met; weight cancels
        "equality and inequality rows in one level": (
            [
                Level(
                    "both",
                    np.array([_e(4, 0)]),
                    np.array([1.0]),
                    0.4,
                    0.0,
                    np.array([_e(4, 0), _e(4, 1)]),
                    [-INF, 2.0],
                    [0.0, INF],
                )  # fmt: skip
            ],
            None,
            np.array([0.5, 2.0, 0.0, 0.0]),
        ),
        # the same level damped (the last one): w^2 (x0 - 1)^2 + w^2 x0^2 + mu^2 x0^2, x1 alike
        "equality and inequality rows in one damped level": (
            [
                Level(
                    "both",
                    np.array([_e(4, 0)]),
                    np.array([1.0]),
                    w,
                    mu,
                    np.array([_e(4, 0), _e(4, 1)]),
                    [-INF, 2.0],
                    [0.0, INF],
                )  # fmt: skip
            ],
            None,
            np.array([w**2 / (2 * w**2 + mu**2), 2.0 * w**2 / (w**2 + mu**2), 0.0, 0.0]),
        ),
        # x0 <= 1 above x0 = 3, x1 = 3: the equality level meets x0 only as far as allowed
        "an inequality level cuts an equality level off": (
            [_ineq("cap", [_e(4, 0)], [-INF], [1.0]), _eq("target", [_e(4, 0), _e(4, 1)], [3.0, 3.0])],
            None,
            np.array([1.0, 3.0, 0.0, 0.0]),
        ),
        # x0 + x1 <= 0.5, x2 >= 1, a free row on x3; then x = (1, 1, 0, 2): the projection
        "one-sided and free rows": (
            [
                _ineq("rows", [_e(4, 0, 1), _e(4, 2), _e(4, 3)], [-INF, 1.0, -INF], [0.5, INF, INF]),
                _eq("target", np.eye(4).tolist(), [1.0, 1.0, 0.0, 2.0]),
            ],
            None,
            np.array([0.25, 0.25, 1.0, 2.0]),
        ),
        # -0.5 <= x0 - x1 <= 0.5 and x2 = 1 (lower = upper) with x1 <= 0.2 (hard), then x0 = 2
        "two-sided rows and the box": (
            [_ineq("band", [[1.0, -1.0, 0.0], _e(3, 2)], [-0.5, 1.0], [0.5, 1.0]), _eq("x0", [_e(3, 0)], [2.0])],
            HardConstraints(np.full(3, -10.0), np.array([10.0, 0.2, 10.0])),
            np.array([0.7, 0.2, 1.0]),
        ),
    }


GOLDEN = _golden()


@pytest.mark.parametrize("case", sorted(GOLDEN))
@pytest.mark.parametrize("solver", solver_names())
def test_closed_form_answers(solver: str, case: str) -> None:
    levels, hard, expected = GOLDEN[case]
    x = _ok(HierarchicalQP(solver).solve(levels, hard))
    np.testing.assert_allclose(x, expected, atol=TOLERANCE[solver], rtol=0.0)


def _violation(level: Level, x: np.ndarray) -> np.ndarray:
    """``s``: how far each inequality row of ``level`` is outside its bounds at ``x`` (signed)."""
    v = level.inequalities @ x
    lower, upper = level.bounds
    return np.clip(v, lower, upper) - v


@pytest.mark.parametrize("solver", solver_names())
def test_a_lower_level_cannot_undo_a_met_row_nor_worsen_a_violated_one(solver: str) -> None:
    """Level 2 (undamped) violates x0 + x1 <= 0 and x1 >= 0 under x0 = 1 (least violation at
    x1 = -1/2) and meets x2 <= 1; level 3 asks for x1 = 5 and x2 = 3: neither may move."""
    n = 5
    levels = [
        _eq("x0", [_e(n, 0)], [1.0]),
        _ineq("rows", [_e(n, 0, 1), _e(n, 1), _e(n, 2)], [-INF, 0.0, -INF], [0.0, INF, 1.0]),
        _eq("pull", [_e(n, 1), _e(n, 2)], [5.0, 3.0]),
    ]
    x = _ok(HierarchicalQP(solver).solve(levels))
    np.testing.assert_allclose(x, [1.0, -0.5, 1.0, 0.0, 0.0], atol=TOLERANCE[solver])
    np.testing.assert_allclose(_violation(levels[1], x), [-0.5, 0.5, 0.0], atol=TOLERANCE[solver])


@pytest.mark.parametrize("solver", solver_names())
def test_below_a_damped_level_a_violation_may_shrink_but_not_grow(solver: str) -> None:
    """Level 2 (damped, cut in DAQP's path) leaves x0 + x1 <= 0 violated by mu^2 / (1 + mu^2)
    under x0 = 1; level 3 may reduce the violation (x1 = -5: the row is met), not increase it
    (x1 = 5: x1 stays at level 2's -1 / (1 + mu^2))."""
    n, mu = 4, 0.5
    top = [_eq("x0", [_e(n, 0)], [1.0]), _ineq("row", [_e(n, 0, 1)], [-INF], [0.0], 1.0, mu)]
    reached = -1.0 / (1.0 + mu**2)
    qp = HierarchicalQP(solver)
    for target, x1 in ((-5.0, -5.0), (5.0, reached)):
        x = _ok(qp.solve([*top, _eq("pull", [_e(n, 1)], [target])]))
        np.testing.assert_allclose(x, [1.0, x1, 0.0, 0.0], atol=TOLERANCE[solver], err_msg=f"x1 = {target}")


def _random_level(rng: np.random.Generator, name: str, n: int) -> Level:
    """0-3 equality and 0-3 inequality rows (at least one row; one-sided, two-sided or pinned
    bounds), weight 1 or in [0.3, 1], damped with probability 0.3."""
    m = int(rng.integers(0, 4))
    k = int(rng.integers(0 if m else 1, 4))
    weight = float(rng.uniform(0.3, 1.0)) if rng.random() < 0.5 else 1.0
    damping = float(rng.uniform(0.05, 0.3)) if rng.random() < 0.3 else 0.0
    centre = rng.normal(size=k)
    kind = rng.integers(0, 4, size=k)  # upper only, lower only, two-sided, lower = upper
    lower = np.select([kind == 0, kind == 1, kind == 2], [-INF, centre, centre - 0.3], centre)
    upper = np.select([kind == 0, kind == 1, kind == 2], [centre, INF, centre + 0.3], centre)
    return Level(
        name, rng.normal(size=(m, n)), rng.normal(size=m), weight, damping, rng.normal(size=(k, n)), lower, upper
    )


def _random_stacks(seed: int, count: int) -> list[tuple[list[Level], HardConstraints]]:
    """Stacks of 2-4 levels over 6-9 variables under a box |x| <= b, b in [0.5, 2] (often active)."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(count):
        n = int(rng.integers(6, 10))
        levels = [_random_level(rng, f"l{i}", n) for i in range(int(rng.integers(2, 5)))]
        b = float(rng.uniform(0.5, 2.0))
        out.append((levels, HardConstraints(np.full(n, -b), np.full(n, b))))
    return out


STACKS = _random_stacks(7, 80)


def _measures(levels: list[Level], x: np.ndarray) -> list[np.ndarray]:
    """Per level, its residuals ``J x - t`` and its violations."""
    return [np.concatenate((lv.J @ x - lv.target, _violation(lv, x))) for lv in levels]


def test_daqp_hierarchical_and_the_proxqp_cascade_agree_on_random_stacks() -> None:
    """Residuals, violations and ``x`` (unique: the last level is min ||x||) agree to 1e-6
    relative. A draw the cascade cannot solve (a damped level pinning x at a vertex of the box:
    round-off makes the set left empty for its solvers) is counted, and must stay rare."""
    daqp, proxqp = HierarchicalQP("daqp-hierarchical"), HierarchicalQP("proxqp")
    compared = cascade_failed = cut = violated = 0
    for levels, hard in STACKS:
        a = daqp.solve(levels, hard)
        assert a.ok, a.message
        b = proxqp.solve(levels, hard)
        if not b.ok:
            cascade_failed += 1
            continue
        for lv, ma, mb in zip(levels, _measures(levels, a.x), _measures(levels, b.x), strict=True):
            scale = 1.0 + np.linalg.norm(lv.target) + np.linalg.norm(mb)
            assert np.linalg.norm(ma - mb) <= 1e-6 * scale, (lv.name, ma, mb)
        assert np.linalg.norm(a.x - b.x) <= 1e-6 * (1.0 + np.linalg.norm(b.x))
        compared += 1
        cut += any(lv.damping > 0.0 for lv in levels[:-1])
        violated += any(np.abs(_violation(lv, a.x)).max(initial=0.0) > 1e-3 for lv in levels)
    assert cascade_failed <= 3 and cut >= 20 and violated >= 20, (cascade_failed, cut, violated)


def test_the_direct_daqp_path_gives_the_full_paths_answer_with_inequality_rows() -> None:
    """:class:`DirectSolve` (given the levels taking part) against :class:`DaqpHierarchical`, one
    solver each across all stacks (warm starts); the direct path may hand over (None) only where
    the full path needed its retries."""
    full, direct = HierarchicalQP("daqp-hierarchical"), qp_daqp.DirectSolve()
    handed_over = 0
    for levels, hard in STACKS:
        res = full.solve(levels, hard)
        assert res.ok, res.message
        n = levels[0].J.shape[1]
        b = float(np.max(hard.upper))  # type: ignore[arg-type]
        x = direct.solve(n, levels, (np.full(n, -b), np.full(n, b), np.zeros((0, n)), np.zeros(0), np.zeros(0)))
        if x is None:
            handed_over += 1
            continue
        np.testing.assert_allclose(x, res.x, atol=1e-9, rtol=0.0)
    assert handed_over <= 8, handed_over


@pytest.mark.parametrize("solver", solver_names())
def test_a_level_whose_inequality_rows_change_in_number_gets_a_workspace_of_its_size(solver: str) -> None:
    """One solver, the same level indices with 1, 3, 0, 2 and 3 inequality rows (then 0, 2, 1, 1, 2)
    in turn: each answer is a fresh solver's."""
    rng = np.random.default_rng(11)
    qp = HierarchicalQP(solver)
    n = 6
    hard = HardConstraints(np.full(n, -2.0), np.full(n, 2.0))
    for k in (1, 3, 0, 2, 3):
        G = rng.normal(size=(k, n)) if k else np.zeros((0, n))
        levels = [
            Level("a", rng.normal(size=(2, n)), rng.normal(size=2), G=G, lower=np.full(k, -0.2), upper=np.full(k, 0.2)),
            Level("b", rng.normal(size=(3, n)), rng.normal(size=3), G=G[1:], lower=np.full(k - 1, 0.5) if k else None),
        ]
        x, fresh = _ok(qp.solve(levels, hard)), _ok(HierarchicalQP(solver).solve(levels, hard))
        np.testing.assert_allclose(x, fresh, atol=1e-7 * max(1.0, float(np.abs(fresh).max())), err_msg=str(k))


def test_levels_without_rows_or_weight_are_skipped() -> None:
    n = 4
    rows = [Level("empty", np.zeros((0, n)), np.zeros(0)), _ineq("off", [_e(n, 0)], [1.0], [INF], weight=0.0)]
    assert all(lv.skipped for lv in rows)
    assert not _ineq("on", [_e(n, 0)], [1.0], [INF]).skipped
    x = _ok(HierarchicalQP().solve([*rows, _eq("x1", [_e(n, 1)], [2.0])]))
    np.testing.assert_allclose(x, [0.0, 2.0, 0.0, 0.0], atol=1e-9)


BAD: dict[str, tuple[Callable[[], Level], str]] = {
    "G not finite": (lambda: Level("a", np.ones((1, 3)), [1.0], G=[[np.inf, 0, 0]]), r"level 'a': G"),
    "G of other columns": (lambda: Level("a", np.ones((1, 3)), [1.0], G=np.ones((1, 4))), r"level 'a': G"),
    "G not 2-D": (lambda: Level("a", np.ones((1, 3)), [1.0], G=np.ones(3)), r"level 'a': G"),
    "lower with NaN": (lambda: Level("a", np.ones((1, 3)), [1.0], G=np.ones((1, 3)), lower=[np.nan]), "lower"),
    "upper of other size": (lambda: Level("a", np.ones((1, 3)), [1.0], G=np.ones((1, 3)), upper=[1.0, 2.0]), "upper"),
    "lower above upper": (
        lambda: Level("a", np.ones((1, 3)), [1.0], G=np.ones((2, 3)), lower=[0.0, 2.0], upper=[1.0, 1.0]),
        r"level 'a': lower: expected <= upper \(1\) on row 1",
    ),
    "bounds without G": (lambda: Level("a", np.ones((1, 3)), [1.0], lower=[0.0]), r"level 'a': G"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_invalid_inequality_rows_raise_naming_the_argument(case: str) -> None:
    make, match = BAD[case]
    with pytest.raises(InvalidArgumentError, match=match):
        make()


def test_absent_bounds_are_open_and_checked_by_caller_skips_the_checks() -> None:
    level = Level("a", np.zeros((0, 3)), np.zeros(0), G=np.ones((2, 3)), upper=[1.0, 2.0])
    np.testing.assert_array_equal(level.bounds[0], [-INF, -INF])
    plain = Level.checked_by_caller("b", np.ones((1, 3)), np.ones(1), 1.0, 0.0)
    assert plain.inequalities.shape == (0, 3) and not plain.skipped
    G = np.ones((1, 3))
    fast = Level.checked_by_caller("c", np.zeros((0, 3)), np.zeros(0), 1.0, 0.0, G, None, np.ones(1))
    assert fast.inequalities is G and fast.bounds[0][0] == -INF and not fast.skipped
