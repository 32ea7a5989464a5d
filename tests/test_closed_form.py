"""The ``hqp`` backend's closed form: where nothing binds, the hierarchy's point is the QP's answer.

The default solver's direct path (``qp_daqp.closed_form_point``) takes the hierarchy kernel's point (exact
projector, strict null spaces) when it meets every level's inequality rows and the hard constraints, and
no level's rank left out a singular value that is not round-off. These tests check it against the
cascade (quadprog, which never takes it) on random hierarchies, and that it steps aside wherever a constraint
binds or a rank is ambiguous.
"""

from __future__ import annotations

import numpy as np
import pytest

from qpucm.hierarchy.backend import HQPBackend, _explicit, _stacked_bounds
from qpucm.hierarchy.hqp import HardConstraints
from qpucm.hierarchy.qp_daqp import CLOSED_FORM_TOL, DROPPED_TOL, closed_form_holds, closed_form_point
from qpucm.tasks import Bounds, TaskRecord

N = 7
WIDE = HardConstraints(lower=np.full(N, -1e3), upper=np.full(N, 1e3))


def _record(rng: np.random.Generator, rows: int, damping: float = 0.0, bounds: Bounds | None = None) -> TaskRecord:
    J = rng.standard_normal((rows, N))
    return TaskRecord("level", np.zeros(rows), J, rng.standard_normal(rows), damping=damping, bounds=bounds)


def _closed(records: list[TaskRecord], hard: HardConstraints) -> np.ndarray:
    """The closed-form point the direct path takes for ``records`` under ``hard`` (empty if it steps aside)."""
    backend = HQPBackend()
    Gl, lo, up, _ = _stacked_bounds(records, N)
    info = np.empty((len(records), 5))
    fixed = tuple(r.damping / r.weight for r in records)
    x = np.empty(N)
    holds, _ = closed_form_point(
        tuple(r.jacobian for r in records), tuple(r.target for r in records), fixed, Gl, lo, up,
        _explicit(hard, N), backend._damping, info, x,
    )  # fmt: skip
    return x if holds else np.zeros(0)


def _stack(rng: np.random.Generator, case: int) -> list[TaskRecord]:
    """Random stacks: plain, a damped level in the middle (the UCM level above ``no_spin``), dependent rows
    (8 rows over 7 variables, as rcm + path following + no_spin on the Panda), a near-singular level
    (adaptive damping), and an inequality level that does not bind."""
    if case == 0:
        return [_record(rng, 2), _record(rng, 3)]
    if case == 1:
        return [_record(rng, 3), _record(rng, 2, damping=1e-2), _record(rng, 3)]
    if case == 2:
        return [_record(rng, 2), _record(rng, 3), _record(rng, 3)]
    if case == 3:
        a = _record(rng, 3)
        J = a.jacobian.copy()
        J[2] = J[1] + 1e-4 * rng.standard_normal(N)  # sigma_min ~ 1e-4: adaptively damped
        return [TaskRecord("near", np.zeros(3), J, 1e-3 * a.target), _record(rng, 3)]
    G = rng.standard_normal((2, N))
    loose = Bounds(G, np.full(2, -1e6), np.full(2, 1e6))
    inequality = TaskRecord("ineq", np.zeros(0), np.zeros((0, N)), np.zeros(0), bounds=loose)
    return [_record(rng, 2), inequality, _record(rng, 3)]


@pytest.mark.parametrize("case", range(5))
def test_the_closed_form_is_the_cascades_answer(case: int) -> None:
    """Where it is taken, it agrees with the quadprog cascade to 1e-9 relative (an active-set solver: exact to
    round-off; the ProxQP cascade is 1e-5 off on the near-singular case)."""
    rng = np.random.default_rng(case)
    daqp, cascade = HQPBackend(), HQPBackend("quadprog")
    taken = 0
    for _ in range(20):
        levels = _stack(rng, case)
        x = daqp.solve(levels, WIDE).velocity
        y = cascade.solve(levels, WIDE).velocity
        closed = _closed(levels, WIDE)
        if closed.shape[0]:
            taken += 1
            np.testing.assert_array_equal(x, closed)
        assert np.linalg.norm(x - y) <= 1e-9 * max(1.0, np.linalg.norm(y))
    assert taken >= 15  # the random stacks are the common case it is for


def test_a_binding_box_bound_sends_the_step_to_daqp() -> None:
    rng = np.random.default_rng(7)
    levels = [_record(rng, 3), _record(rng, 3)]
    free = HQPBackend().solve(levels, WIDE).velocity
    cap = 0.5 * float(np.max(np.abs(free)))
    tight = HardConstraints(lower=np.full(N, -cap), upper=np.full(N, cap))
    assert _closed(levels, tight).shape[0] == 0
    x = HQPBackend().solve(levels, tight).velocity
    y = HQPBackend("quadprog").solve(levels, tight).velocity
    assert np.max(np.abs(x)) <= cap * (1 + CLOSED_FORM_TOL)
    np.testing.assert_allclose(x, y, atol=1e-6)


def test_a_violated_level_inequality_sends_the_step_to_daqp() -> None:
    """The inequality row ``g x >= g x_free + 1`` excludes the free point: the QP meets it, the closed form
    is not taken."""
    rng = np.random.default_rng(8)
    top, bottom = _record(rng, 2), _record(rng, 2)
    free = HQPBackend().solve([top, bottom], WIDE).velocity
    g = rng.standard_normal((1, N))
    row = Bounds(g, np.array([float(g[0] @ free) + 1.0]), np.array([np.inf]))
    middle = TaskRecord("ineq", np.zeros(0), np.zeros((0, N)), np.zeros(0), bounds=row)
    assert _closed([top, middle, bottom], WIDE).shape[0] == 0
    x = HQPBackend().solve([top, middle, bottom], WIDE).velocity
    assert float(g[0] @ x) >= row.lower[0] - 1e-7
    np.testing.assert_allclose(top.jacobian @ x, top.target, atol=1e-7)


def test_a_dropped_singular_value_above_round_off_sends_the_step_to_daqp() -> None:
    """A level whose third row is its second to 1e-8 (dropped from the rank at rcond 1e-6, not round-off):
    the projection ignores that direction, the QP does not, so the closed form steps aside."""
    rng = np.random.default_rng(9)
    a = _record(rng, 3)
    J = a.jacobian.copy()
    J[2] = J[1] + 1e-8 * rng.standard_normal(N)
    near = TaskRecord("near", np.zeros(3), J, a.target)
    assert 1e-8 > DROPPED_TOL
    assert _closed([near, _record(rng, 2)], WIDE).shape[0] == 0
    exact = TaskRecord("exact", np.zeros(3), np.vstack([J[:2], J[1]]), np.r_[a.target[:2], a.target[1]])
    assert _closed([exact, _record(rng, 2)], WIDE).shape[0] == N  # exactly dependent: round-off, taken


def test_a_non_finite_point_is_never_taken() -> None:
    """The violation test reads NaN as met: the closed form must refuse a non-finite point itself."""
    info = np.zeros((1, 5))
    box = (np.full(N, -1.0), np.full(N, 1.0), np.zeros((0, N)), np.zeros(0), np.zeros(0))
    v = np.zeros(N)
    assert closed_form_holds(v, info, np.zeros((0, N)), np.zeros(0), np.zeros(0), box)
    v[3] = np.nan
    assert not closed_form_holds(v, info, np.zeros((0, N)), np.zeros(0), np.zeros(0), box)
