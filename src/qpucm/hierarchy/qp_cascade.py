"""The cascade of QPs: one QP per level, solved by ProxQP, OSQP, DAQP or quadprog.

Level ``k`` (see :mod:`.hqp`) in the direct form, divided by ``w^2``::

    min  1/2 x' (J'J + (mu/w)^2 I) x - (J't)' x
    s.t. E x = E x_{k-1}*,   lower <= x <= upper,   g_lower <= G x <= g_upper

The rows of ``E`` are an orthonormal basis (rank-revealing, so the equalities are
independent, and consistent by construction: ``x_{k-1}*`` meets them) of the row
space of

- the levels above (``J_i x = J_i x_i*`` is the definition), and
- the hard constraints that an undamped level above made *strongly active*
  (multiplier above :data:`ACTIVE_TOL`). Complementary slackness holds for every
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

import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from .._jit import kernel
from ..errors import InvalidArgumentError
from .hqp import (
    RANK_TOL,
    Array,
    HQPProblem,
    HQPResult,
    Level,
    Status,
    column_scale,
    extend_basis,
    failure,
    infeasibility,
    level_label,
    require,
)

EPS_ABS = 1e-12
"""Absolute tolerance asked of the iterative solvers (ProxQP, OSQP)."""

EPS_REL = 1e-11
"""Relative tolerance asked of them: twists of mm/s against unit-sized Jacobians need
both (1e-10 absolute alone left ProxQP 1e-5 relative off on the RCM/path stack)."""

TIKHONOV = 1e-12
"""quadprog needs a strictly convex objective: ``TIKHONOV ||x||^2`` (scaled) is added where needed."""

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


@dataclass(frozen=True, eq=False)
class LevelQP:
    """``min 1/2 x'Hx + f'x`` s.t. ``E x = d``, ``lower <= x <= upper``, ``g_lower <= G x <= g_upper``.

    Absent bounds are ``+-inf``; the hard constraints are always the problem's ``n``
    box rows and ``k`` rows of ``G`` (shapes stay fixed for workspace reuse).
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

    @staticmethod
    def of(hard: Scaled, H: Array, f: Array, E: Array, y_prev: Array) -> LevelQP:
        """The level's QP keeping ``E y = E y_prev`` (see the module docstring); ``H``
        and ``f`` are divided by ``max |H|`` (same minimisers, unit-sized multipliers)."""
        lower, upper, g_lower, g_upper = hard.lower, hard.upper, hard.g_lower, hard.g_upper
        if E.shape[0]:
            gy = hard.G @ y_prev
            lower, upper = np.minimum(lower, y_prev), np.maximum(upper, y_prev)
            g_lower, g_upper = np.minimum(g_lower, gy), np.maximum(g_upper, gy)
            box_free = _outside(np.eye(hard.S.shape[0]), E)
            rows_free = _outside(hard.G, E)
            lower, upper = np.where(box_free, lower, -np.inf), np.where(box_free, upper, np.inf)
            g_lower, g_upper = np.where(rows_free, g_lower, -np.inf), np.where(rows_free, g_upper, np.inf)
        c = 1.0 / max(float(np.max(np.abs(H))), 1e-300)
        return LevelQP(c * H, c * f, E, E @ y_prev, lower, upper, hard.G, g_lower, g_upper)

    @property
    def n(self) -> int:
        """Number of variables."""
        return int(self.H.shape[0])

    def one_sided(self) -> tuple[Array, Array, NDArray[np.intp]]:
        """All hard constraints as ``A x <= b`` rows (infinite bounds dropped), and for
        each row the index of its constraint (``i < n``: box ``i``; ``n + j``: row ``j``)."""
        n, k = self.n, self.G.shape[0]
        eye = np.eye(n)
        A = np.vstack([eye, -eye, self.G, -self.G])
        b = np.concatenate([self.upper, -self.lower, self.g_upper, -self.g_lower])
        index = np.concatenate([np.arange(n), np.arange(n), n + np.arange(k), n + np.arange(k)])
        keep = np.isfinite(b)
        return A[keep], b[keep], index[keep]


