"""The cascade of QPs: one QP per level, solved by ProxQP, OSQP, DAQP or quadprog (:mod:`.level_solvers`),
or by any solver qpsolvers knows (``qpsolvers:NAME``, :mod:`.qpsolvers_level`).

Level ``k`` (see :mod:`.hqp`) in the direct form, divided by ``w^2``, over ``[x; s]``
(``s``: one slack per inequality row of the level, unbounded; none without such rows)::

    min  1/2 x' (J'J + (mu/w)^2 I) x - (J't)' x + 1/2 ||s||^2
    s.t. E x = E x_{k-1}*,   lower <= x <= upper,   g_lower <= G x <= g_upper,
         l_k <= G_k x + s <= u_k

where ``G`` holds the hard rows and, below them, the inequality rows of the levels
above with their bounds widened to contain the point their level reached
(``min(l_i, G_i x_i*) <= G_i x <= max(u_i, G_i x_i*)``: the definition,
:func:`~qpucm.hierarchy.hqp.kept_bounds`). The rows of
``E`` are an orthonormal basis (rank-revealing, so the equalities are independent, and
consistent by construction: ``x_{k-1}*`` meets them) of the row space of

- the levels' equality rows above (``J_i x = J_i x_i*`` is the definition), and
- the rows of ``G`` that an undamped level above made *strongly active*
  (multiplier above :data:`ACTIVE_TOL`), and the inequality rows it violated (their
  multiplier is the violation, :mod:`.hqp` shows that they are met at ``G_i x_i*`` on
  the whole optimal set: the same degeneracy as below). Complementary slackness holds for every
  optimal point of a convex QP, so such a constraint is active on the whole set the
  levels below may use: making it an equality changes nothing, but it removes the
  degeneracy that would otherwise be the rule whenever a level is infeasible within
  the hard constraints (the set left to the levels below is then a face of the
  constraints, often a single point, and round-off makes it empty: ProxQP, OSQP and
  quadprog reported such levels infeasible). A damped level's optimum is a single
  point inside a larger set, so its active constraints are not frozen.

Hard constraint rows that lie in the span of ``E`` are constant on that set and left
out (they hold at ``x_{k-1}*``); the bounds are widened to contain ``x_{k-1}*`` (by at
most the previous solve's tolerance), so each level is feasible by construction.
The final level is ``min 1/2 ||x||^2`` under the same constraints; it is left out when
the last level was damped (its solution is then the minimum-norm point of what is
left already) or when nothing is left.

Everything is solved in ``y = x / S`` (:func:`~qpucm.hierarchy.hqp.column_scale`),
each QP's objective divided by ``max |H|``, and with relative as well as absolute
tolerances, so that the solvers' tolerances mean the same for twists of mm/s with
lever arms of millimetres as for unit-sized random problems.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .._jit import kernel
from .hqp import (
    QPSOLVERS_PREFIX,
    RANK_TOL,
    Array,
    HQPProblem,
    HQPResult,
    Level,
    QPStatus,
    column_scale,
    extend_basis,
    failure,
    infeasibility,
    kept_bounds,
    level_label,
)
from .level_solvers import LEVEL_SOLVERS, LevelSolver, Outcome
from .linalg import matmul
from .qpsolvers_level import QpsolversLevel

__all__ = ["ACTIVE_TOL", "Cascade", "LevelQP", "LevelSolver", "Outcome", "Scaled"]

ACTIVE_TOL = 1e-7
"""A hard constraint whose multiplier exceeds this (each QP's objective is divided by
``max |H|``, so multipliers are relative) is strongly active, and frozen for the levels below."""


@dataclass(frozen=True, eq=False)
class Scaled:
    """The hard constraints in ``y = x / S`` (:func:`~qpucm.hierarchy.hqp.column_scale`)."""

    S: Array
    lower: Array
    upper: Array
    G: Array
    g_lower: Array
    g_upper: Array

    @staticmethod
    def of(problem: HQPProblem) -> Scaled:
        """``lower / S <= y <= upper / S``, ``g_lower <= (G S) y <= g_upper``."""
        S = column_scale(problem)
        return Scaled(S, problem.lower / S, problem.upper / S, problem.G * S, problem.g_lower, problem.g_upper)

    def with_rows(self, G: Array, g_lower: Array, g_upper: Array) -> Scaled:
        """These constraints and the rows ``g_lower <= G y <= g_upper`` (``G`` in ``y``) below ``G``."""
        return Scaled(
            self.S,
            self.lower,
            self.upper,
            np.vstack((self.G, G)),
            np.concatenate((self.g_lower, g_lower)),
            np.concatenate((self.g_upper, g_upper)),
        )


@dataclass(frozen=True, eq=False)
class LevelQP:
    """``min 1/2 x'Hx + f'x`` s.t. ``E x = d``, ``lower <= x <= upper``, ``g_lower <= G x <= g_upper``.

    Absent bounds are ``+-inf``. The variables are ``[y; s]`` (``s``: the level's ``slacks``
    slacks, after the problem's variables, unbounded); the box is theirs and ``G``'s rows are
    the hard rows, those kept from the levels above, then the level's own ``[G_k S, I]``, the
    last ``slacks`` rows (shapes change only with the levels' rows, and a level's workspace
    follows its shape). A slack column is zero in ``E``, zero in ``H`` off its diagonal and
    zero in ``G`` but for its own row (where it is 1).
    """

    H: Array
    f: Array
    E: Array
    d: Array
    lower: Array
    upper: Array
    G: Array
    g_lower: Array
    g_upper: Array
    slacks: int = 0

    @staticmethod
    def of(
        hard: Scaled,
        J: Array,
        target: Array,
        ratio: float,
        E: Array,
        y_prev: Array,
        G_level: Array | None = None,
        l_lower: Array | None = None,
        l_upper: Array | None = None,
    ) -> LevelQP:
        """The level ``min ||J x - t||^2 + ratio^2 ||x||^2 + ||s||^2`` with ``l_lower <= G_level y + s
        <= l_upper`` (``G_level`` in ``y``; None: no inequality rows, no ``s``) in ``y`` keeping ``E y =
        E y_prev`` (see the module docstring), divided by ``max |H|`` (same minimisers, unit-sized
        multipliers); ``J`` without rows, ratio 1 and no ``G_level`` is the final ``min ||x||^2``."""
        n = hard.S.shape[0]
        if G_level is None or l_lower is None or l_upper is None:
            G_level, l_lower, l_upper = np.zeros((0, n)), np.zeros(0), np.zeros(0)
        H, f, E_all, d, lower, upper, G, g_lower, g_upper = _level_numbers(
            J, target, ratio, hard.S, hard.lower, hard.upper, hard.G, hard.g_lower, hard.g_upper, E, y_prev,
            G_level, l_lower, l_upper,
        )  # fmt: skip
        return LevelQP(H, f, E_all, d, lower, upper, G, g_lower, g_upper, G_level.shape[0])

    @property
    def n(self) -> int:
        """Number of variables."""
        return int(self.H.shape[0])

    def one_sided(self) -> tuple[Array, Array, NDArray[np.intp]]:
        """All hard constraints as ``A x <= b`` rows (infinite bounds dropped), and for
        each row the index of its constraint (``i < n``: box ``i``; ``n + j``: row ``j``)."""
        return _one_sided(self.lower, self.upper, self.G, self.g_lower, self.g_upper)


@kernel
def _one_sided(
    lower: Array, upper: Array, G: Array, g_lower: Array, g_upper: Array
) -> tuple[Array, Array, NDArray[np.intp]]:
    """:meth:`LevelQP.one_sided` compiled: per constraint, its upper row then its lower row."""
    n, k = lower.shape[0], G.shape[0]
    A = np.zeros((2 * (n + k), n))
    b = np.zeros(2 * (n + k))
    index = np.zeros(2 * (n + k), np.intp)
    r = 0
    for i in range(n + k):
        lo, up = (lower[i], upper[i]) if i < n else (g_lower[i - n], g_upper[i - n])
        for sign, bound in ((1.0, up), (-1.0, -lo)):
            if np.isfinite(bound):
                if i < n:
                    A[r, i] = sign
                else:
                    A[r] = sign * G[i - n]
                b[r], index[r] = bound, i
                r += 1
    return A[:r], b[:r], index[:r]


@kernel
def _level_numbers(
    J: Array,
    target: Array,
    ratio: float,
    S: Array,
    lower: Array,
    upper: Array,
    G: Array,
    g_lower: Array,
    g_upper: Array,
    E: Array,
    y: Array,
    G_level: Array,
    l_lower: Array,
    l_upper: Array,
) -> tuple[Array, Array, Array, Array, Array, Array, Array, Array, Array]:
    """:meth:`LevelQP.of` compiled: ``(H, f, E, d, lower, upper, G, g_lower, g_upper)`` over
    ``[y; s]`` (``k`` slacks, one per row of ``G_level``).

    ``H = blockdiag((J S)'(J S) + ratio^2 S^2, I_k)``, ``f = [-(J S)' t; 0]``, both over ``max |H|``;
    ``E`` padded with zeros for ``s``, ``d = E y``. With rows in ``E``, the bounds are widened to
    contain ``y`` and a hard row within ``rowspace(E)`` (``||r - (r E') E|| <= RANK_TOL ||r||``) is
    dropped (``+-inf``): it is constant on the set left. The level's own rows ``G_level y + s`` come
    last, with their bounds as given (``s`` makes them feasible), and ``s`` is unbounded.
    """
    n, k = S.shape[0], G_level.shape[0]
    JS = J * S
    Hy = matmul(JS.T.copy(), JS)
    H = np.zeros((n + k, n + k))
    H[:n, :n] = Hy
    f = np.zeros(n + k)
    for j in range(n):
        H[j, j] += ratio * ratio * S[j] * S[j]
        for i in range(JS.shape[0]):
            f[j] -= JS[i, j] * target[i]
    for i in range(k):
        H[n + i, n + i] = 1.0
    c = 1.0 / max(np.abs(H).max(), 1e-300)
    H *= c
    f *= c
    lo, up, glo, gup = lower.copy(), upper.copy(), g_lower.copy(), g_upper.copy()
    d = np.zeros(E.shape[0])
    if E.shape[0]:
        for r in range(E.shape[0]):
            for j in range(n):
                d[r] += E[r, j] * y[j]
        rest = np.zeros(n)  # a row's part outside rowspace(E), written out: no temporary per product
        for i in range(n):  # box row e_i
            lo[i], up[i] = min(lo[i], y[i]), max(up[i], y[i])
            rest[:] = 0.0
            rest[i] = 1.0
            for r in range(E.shape[0]):
                for j in range(n):
                    rest[j] -= E[r, i] * E[r, j]
            if np.sqrt(np.dot(rest, rest)) <= RANK_TOL:
                lo[i], up[i] = -np.inf, np.inf
        for r in range(G.shape[0]):
            gy = 0.0
            for j in range(n):
                gy += G[r, j] * y[j]
            glo[r], gup[r] = min(glo[r], gy), max(gup[r], gy)
            rest[:] = G[r]
            for q in range(E.shape[0]):
                along = np.dot(G[r], E[q])
                for j in range(n):
                    rest[j] -= along * E[q, j]
            if np.sqrt(np.dot(rest, rest)) <= RANK_TOL * np.sqrt(np.dot(G[r], G[r])):
                glo[r], gup[r] = -np.inf, np.inf
    if k == 0:
        return H, f, E, d, lo, up, G, glo, gup
    E_all = np.zeros((E.shape[0], n + k))
    E_all[:, :n] = E
    G_all = np.zeros((G.shape[0] + k, n + k))
    G_all[: G.shape[0], :n] = G
    for i in range(k):
        G_all[G.shape[0] + i, :n] = G_level[i]
        G_all[G.shape[0] + i, n + i] = 1.0
    free = np.full(k, np.inf)
    return (
        H, f, E_all, d, np.concatenate((lo, -free)), np.concatenate((up, free)), G_all,
        np.concatenate((glo, l_lower)), np.concatenate((gup, l_upper)),
    )  # fmt: skip


class Cascade:
    """Solves a :class:`~qpucm.hierarchy.hqp.HQPProblem` one level at a time with ``solver``."""

    def __init__(self, solver: str) -> None:
        self.name = solver
        self._solve_qp = level_solver(solver)

    def solve(self, problem: HQPProblem) -> HQPResult:
        """Levels in order, in ``y = x / S``; on failure, the last solved level's ``x`` and why."""
        n = problem.n
        kept = Scaled.of(problem)  # the hard constraints, then the inequality rows of the levels above
        S = kept.S
        y = np.zeros(n)
        E = np.zeros((0, n))
        damped_last = False
        for index, level in problem.active:
            if E.shape[0] == n:
                break  # nothing left to choose: the remaining levels cannot change x
            G_level = level.inequalities * S
            l_lower, l_upper = level.bounds
            # w^-2 (w^2 ||J x - t||^2 + mu^2 ||x||^2 + w^2 ||s||^2)
            qp = LevelQP.of(kept, level.J, level.target, level.ratio, E, y, G_level, l_lower, l_upper)
            out = self._level(index, qp)
            if why := self._rejected(problem, out, E, S):
                return failure(problem, S * y, _status(out), f"{self.name} {level_label(problem, index)}: {why}", index)
            assert out.x is not None
            y = out.x[:n]
            E = extend_basis(E, np.vstack([level.J * S, self._frozen(kept, G_level, level, out)]))
            if G_level.shape[0]:  # the levels below keep these rows within their bounds or no worse
                kept = kept.with_rows(G_level, *kept_bounds(l_lower, l_upper, G_level @ y))
            damped_last = level.ratio > 0.0
        if E.shape[0] < n and not damped_last:
            out = self._level(len(problem.levels), LevelQP.of(kept, np.zeros((0, n)), np.zeros(0), 1.0, E, y))
            if why := self._rejected(problem, out, E, S):
                label = level_label(problem, None)
                return failure(problem, S * y, _status(out), f"{self.name} {label}: {why}", len(problem.levels))
            assert out.x is not None
            y = out.x
        # within the box to the solver's tolerance: exactly in it (as the DAQP path does)
        return HQPResult(np.clip(S * y, problem.lower, problem.upper), "ok", "", len(problem.levels))

    def _level(self, key: int, qp: LevelQP) -> Outcome:
        """Solve a level; if a warm-started solve fails, once more from a cold start."""
        out = self._solve_qp(key, qp)
        if out.status != "ok" and self._solve_qp.forget(key):
            out = self._solve_qp(key, qp)
        return out

    @staticmethod
    def _frozen(kept: Scaled, G_level: Array, level: Level, out: Outcome) -> Array:
        """Rows (in ``y``) an undamped level made strongly active: the box and the rows of ``kept``
        whose multiplier exceeds :data:`ACTIVE_TOL`, and the level's own inequality rows it violated
        (the multiplier of such a row is its violation over ``max |H|``)."""
        n = kept.S.shape[0]
        if level.ratio > 0.0 or out.multipliers is None:
            return np.zeros((0, n))
        k = G_level.shape[0]
        # the box's multipliers, the slacks' box (unbounded: skipped), then the rows'
        on_box = np.flatnonzero(out.multipliers[:n] > ACTIVE_TOL)
        on_rows = np.flatnonzero(out.multipliers[n + k :] > ACTIVE_TOL)
        if on_box.size == 0 and on_rows.size == 0:
            return np.zeros((0, n))
        rows = kept.G[on_rows] if k == 0 else np.vstack((kept.G, G_level))[on_rows]
        return np.vstack((np.eye(n)[on_box], rows))

    @staticmethod
    def _rejected(problem: HQPProblem, out: Outcome, E: Array, S: Array) -> str:
        """Why ``out`` (a point in ``y``, then the level's slacks) cannot be used ("" if it can)."""
        if out.status != "ok" or out.x is None:
            first = " (the hard constraints are infeasible)" if out.status == "infeasible" and E.size == 0 else ""
            return f"exit {out.code}{first}"
        why = infeasibility(problem, S * out.x[: S.shape[0]])
        return f"exit {out.code} but {why}" if why else ""


def level_solver(solver: str) -> LevelSolver:
    """The level solver named ``solver``: one of :data:`~.level_solvers.LEVEL_SOLVERS`, or
    ``qpsolvers:NAME`` (:class:`~.qpsolvers_level.QpsolversLevel`)."""
    if solver.startswith(QPSOLVERS_PREFIX):
        return QpsolversLevel(solver.removeprefix(QPSOLVERS_PREFIX))
    return LEVEL_SOLVERS[solver]()


def _status(out: Outcome) -> QPStatus:
    return "infeasible" if out.status == "infeasible" else "failed"
