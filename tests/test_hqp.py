"""The hierarchical QP: its definition, parity with the projection form, limits, failures."""

from __future__ import annotations

import importlib
from collections.abc import Callable

import numpy as np
import pytest

import qpucm.hierarchy.level_solvers as level_solvers
import qpucm.hierarchy.qp_cascade as qp_cascade
import qpucm.hierarchy.qp_daqp as qp_daqp
from qpucm.errors import InvalidArgumentError, UnknownNameError
from qpucm.hierarchy import Damping, ProjectionHierarchy
from qpucm.hierarchy.hierarchical_qp import HierarchicalQP
from qpucm.hierarchy.hqp import HardConstraints, HQPResult, Level, solver_names
from qpucm.tasks import TaskRecord

PLAIN = Damping(rcond=1e-12, threshold=0.0, max_damping=0.0)
ALL = solver_names()  # the native solvers, then every qpsolvers:NAME installed
CASCADE = [s for s in ALL if s != "daqp-hierarchical"]

# (rows, weight, damping) per level; damping only on the last level, where both definitions agree
SPECS = [
    ((2, 1.0, 0.0), (3, 1.0, 0.0)),
    ((3, 1.0, 0.0), (3, 1.0, 0.0)),
    ((2, 1.0, 0.0), (4, 1.0, 0.0)),
    ((2, 1.0, 0.0), (3, 0.4, 1e-2)),
    ((2, 0.0, 0.0), (3, 1.0, 0.0)),
    ((1, 1.0, 0.0), (2, 1.0, 0.0), (2, 1.0, 0.0)),
]


def _records(levels: list[Level]) -> list[TaskRecord]:
    return [
        TaskRecord(lv.name, np.zeros(lv.target.shape), lv.J, lv.target, damping=lv.damping, weight=lv.weight)
        for lv in levels
    ]


def _exact(levels: list[Level], n: int) -> np.ndarray:
    """The projection backend's exact successive form (the reference)."""
    return ProjectionHierarchy("exact", PLAIN).solve(_records(levels), n).velocity


def _well_posed(levels: list[Level], n: int) -> bool:
    """Each level keeps singular values >= 0.1 in what the levels above leave (no near-singular draw)."""
    P = np.eye(n)
    for lv in levels:
        if lv.weight == 0.0:
            continue
        s = np.linalg.svd(lv.J @ P, compute_uv=False)
        if s[s > 1e-9].min(initial=np.inf) < 0.1:
            return False
        P = P - np.linalg.pinv(lv.J @ P, rcond=1e-9) @ (lv.J @ P)
    return True


def _random_levels(rng: np.random.Generator, n: int, spec: tuple[tuple[int, float, float], ...]) -> list[Level]:
    while True:
        levels = [
            Level(f"task{i}", rng.normal(size=(m, n)), rng.normal(size=m), w, mu) for i, (m, w, mu) in enumerate(spec)
        ]
        if _well_posed(levels, n):
            return levels


def _parity_problems() -> list[tuple[int, list[Level]]]:
    rng = np.random.default_rng(2024)
    return [(6 + i % 2, _random_levels(rng, 6 + i % 2, SPECS[i % len(SPECS)])) for i in range(50)]


PARITY = _parity_problems()


def _ok(res: HQPResult) -> np.ndarray:
    assert res.status == "ok", res.message
    assert res.message == ""
    return res.x


def test_unknown_solver_lists_the_valid_ones() -> None:
    with pytest.raises(UnknownNameError) as err:
        HierarchicalQP("cplex")
    assert err.value.valid == list(ALL)
    for name in ALL:
        assert repr(name) in str(err.value)


@pytest.mark.parametrize(
    "solver,module,package",
    [
        ("proxqp", "proxsuite", "proxsuite"),
        ("daqp", "daqp", "daqp"),
        ("osqp", "osqp", "osqp"),
        ("quadprog", "quadprog", "quadprog"),
    ],
)
def test_a_missing_package_says_how_to_install_it(
    monkeypatch: pytest.MonkeyPatch, solver: str, module: str, package: str
) -> None:
    real = importlib.import_module

    def fake(name: str, *args: object) -> object:
        if name == module:
            raise ImportError(name)
        return real(name, *args)  # type: ignore[arg-type]

    monkeypatch.setattr(importlib, "import_module", fake)
    with pytest.raises(InvalidArgumentError, match=f"pip install {package}"):
        HierarchicalQP(solver)