def _outside(rows: Array, E: Array) -> NDArray[np.bool_]:
    """Which ``rows`` have a part outside ``rowspace(E)`` (``E`` orthonormal rows)."""
    if rows.shape[0] == 0:
        return np.zeros(0, dtype=bool)
    return np.asarray(_outside_kernel(np.ascontiguousarray(rows, dtype=float), np.ascontiguousarray(E, dtype=float)))


@kernel
def _outside_kernel(rows: Array, E: Array) -> NDArray[np.bool_]:
    """:func:`_outside` compiled: ``||r - (r E^T) E|| > RANK_TOL ||r||`` for each row ``r``."""
    out = np.zeros(rows.shape[0], np.bool_)
    for i in range(rows.shape[0]):
        r = rows[i].copy()
        norm = np.sqrt(np.dot(r, r))
        for k in range(E.shape[0]):
            r -= np.dot(rows[i], E[k]) * E[k]
        out[i] = np.sqrt(np.dot(r, r)) > RANK_TOL * norm
    return out


@dataclass(frozen=True, eq=False)
class Outcome:
    """A level solver's answer.

    Attributes:
        x: the point (None if unusable).
        status: "ok", "infeasible" or "failed".
        code: the solver's exit code/flag, as text.
        multipliers: ``(n + k,)`` absolute multipliers of the box then the ``G`` rows
            (None if the solver gave none).
    """

    x: Array | None
    status: Status
    code: str
    multipliers: Array | None = None


class LevelSolver(Protocol):
    """Solves one level's QP; ``key`` names the level, for workspace reuse and warm starts."""

    def __call__(self, key: int, qp: LevelQP) -> Outcome: ...

    def forget(self, key: int) -> bool:
        """Drop the level's workspace and warm start; True if there was one."""
        ...


class Cascade:
    """Solves a :class:`~qpucm.hierarchy.hqp.HQPProblem` one level at a time with ``solver``."""

    def __init__(self, solver: str) -> None:
        self.name = solver
        self._solve_qp = _LEVEL_SOLVERS[solver]()

    def solve(self, problem: HQPProblem) -> HQPResult:
        """Levels in order, in ``y = x / S``; on failure, the last solved level's ``x`` and why."""
        n = problem.n
        hard = Scaled.of(problem)
        S = hard.S
        y = np.zeros(n)
        E = np.zeros((0, n))
        damped_last = False
        for index, level in problem.active:
            if E.shape[0] == n:
                break  # nothing left to choose: the remaining levels cannot change x
            JS = level.J * S
            H = JS.T @ JS + level.ratio**2 * np.diag(S * S)  # w^-2 (w^2 ||J x - t||^2 + mu^2 ||x||^2)
            qp = LevelQP.of(hard, H, -JS.T @ level.target, E, y)
            out = self._level(index, qp)
            if why := self._rejected(problem, out, E, S):
                return failure(problem, S * y, _status(out), f"{self.name} {level_label(problem, index)}: {why}", index)
            assert out.x is not None
            y = out.x
            E = extend_basis(E, np.vstack([JS, self._frozen(hard, level, out)]))
            damped_last = level.ratio > 0.0
        if E.shape[0] < n and not damped_last:
            out = self._level(len(problem.levels), LevelQP.of(hard, np.diag(S * S), np.zeros(n), E, y))
            if why := self._rejected(problem, out, E, S):
                label = level_label(problem, None)
                return failure(problem, S * y, _status(out), f"{self.name} {label}: {why}", len(problem.levels))
            assert out.x is not None
            y = out.x
        return HQPResult(S * y, "ok", "", len(problem.levels))

    def _level(self, key: int, qp: LevelQP) -> Outcome:
        """Solve a level; if a warm-started solve fails, once more from a cold start."""
        out = self._solve_qp(key, qp)
        if out.status != "ok" and self._solve_qp.forget(key):
            out = self._solve_qp(key, qp)
        return out

    @staticmethod
    def _frozen(hard: Scaled, level: Level, out: Outcome) -> Array:
        """Rows (in ``y``) of the hard constraints an undamped level made strongly active."""
        n = hard.S.shape[0]
        if level.ratio > 0.0 or out.multipliers is None:
            return np.zeros((0, n))
        rows = np.vstack([np.eye(n), hard.G])
        return rows[out.multipliers > ACTIVE_TOL]

    @staticmethod
    def _rejected(problem: HQPProblem, out: Outcome, E: Array, S: Array) -> str:
        """Why ``out`` (a point in ``y``) cannot be used ("" if it can)."""
        if out.status != "ok" or out.x is None:
            first = " (the hard constraints are infeasible)" if out.status == "infeasible" and E.size == 0 else ""
            return f"exit {out.code}{first}"
        why = infeasibility(problem, S * out.x)
        return f"exit {out.code} but {why}" if why else ""


