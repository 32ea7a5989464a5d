"""The projection hierarchy: exact successive form vs the paper's, and the damped inverse."""

from __future__ import annotations

import numpy as np
import pytest

from qpucm.hierarchy import Damping, ProjectionHierarchy, damped_pinv
from qpucm.tasks import TaskRecord

PLAIN = Damping(rcond=1e-12, threshold=0.0, max_damping=0.0)


def _record(name: str, J: np.ndarray, target: np.ndarray, **kw: float) -> TaskRecord:
    return TaskRecord(name, np.zeros(len(target)), J, target, **kw)


def _random_pair(rng: np.random.Generator, m1: int, m2: int) -> tuple[TaskRecord, TaskRecord]:
    return (
        _record("one", rng.normal(size=(m1, 6)), rng.normal(size=m1)),
        _record("two", rng.normal(size=(m2, 6)), rng.normal(size=m2)),
    )


@pytest.mark.parametrize("m1,m2", [(2, 3), (3, 3), (2, 4), (1, 2)])
def test_exact_form_meets_a_feasible_secondary_exactly(m1: int, m2: int) -> None:
    rng = np.random.default_rng(m1 * 10 + m2)
    for _ in range(50):
        one, two = _random_pair(rng, m1, m2)
        v = ProjectionHierarchy("exact", PLAIN).solve([one, two]).velocity
        np.testing.assert_allclose(one.jacobian @ v, one.target, atol=1e-10)
        np.testing.assert_allclose(two.jacobian @ v, two.target, atol=1e-9)


def test_paper_form_keeps_the_primary_but_misses_the_secondary() -> None:
    rng = np.random.default_rng(1)
    misses = []
    for _ in range(50):
        one, two = _random_pair(rng, 2, 3)
        v = ProjectionHierarchy("paper", PLAIN).solve([one, two]).velocity
        np.testing.assert_allclose(one.jacobian @ v, one.target, atol=1e-10)
        misses.append(np.linalg.norm(two.jacobian @ v - two.target) / np.linalg.norm(two.target))
    assert np.median(misses) > 1e-2  # a generic miss, not round-off


def test_infeasible_secondary_is_least_squares_in_the_null_space() -> None:
    rng = np.random.default_rng(2)
    one, two = _random_pair(rng, 3, 5)  # 3 + 5 > 6 rows
    v = ProjectionHierarchy("exact", PLAIN).solve([one, two]).velocity
    np.testing.assert_allclose(one.jacobian @ v, one.target, atol=1e-10)
    # any other solution keeping level one does no better on level two
    N = np.eye(6) - np.linalg.pinv(one.jacobian) @ one.jacobian
    for _ in range(20):
        w = v + N @ rng.normal(size=6) * 1e-2
        assert np.linalg.norm(two.jacobian @ w - two.target) >= np.linalg.norm(two.jacobian @ v - two.target) - 1e-12


def test_damping_switches_on_only_below_the_threshold_and_is_continuous() -> None:
    d = Damping(rcond=1e-9, threshold=1e-3, max_damping=1e-3)
    U = np.linalg.qr(np.random.default_rng(3).normal(size=(2, 2)))[0]
    gains = []
    for sigma in (1e-1, 1e-3 * (1 + 1e-9), 1e-3 * (1 - 1e-9), 1e-5):
        A = U @ np.diag([1.0, sigma]) @ np.eye(2, 6)
        inv = damped_pinv(A, d)
        assert inv.adaptive == (sigma < 1e-3)
        gains.append(np.linalg.norm(inv.matrix, 2))
    assert gains[0] == pytest.approx(10.0)  # undamped: 1/sigma
    assert gains[1] == pytest.approx(gains[2], rel=1e-6)  # continuous across the threshold
    assert gains[3] < 1.0 / (2 * 1e-3)  # bounded by 1/(2 mu) near the singularity


def test_zero_weight_level_is_skipped_and_weight_is_continuous() -> None:
    rng = np.random.default_rng(4)
    one, two = _random_pair(rng, 3, 2)
    h = ProjectionHierarchy("exact", PLAIN)
    base = h.solve([one]).velocity
    v0 = h.solve([one, TaskRecord("w", np.zeros(2), two.jacobian, two.target, damping=1e-2, weight=0.0)]).velocity
    v_eps = h.solve([one, TaskRecord("w", np.zeros(2), two.jacobian, two.target, damping=1e-2, weight=1e-6)]).velocity
    np.testing.assert_allclose(v0, base)
    assert np.linalg.norm(v_eps - v0) < 1e-6  # O(w^2 / mu^2)


def test_unknown_projector_names_the_valid_ones() -> None:
    with pytest.raises(ValueError, match="projector.*'exact'.*'paper'"):
        ProjectionHierarchy("fast")  # type: ignore[arg-type]


def test_the_in_place_kernels_sum_as_matvec_and_matmul() -> None:
    """The hierarchy kernel's in-place update of ``v`` and ``P`` gives, to the bit, what the products it
    replaced give (the same sums in the same order)."""
    from qpucm.hierarchy.linalg import add_correction, matmul, matvec, subtract_product

    rng = np.random.default_rng(3)
    J, inv = rng.standard_normal((3, 7)), rng.standard_normal((7, 3))
    x, v = rng.standard_normal(3), rng.standard_normal(7)
    expected = v + matvec(inv, x - matvec(J, v))
    add_correction(v, inv, J, x)
    assert np.array_equal(v, expected)
    P, A = rng.standard_normal((7, 7)), rng.standard_normal((7, 3))
    A[1, 2] = 0.0  # (matmul skips a zero factor)
    expected = P - matmul(A, J)
    subtract_product(P, A, J)
    assert np.array_equal(P, expected)