@pytest.mark.parametrize("solver", ALL)
def test_parity_with_the_exact_projection_form_when_no_limit_is_active(solver: str) -> None:
    qp = HierarchicalQP(solver)
    for n, levels in PARITY:
        v = _exact(levels, n)
        assert np.abs(v).max() < 10.0  # the box below is not active
        x = _ok(qp.solve(levels, HardConstraints(np.full(n, -100.0), np.full(n, 100.0))))
        assert np.linalg.norm(x - v) <= 1e-6 * np.linalg.norm(v), (solver, [lv.J.shape for lv in levels])


@pytest.mark.parametrize("solver", CASCADE)
def test_a_level_whose_size_changes_gets_a_workspace_of_its_size(solver: str) -> None:
    """Problems of 6 and 7 variables in turn through one solver: each answer is a fresh solver's
    (a warm start of the wrong size once made OSQP read past its end: random failures)."""
    qp = HierarchicalQP(solver)
    for n, levels in PARITY[:8]:
        hard = HardConstraints(np.full(n, -100.0), np.full(n, 100.0))
        x, fresh = _ok(qp.solve(levels, hard)), _ok(HierarchicalQP(solver).solve(levels, hard))
        np.testing.assert_allclose(x, fresh, atol=1e-7 * max(1.0, float(np.abs(fresh).max())))


def _box_problem(rng: np.random.Generator, n: int = 6) -> tuple[list[Level], HardConstraints]:
    """Level 1 (2 rows) feasible inside the box |x| <= 0.3; level 2 (3 rows) is not."""
    J1 = rng.normal(size=(2, n))
    t1 = J1 @ rng.uniform(-0.15, 0.15, size=n)
    levels = [Level("top", J1, t1), Level("second", rng.normal(size=(3, n)), 3.0 * rng.normal(size=3))]
    return levels, HardConstraints(np.full(n, -0.3), np.full(n, 0.3))


@pytest.mark.parametrize("solver", ALL)
def test_an_active_box_keeps_the_top_level_and_gives_the_next_only_what_is_left(solver: str) -> None:
    rng = np.random.default_rng(5)
    qp = HierarchicalQP(solver)
    for _ in range(8):
        levels, hard = _box_problem(rng)
        (J1, t1), (J2, t2) = ((lv.J, lv.target) for lv in levels)
        x = _ok(qp.solve(levels, hard))
        np.testing.assert_allclose(J1 @ x, t1, atol=1e-8)
        assert np.all(x >= -0.3 - 1e-9) and np.all(x <= 0.3 + 1e-9)
        assert np.isclose(np.abs(x).max(), 0.3, atol=1e-8)  # the box binds
        # brute force: no feasible point keeping level 1 does better on level 2
        N = np.linalg.svd(J1)[2][2:].T  # null space of J1
        best = np.linalg.norm(J2 @ x - t2)
        for scale in (1e-3, 1e-2, 1e-1):
            steps = x + scale * rng.normal(size=(4000, N.shape[1])) @ N.T
            inside = steps[np.all(np.abs(steps) <= 0.3, axis=1)]
            assert inside.shape[0] > 0
            assert np.linalg.norm(inside @ J2.T - t2, axis=1).min() >= best - 1e-9