def _status(out: Outcome) -> Status:
    return "infeasible" if out.status == "infeasible" else "failed"


class _Proxqp:
    """ProxQP (proxsuite, dense, with box constraints): one workspace per level,
    ``init`` per shape, then ``update`` + ``solve`` warm-started from that level's
    previous result."""

    def __init__(self) -> None:
        proxsuite = require("proxsuite", "proxsuite", "proxqp")
        self._proxqp = proxsuite.proxqp
        self._qps: dict[int, tuple[tuple[int, int, int], Any]] = {}

    def __call__(self, key: int, qp: LevelQP) -> Outcome:
        try:
            solver = self._workspace(key, qp)
            solver.solve()
        except Exception as exc:  # the solver's own errors are numerical trouble, not ours
            self._qps.pop(key, None)
            return Outcome(None, "failed", f"{type(exc).__name__}: {exc}")
        res = solver.results
        code = str(res.info.status.name)
        if res.info.status == self._proxqp.PROXQP_SOLVED:
            k = qp.G.shape[0]
            z = np.abs(np.asarray(res.z))  # the rows of G first, then the box
            return Outcome(np.array(res.x), "ok", code, np.concatenate([z[k:], z[:k]]))
        infeasible = res.info.status == self._proxqp.PROXQP_PRIMAL_INFEASIBLE
        return Outcome(None, "infeasible" if infeasible else "failed", code)

    def forget(self, key: int) -> bool:
        return self._qps.pop(key, None) is not None

    def _workspace(self, key: int, qp: LevelQP) -> Any:
        n, n_eq, n_in = qp.n, qp.E.shape[0], qp.G.shape[0]
        data = {
            "H": qp.H,
            "g": qp.f,
            "A": qp.E if n_eq else None,
            "b": qp.d if n_eq else None,
            "C": qp.G if n_in else None,
            "l": qp.g_lower if n_in else None,
            "u": qp.g_upper if n_in else None,
            "l_box": qp.lower,
            "u_box": qp.upper,
        }
        entry = self._qps.get(key)
        if entry is not None and entry[0] == (n, n_eq, n_in):
            entry[1].update(**data, update_preconditioner=True)
            return entry[1]
        solver = self._proxqp.dense.QP(n, n_eq, n_in, True)
        solver.settings.eps_abs = EPS_ABS
        solver.settings.eps_rel = EPS_REL
        solver.settings.max_iter = 1_000
        # residuals alone stop short on singular Hessians with active bounds (1e-4
        # relative off on a level's objective was seen): also ask for the duality gap
        solver.settings.check_duality_gap = True
        solver.settings.eps_duality_gap_abs = EPS_ABS
        solver.settings.eps_duality_gap_rel = EPS_REL
        solver.settings.verbose = False
        solver.settings.initial_guess = self._proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
        solver.init(**data)
        self._qps[key] = ((n, n_eq, n_in), solver)
        return solver


DAQP_EXITS = {
    3: "a level failed; DAQP returned the point before it",
    2: "SOFT_OPTIMAL",
    1: "OPTIMAL",
    -1: "INFEASIBLE",
    -2: "CYCLE",
    -3: "UNBOUNDED",
    -4: "ITERLIMIT",
    -5: "NONCONVEX",
    -6: "OVERDETERMINED_INITIAL",
    -7: "TIMELIMIT",
    -8: "UNSUPPORTED",
}


def daqp_code(flag: int) -> str:
    """``"-1 (INFEASIBLE)"``: DAQP's exit flag and its meaning."""
    return f"{flag} ({DAQP_EXITS.get(flag, 'unknown')})"


def with_rows(A: Array, bupper: Array, blower: Array) -> tuple[Array, Array, Array]:
    """DAQP's ``Model.setup`` fails on an ``A`` without rows: give it one free row."""
    if A.shape[0]:
        return A, bupper, blower
    free = np.zeros((1, A.shape[1]))
    free[0, 0] = 1.0
    return free, np.append(bupper, np.inf), np.append(blower, -np.inf)


DAQP_SETTINGS = {"primal_tol": 1e-10, "eta_prox": 1e-12, "iter_limit": 10_000}
"""DAQP settings of the cascade: tight primal feasibility (hard bounds met to 1e-10) and
proximal iterations (singular Hessians) run to 1e-12 (the default stops near 1e-5)."""


class _Daqp:
    """DAQP (``daqp.Model``): one workspace per level, ``setup`` per shape, then
    ``update`` (which keeps the previous working set: a warm start) + ``solve``.
    The singular Hessians of undamped levels are left to DAQP's automatic proximal
    regularisation."""

    def __init__(self) -> None:
        self._daqp = require("daqp", "daqp", "daqp")
        self._models: dict[int, tuple[tuple[int, ...], Any]] = {}

    def __call__(self, key: int, qp: LevelQP) -> Outcome:
        A, bu, bl = with_rows(
            np.vstack([qp.G, qp.E]),
            np.concatenate([qp.upper, qp.g_upper, qp.d]),
            np.concatenate([qp.lower, qp.g_lower, qp.d]),
        )
        try:
            flag, model = self._workspace(key, qp, A, bu, bl)
            if flag >= 0:
                x, _, flag, info = model.solve()
        except Exception as exc:
            self._models.pop(key, None)
            return Outcome(None, "failed", f"{type(exc).__name__}: {exc}")
        if flag < 0:
            self._models.pop(key, None)  # a failed setup leaves no usable workspace
            return Outcome(None, "infeasible" if flag == -1 else "failed", daqp_code(flag))
        lam = np.abs(np.asarray(info["lam"]))  # the box (simple bounds) first, then the rows
        return Outcome(np.array(x), "ok", daqp_code(flag), lam[: qp.n + qp.G.shape[0]])

    def forget(self, key: int) -> bool:
        return self._models.pop(key, None) is not None

    def _workspace(self, key: int, qp: LevelQP, A: Array, bu: Array, bl: Array) -> tuple[int, Any]:
        shape = A.shape
        entry = self._models.get(key)
        if entry is not None and entry[0] == shape:
            flag = entry[1].update(H=qp.H, f=qp.f, A=A, bupper=bu, blower=bl)
            return int(flag), entry[1]
        model = self._daqp.Model()
        model.settings = DAQP_SETTINGS
        sense = np.zeros(bu.shape[0], dtype=np.int32)
        flag, _ = model.setup(qp.H, qp.f, A, bu, bl, sense)
        if flag >= 0:
            self._models[key] = (shape, model)
        return int(flag), model


_PACKAGES = {"osqp": "osqp", "quadprog": "quadprog"}