@pytest.mark.parametrize("solver", ALL)
def test_box_and_inequality_rows_are_respected_when_active(solver: str) -> None:
    rng = np.random.default_rng(8)
    qp = HierarchicalQP(solver)
    for _ in range(5):
        n = 7
        levels = [
            Level("a", rng.normal(size=(2, n)), rng.normal(size=2)),
            Level("b", rng.normal(size=(3, n)), rng.normal(size=3)),
        ]
        free = _ok(qp.solve(levels, HardConstraints()))
        bound = 0.5 * np.abs(free).max()
        G = rng.normal(size=(2, n))
        G *= np.sign(G @ free)[:, None]
        g_upper = 0.5 * G @ free  # both rows cut the unconstrained solution off; x = free / 2 is feasible
        hard = HardConstraints(np.full(n, -bound), np.full(n, bound), G, g_upper, np.full(2, -10.0))
        x = _ok(qp.solve(levels, hard))
        assert np.all(x >= -bound - 1e-9) and np.all(x <= bound + 1e-9)
        assert np.all(G @ x <= g_upper + 1e-9) and np.all(G @ x >= -10.0 - 1e-9)
        active = np.sum(np.isclose(np.abs(x), bound, atol=1e-8)) + np.sum(np.isclose(G @ x, g_upper, atol=1e-8))
        assert active >= 1
        assert np.linalg.norm(x - free) > 1e-2


@pytest.mark.parametrize("solver", ALL)
def test_the_last_level_takes_the_minimum_norm_point_of_what_is_left(solver: str) -> None:
    n = 6
    levels = [Level("x0", np.eye(n)[:1], np.array([1.0])), Level("off", np.eye(n)[1:2], np.array([5.0]), 0.0)]
    hard = HardConstraints(np.r_[-np.inf, 0.3, np.full(n - 2, -np.inf)], np.full(n, np.inf))
    x = _ok(HierarchicalQP(solver).solve(levels, hard))
    np.testing.assert_allclose(x, np.r_[1.0, 0.3, np.zeros(n - 2)], atol=1e-8)


def test_a_damped_level_above_others_keeps_what_it_reached_for_every_solver() -> None:
    """The QP's definition (not the projection's ``P - A^# A``): J_1 x stays at level 1's damped optimum."""
    rng = np.random.default_rng(13)
    n = 6
    J1, t1 = rng.normal(size=(3, n)), rng.normal(size=3)
    levels = [Level("damped", J1, t1, 0.5, 0.3), Level("next", rng.normal(size=(2, n)), rng.normal(size=2))]
    ratio2 = (0.3 / 0.5) ** 2
    x1 = np.linalg.solve(J1.T @ J1 + ratio2 * np.eye(n), J1.T @ t1)  # level 1 alone
    xs = {s: _ok(HierarchicalQP(s).solve(levels, HardConstraints(np.full(n, -50.0), np.full(n, 50.0)))) for s in ALL}
    for s, x in xs.items():
        np.testing.assert_allclose(J1 @ x, J1 @ x1, atol=1e-7, err_msg=s)
        np.testing.assert_allclose(x, xs["daqp-hierarchical"], atol=1e-6, err_msg=s)
    v = _exact(levels, n)
    assert np.linalg.norm(J1 @ v - J1 @ x1) > 1e-3  # where the projection form parts from it


def test_the_direct_daqp_path_gives_the_full_paths_answer() -> None:
    """The controller's fast path (:class:`DirectSolve`) against :class:`HierarchicalQP`: damped levels
    in the middle and last, active boxes and rows, repeated (warm-started) calls."""
    rng = np.random.default_rng(21)
    full, direct = HierarchicalQP("daqp-hierarchical"), qp_daqp.DirectSolve()
    cut_somewhere = failed = handed_over = 0
    for trial in range(60):
        n = 6 + trial % 2
        specs = [(2, 1.0, 0.0), (2, 0.7, 0.2 * (trial % 3 == 0)), (2, 1.0, 0.05 * (trial % 2)), (1, 1.0, 0.0)]
        levels = [
            Level(f"l{i}", rng.normal(size=(m, n)), rng.normal(size=m), w, mu) for i, (m, w, mu) in enumerate(specs)
        ]
        cut_somewhere += any(lv.damping > 0.0 for lv in levels[:-1])
        G = rng.normal(size=(2, n))
        hard = HardConstraints(np.full(n, -1.0), np.full(n, 1.0), G, np.full(2, 0.8), np.full(2, -0.8))
        res = full.solve(levels, hard)
        x = direct.solve(n, levels, (hard.lower, hard.upper, G, hard.g_lower, hard.g_upper))
        if res.status != "ok":  # DAQP failed on the same first attempt: the direct path hands over
            assert x is None, res.message
            failed += 1
            continue
        if x is None:  # the full path needed its retry after a cut (qp_daqp's module docstring)
            handed_over += 1
            continue
        np.testing.assert_allclose(x, res.x, atol=1e-9, rtol=0.0)
    assert cut_somewhere > 20 and failed < 10 and handed_over <= 6, (cut_somewhere, failed, handed_over)