class _Qpsolvers:
    """OSQP or quadprog through ``qpsolvers.solve_problem`` (OSQP warm-started with
    ``initvals``, the previous call's solution of the same level; quadprog takes none).

    quadprog needs a strictly convex objective: where ``H`` is singular, ``eps ||x||^2``
    is added, then the level is solved again with that term centred on the first
    answer (one proximal step), which takes its bias from ``O(eps / sigma^2)`` to
    ``O((eps / sigma^2)^2)``.
    """

    def __init__(self, solver: str) -> None:
        self._qpsolvers = require("qpsolvers", "qpsolvers", solver)
        if solver not in self._qpsolvers.available_solvers:
            raise InvalidArgumentError(
                "solver", f"an installed solver; {solver!r} needs `pip install {_PACKAGES[solver]}`", solver
            )
        self.solver = solver
        self._last: dict[int, Array] = {}

    def __call__(self, key: int, qp: LevelQP) -> Outcome:
        eps = self._tikhonov(qp.H)
        H = qp.H + eps * np.eye(qp.n)
        out = self._solve(key, qp, H, qp.f)
        if eps > 0.0 and out.x is not None:
            out = self._solve(key, qp, H, qp.f - eps * out.x)
        return out

    def _solve(self, key: int, qp: LevelQP, H: Array, f: Array) -> Outcome:
        G, h, index = qp.one_sided()
        eq = (qp.E, qp.d) if qp.E.size else (None, None)
        problem = self._qpsolvers.Problem(H, f, G if h.size else None, h if h.size else None, *eq)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                sol = self._qpsolvers.solve_problem(
                    problem, self.solver, initvals=self._initvals(key, qp.n), **self._settings
                )
        except Exception as exc:
            return Outcome(None, "failed", f"{type(exc).__name__}: {exc}")
        status, code = self._exit(sol)
        if status != "ok" or sol.x is None:
            self._last.pop(key, None)
            return Outcome(None, status if status != "ok" else "failed", code)
        self._last[key] = np.array(sol.x)
        multipliers = np.zeros(qp.n + qp.G.shape[0])
        if sol.z is not None and h.size:
            np.maximum.at(multipliers, index, np.abs(np.asarray(sol.z)))
        return Outcome(self._last[key].copy(), "ok", code, multipliers)

    def forget(self, key: int) -> bool:
        return self._last.pop(key, None) is not None and self.solver == "osqp"

    @property
    def _settings(self) -> dict[str, Any]:
        if self.solver == "osqp":
            # OSQP 1.1 prints to stdout whenever polishing finds no active set: no polishing,
            # the tight tolerance gives the accuracy instead
            return {"eps_abs": EPS_ABS, "eps_rel": EPS_REL, "polishing": False, "max_iter": 100_000}
        return {}

    def _initvals(self, key: int, n: int) -> Array | None:
        """The last solution of level ``key`` if it has ``n`` entries (OSQP reads ``n`` values
        from whatever it is given: a shorter warm start is undefined behaviour)."""
        x = self._last.get(key) if self.solver == "osqp" else None
        return x if x is not None and x.shape == (n,) else None

    def _tikhonov(self, H: Array) -> float:
        """``eps`` to add to ``H`` (0 unless quadprog and ``H`` is numerically singular)."""
        if self.solver != "quadprog":
            return 0.0
        eig = np.linalg.eigvalsh(H)
        scale = max(1.0, float(eig[-1]))
        return 0.0 if eig[0] > 1e3 * TIKHONOV * scale else TIKHONOV * scale

    def _exit(self, sol: Any) -> tuple[Status, str]:
        if self.solver == "osqp":
            info = sol.extras.get("info")
            if info is None:
                return "failed", "no OSQP info"
            text = f"{info.status} ({info.status_val})"
            if info.status_val == 1:
                return "ok", text
            return ("infeasible" if "primal infeasible" in str(info.status) else "failed"), text
        if sol.found:
            return "ok", "found"
        return "infeasible", "found=False (quadprog: constraints are inconsistent, no solution)"


_LEVEL_SOLVERS: dict[str, Callable[[], LevelSolver]] = {
    "proxqp": _Proxqp,
    "daqp": _Daqp,
    "osqp": lambda: _Qpsolvers("osqp"),
    "quadprog": lambda: _Qpsolvers("quadprog"),
}