def test_a_level_in_the_null_space_of_the_levels_above_is_the_same_qp() -> None:
    """``x = x0 + N z`` (OSQP's reduced levels): every ``z`` meets ``E x = d``; objective and rows agree."""
    rng = np.random.default_rng(17)
    for n, r, k in ((7, 5, 6), (6, 3, 0), (6, 5, 2)):
        E = np.linalg.qr(rng.normal(size=(n, r)))[0].T  # orthonormal rows
        A = rng.normal(size=(n, n))
        qp = qp_cascade.LevelQP(
            A.T @ A, rng.normal(size=n), E, rng.normal(size=r), -np.ones(n), np.ones(n),
            rng.normal(size=(k, n)), -np.ones(k), np.ones(k),
        )  # fmt: skip
        x0, N, qp_z = level_solvers.in_null_space(qp)
        assert N.shape == (n, n - r) and qp_z.E.shape == (0, n - r)
        np.testing.assert_allclose(N.T @ N, np.eye(n - r), atol=1e-12)
        np.testing.assert_allclose(E @ N, 0.0, atol=1e-12)
        for _ in range(5):
            z = rng.normal(size=n - r)
            x = x0 + N @ z
            np.testing.assert_allclose(E @ x, qp.d, atol=1e-12)
            rows = np.concatenate((x, qp.G @ x))
            np.testing.assert_allclose(qp_z.G @ z, rows - np.concatenate((x0, qp.G @ x0)), atol=1e-12)
            np.testing.assert_allclose(qp_z.g_upper - qp_z.G @ z, np.r_[qp.upper, qp.g_upper] - rows, atol=1e-12)
            # same objective up to a constant
            full = 0.5 * x @ qp.H @ x + qp.f @ x - (0.5 * x0 @ qp.H @ x0 + qp.f @ x0)
            np.testing.assert_allclose(0.5 * z @ qp_z.H @ z + qp_z.f @ z, full, rtol=1e-10, atol=1e-12)


INFEASIBLE = {
    "lower > upper": HardConstraints(np.r_[1.0, -np.ones(5)], np.r_[0.0, np.ones(5)]),
    "rows against the box": HardConstraints(-np.ones(6), np.ones(6), np.ones((1, 6)), None, np.array([10.0])),
}
EXIT_CODES = {
    "daqp-hierarchical": "INFEASIBLE",
    "proxqp": "PROXQP_",
    "osqp": "infeasible",
    "daqp": "INFEASIBLE",
    "quadprog": "found=False",
    **{s: "found=False" for s in ALL if s.startswith("qpsolvers:")},
}


@pytest.mark.parametrize("case", sorted(INFEASIBLE))
@pytest.mark.parametrize("solver", ALL)
def test_infeasible_hard_constraints_give_a_finite_x_and_the_exit_code(solver: str, case: str) -> None:
    rng = np.random.default_rng(3)
    levels = [
        Level("a", rng.normal(size=(2, 6)), rng.normal(size=2)),
        Level("b", rng.normal(size=(3, 6)), rng.normal(size=3)),
    ]
    res = HierarchicalQP(solver).solve(levels, INFEASIBLE[case])
    assert res.status in ("infeasible", "failed")
    assert np.all(np.isfinite(res.x)) and np.all(res.x == 0.0)
    assert res.levels_solved == 0
    assert res.message.startswith(solver + " level ")
    assert "exit " in res.message and EXIT_CODES[solver] in res.message


class _FailAt:
    """A level solver that fails at one level and defers to the real one elsewhere."""

    def __init__(self, inner: qp_cascade.LevelSolver, key: int) -> None:
        self.inner, self.key = inner, key

    def __call__(self, key: int, qp: qp_cascade.LevelQP) -> qp_cascade.Outcome:
        if key == self.key:
            return qp_cascade.Outcome(None, "failed", "MAX_ITER_REACHED")
        return self.inner(key, qp)

    def forget(self, key: int) -> bool:
        return self.inner.forget(key)


@pytest.mark.parametrize("solver", CASCADE)
def test_a_failing_lower_level_returns_the_level_above(monkeypatch: pytest.MonkeyPatch, solver: str) -> None:
    rng = np.random.default_rng(4)
    levels = [
        Level("rcm", rng.normal(size=(2, 6)), rng.normal(size=2)),
        Level("path_following", rng.normal(size=(3, 6)), rng.normal(size=3)),
    ]
    hard = HardConstraints(np.full(6, -100.0), np.full(6, 100.0))
    make = qp_cascade.level_solver
    monkeypatch.setattr(qp_cascade, "level_solver", lambda name: _FailAt(make(name), 1))
    res = HierarchicalQP(solver).solve(levels, hard)
    assert res.status == "failed" and res.levels_solved == 1
    assert res.message == f"{solver} level 2 (path_following): exit MAX_ITER_REACHED"
    np.testing.assert_allclose(levels[0].J @ res.x, levels[0].target, atol=1e-7)  # level 1's solution


def test_daqp_hierarchical_names_the_level_that_failed(monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(4)
    levels = [
        Level("rcm", rng.normal(size=(2, 6)), rng.normal(size=2)),
        Level("path_following", rng.normal(size=(3, 6)), rng.normal(size=3)),
    ]
    hard = HardConstraints(np.full(6, -100.0), np.full(6, 100.0))
    real: Callable[..., tuple[int, np.ndarray | None]] = qp_daqp.Workspace.solve

    def failing(self: qp_daqp.Workspace, stack: qp_daqp.DaqpProblem) -> tuple[int, np.ndarray | None]:
        flag, x = real(self, stack)
        return (qp_daqp.LEVEL_FAILED, x) if len(stack.break_points) > 2 else (flag, x)  # two task levels or more

    monkeypatch.setattr(qp_daqp.Workspace, "solve", failing)
    res = HierarchicalQP("daqp-hierarchical").solve(levels, hard)
    assert res.status == "failed" and res.levels_solved == 1
    assert res.message.startswith("daqp-hierarchical level 2 (path_following): exit 3 ")
    np.testing.assert_allclose(levels[0].J @ res.x, levels[0].target, atol=1e-7)  # level 1's solution


@pytest.mark.parametrize("solver", ALL)
def test_repeated_solves_give_what_a_fresh_solver_gives(solver: str) -> None:
    rng = np.random.default_rng(21)
    levels, hard = _box_problem(rng)
    warm = HierarchicalQP(solver)
    for step in range(15):  # a control loop: the data drift, the box binds on some steps
        levels = [Level(lv.name, lv.J + 0.02 * rng.normal(size=lv.J.shape), lv.target, lv.weight) for lv in levels]
        box = hard if step % 2 else HardConstraints(np.full(6, -100.0), np.full(6, 100.0))
        a = _ok(warm.solve(levels, box))
        b = _ok(HierarchicalQP(solver).solve(levels, box))
        np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-8)
    again = _ok(warm.solve(levels, box))
    np.testing.assert_allclose(again, b, rtol=1e-6, atol=1e-8)


def test_inputs_of_the_wrong_shape_raise() -> None:
    with pytest.raises(InvalidArgumentError, match="weight"):
        Level("a", np.ones((1, 6)), np.ones(1), weight=1.5)
    with pytest.raises(InvalidArgumentError, match="target"):
        Level("a", np.ones((2, 6)), np.ones(3))
    with pytest.raises(InvalidArgumentError, match="J"):
        Level("a", np.full((1, 6), np.nan), np.ones(1))
    qp = HierarchicalQP("daqp")
    with pytest.raises(InvalidArgumentError, match="lower"):
        qp.solve([Level("a", np.ones((1, 6)), np.ones(1))], HardConstraints(np.zeros(5)))
    with pytest.raises(InvalidArgumentError, match="columns"):
        qp.solve([Level("a", np.ones((1, 6)), np.ones(1)), Level("b", np.ones((1, 7)), np.ones(1))], None)
