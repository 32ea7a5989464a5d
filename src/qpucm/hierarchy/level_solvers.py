"""One level's QP of the cascade (:mod:`.qp_cascade`), solved by ProxQP, OSQP, DAQP or quadprog.

Each solver is driven through its own API, with one workspace per level kept across
calls (a control loop solves the same shapes at every step): ProxQP and DAQP are
updated in place and start from their previous working set or iterate; OSQP is set up
once per shape with dense sparsity patterns, then only its numbers are updated (which
keeps its previous iterate: a warm start); quadprog has no workspace (it is a dense
active-set method without warm start) and is called directly.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from .._jit import kernel
from .hqp import Array, QPStatus, require

if TYPE_CHECKING:
    from collections.abc import Callable

    from .qp_cascade import LevelQP

EPS_ABS = 1e-12
"""Absolute tolerance asked of the iterative solvers (ProxQP, OSQP)."""

EPS_REL = 1e-11
"""Relative tolerance asked of them: twists of mm/s against unit-sized Jacobians need
both (1e-10 absolute alone left ProxQP 1e-5 relative off on the RCM/path stack)."""

TIKHONOV = 1e-12
"""quadprog needs a strictly convex objective: ``TIKHONOV ||x||^2`` (scaled) is added where needed."""


@dataclass(frozen=True, eq=False)
class Outcome:
    """A level solver's answer.

    Attributes:
        x: the point (None if unusable).
        status: "ok", "infeasible" or "failed".
        code: the solver's exit code/flag, as text.
        multipliers: ``(n + k,)`` absolute multipliers of the box then the ``G`` rows of the
            level's QP (its ``n`` variables, slacks included; None if the solver gave none).
    """

    x: Array | None
    status: QPStatus
    code: str
    multipliers: Array | None = None


class LevelSolver(Protocol):
    """Solves one level's QP; ``key`` names the level, for workspace reuse and warm starts."""

    def __call__(self, key: int, qp: LevelQP) -> Outcome: ...

    def forget(self, key: int) -> bool:
        """Drop the level's workspace and warm start; True if there was one."""
        ...


class Proxqp:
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
            # the equilibration is kept from init: recomputing it costs 40 us of a 45 us update on the
            # Panda's levels, and the residuals are checked unscaled; a failed solve re-inits (forget)
            entry[1].update(**data, update_preconditioner=False)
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


class Daqp:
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


OSQP_SETTINGS = {
    "eps_abs": EPS_ABS,
    "eps_rel": EPS_REL,
    "max_iter": 4_000,  # OSQP's default; bounded time per level in a control loop (a failure: the level above)
    # OSQP 1.1 prints to stdout whenever polishing finds no active set: no polishing,
    # the tight tolerance gives the accuracy instead
    "polishing": False,
    "verbose": False,
}


class _OsqpWorkspace:
    """An ``osqp.OSQP`` solver for one shape ``(n, equality rows, G rows, slacks)``: the rows
    ``[E; I; G]``, with fixed sparsity patterns (dense ``E``, ``G`` and upper triangle of ``P``,
    the identity's diagonal), so that the next problem of the same shape goes in by ``update``
    (no new setup; the iterate is kept).

    The identity's zeros are not stored: with them, OSQP's factorisation ordering changed
    and the solves at this module's tolerances stalled at the iteration limit. For the same
    reason a level's slack columns (:attr:`~qpucm.hierarchy.qp_cascade.LevelQP.slacks`) store
    only their structure (their diagonal in ``P``, their identity row and their own row of
    ``G``): with the zeros stored, a 2-row inequality level under one equality reached the
    iteration limit (225 iterations without).
    """

    def __init__(self, osqp: Any, sparse: Any, qp: LevelQP) -> None:
        n, m_eq, k, ns = self.shape = (qp.n, qp.E.shape[0], qp.G.shape[0], qp.slacks)
        ny = n - ns
        P_x, A_x, q, lower, upper = self._numbers(qp)
        # column j: rows 0..j (variables), row j only (slacks)
        P_rows = np.concatenate([np.arange(j + 1) if j < ny else np.array([j]) for j in range(n)])
        P_ptr = np.r_[0, np.cumsum([j + 1 if j < ny else 1 for j in range(n)])]
        P = sparse.csc_matrix((P_x, P_rows, P_ptr), shape=(n, n))
        # column j: E's rows, the identity's row j, G's rows (variables); the identity's row j and
        # the slack's own row of G (slacks, whose rows are the last ns of G)
        A_rows = np.concatenate(
            [
                np.r_[np.arange(m_eq), m_eq + j, m_eq + n + np.arange(k)]
                if j < ny
                else np.array([m_eq + j, m_eq + n + k - ns + (j - ny)])
                for j in range(n)
            ]
        )
        A_ptr = np.r_[0, np.cumsum([m_eq + 1 + k if j < ny else 2 for j in range(n)])]
        A = sparse.csc_matrix((A_x, A_rows, A_ptr), shape=(m_eq + n + k, n))
        self.solver = osqp.OSQP()
        self.solver.setup(P, q, A, lower, upper, **OSQP_SETTINGS)

    def solve(self, qp: LevelQP, fresh: bool) -> Any:
        """OSQP's result for ``qp``; ``fresh``: this workspace was just set up for it."""
        if not fresh:
            P_x, A_x, q, lower, upper = self._numbers(qp)
            self.solver.update(q=q, l=lower, u=upper, Px=P_x, Ax=A_x)
        return self.solver.solve(raise_error=False)

    def _numbers(self, qp: LevelQP) -> tuple[Array, Array, Array, Array, Array]:
        """``P``'s and ``A``'s stored entries (column by column), ``q``, ``l``, ``u``."""
        P_x, A_x, lower, upper = _osqp_numbers(
            qp.H, qp.E, qp.d, qp.lower, qp.upper, qp.G, qp.g_lower, qp.g_upper, qp.slacks
        )
        return P_x, A_x, qp.f, lower, upper


@kernel
def _osqp_numbers(
    H: Array, E: Array, d: Array, lower: Array, upper: Array, G: Array, g_lower: Array, g_upper: Array, slacks: int
) -> tuple[Array, Array, Array, Array]:
    """:meth:`_OsqpWorkspace._numbers` compiled: ``H``'s upper triangle and ``[E; I; G]``'s pattern
    column by column (a slack column: its diagonal, its identity row and its own row of ``G``),
    and the bounds of ``[E; I; G]`` (``d`` on both sides of ``E``)."""
    n, m_eq, k = H.shape[0], E.shape[0], G.shape[0]
    ny = n - slacks
    P_x = np.zeros(ny * (ny + 1) // 2 + slacks)
    A_x = np.zeros(ny * (m_eq + 1 + k) + 2 * slacks)
    p = a = 0
    for j in range(n):
        if j >= ny:
            P_x[p] = H[j, j]
            A_x[a] = 1.0
            A_x[a + 1] = G[k - slacks + j - ny, j]
            p += 1
            a += 2
            continue
        for i in range(j + 1):
            P_x[p] = H[i, j]
            p += 1
        for i in range(m_eq):
            A_x[a] = E[i, j]
            a += 1
        A_x[a] = 1.0
        a += 1
        for i in range(k):
            A_x[a] = G[i, j]
            a += 1
    lo = np.concatenate((d, lower, g_lower))
    up = np.concatenate((d, upper, g_upper))
    return P_x, A_x, lo, up


class Osqp:
    """OSQP through its own API: one workspace per level and shape (see :class:`_OsqpWorkspace`);
    each solve starts from that level's previous iterate.

    A level whose equalities ``E x = d`` (the levels above) leave at most half of the variables
    free is solved in their null space, ``x = E^T d + N z`` (:func:`in_null_space`): ADMM
    handles such equality rows poorly (2,000 to 4,000 iterations were seen at this module's
    tolerances with one variable left; 25 to 50 in the null space). With more left, the
    reduction costs more than it saves.
    """

    def __init__(self) -> None:
        self._osqp = require("osqp", "osqp", "osqp")
        self._sparse = require("scipy.sparse", "scipy", "osqp")
        # per level, one workspace per shape met (the levels' shapes change as constraints are frozen and freed)
        self._work: dict[tuple[int, tuple[int, int, int, int]], _OsqpWorkspace] = {}
        self._shapes: dict[int, tuple[int, int, int, int]] = {}  # the last shape of each level

    def __call__(self, key: int, qp: LevelQP) -> Outcome:
        if 2 * qp.E.shape[0] >= qp.n:  # at most half of the variables left
            x0, N, qp_z = in_null_space(qp)
            out = self._solve(key, qp_z)
            if out.x is None or out.multipliers is None:
                return out
            # the reduced problem's rows are the box then G, its own bounds absent
            return Outcome(x0 + N @ out.x, out.status, out.code, out.multipliers[qp_z.n :])
        return self._solve(key, qp)

    def _solve(self, key: int, qp: LevelQP) -> Outcome:
        shape = self._shapes[key] = (qp.n, qp.E.shape[0], qp.G.shape[0], qp.slacks)
        try:
            work = self._work.get((key, shape))
            fresh = work is None
            if work is None:
                work = self._work[key, shape] = _OsqpWorkspace(self._osqp, self._sparse, qp)
            res = work.solve(qp, fresh)
        except Exception as exc:  # the solver's own errors are numerical trouble, not ours
            self._work.pop((key, shape), None)
            if np.any(qp.lower > qp.upper) or np.any(qp.g_lower > qp.g_upper):  # refused by OSQP's checks
                return Outcome(None, "infeasible", "primal infeasible (a lower bound above its upper one)")
            return Outcome(None, "failed", f"{type(exc).__name__}: {exc}")
        text = f"{res.info.status} ({res.info.status_val})"
        if res.info.status_val != 1:  # OSQP_SOLVED
            if fresh:  # else kept: forget() then says there was a warm start to drop
                self._work.pop((key, shape), None)
            return Outcome(None, "infeasible" if "primal infeasible" in str(res.info.status) else "failed", text)
        multipliers = np.abs(np.asarray(res.y)[qp.E.shape[0] :])  # the box rows, then G
        return Outcome(np.array(res.x), "ok", text, multipliers)

    def forget(self, key: int) -> bool:
        return self._work.pop((key, self._shapes.get(key, (0, 0, 0, 0))), None) is not None


def in_null_space(qp: LevelQP) -> tuple[Array, Array, LevelQP]:
    """``(x0, N, qp_z)``: ``qp`` over ``x = x0 + N z`` with ``x0 = E^T d`` and ``N`` an orthonormal
    basis of the null space of ``E`` (orthonormal rows), so that ``E x = d`` for every ``z``.

    ``qp_z`` has no equalities, no bounds and no slack columns of its own (``z`` mixes the
    variables and the slacks); its rows are the box rows then the
    ``G`` rows of ``qp`` (``N`` and ``G N``, bounds shifted by ``x0``), so that its multipliers
    are those of ``qp``'s box and rows, in that order.
    """
    x0, N, H, f, rows, lower, upper = _null_space_qp(
        qp.H, qp.f, qp.E, qp.d, qp.lower, qp.upper, qp.G, qp.g_lower, qp.g_upper
    )
    m = N.shape[1]
    none = np.full(m, np.inf)
    qp_z = dataclasses.replace(
        qp, H=H, f=f, E=np.zeros((0, m)), d=np.zeros(0), lower=-none, upper=none, G=rows, g_lower=lower,
        g_upper=upper, slacks=0,
    )  # fmt: skip
    return x0, N, qp_z


@kernel
def _null_space_qp(
    H: Array, f: Array, E: Array, d: Array, lower: Array, upper: Array, G: Array, g_lower: Array, g_upper: Array
) -> tuple[Array, Array, Array, Array, Array, Array, Array]:
    """:func:`in_null_space` compiled: ``(x0, N, H_z, f_z, rows, lower, upper)``. ``N``: Gram-Schmidt
    on the columns of ``I - E^T E``, the largest remaining one first (twice, for orthogonality);
    ``np.linalg.svd(E)`` gives the same basis but cost OSQP's Panda step about 20 us more here."""
    n, r = H.shape[0], E.shape[0]
    m = n - r
    x0 = E.T @ d
    P = np.eye(n) - E.T @ E  # symmetric: its rows are its columns
    B = np.zeros((m, n))  # N^T
    for c in range(m):
        best, best_norm = 0, -1.0
        for j in range(n):
            v = _orthogonalised(P[j].copy(), B, c)
            norm = np.sqrt(np.dot(v, v))
            if norm > best_norm:
                best, best_norm = j, norm
        v = _orthogonalised(P[best].copy(), B, c)
        B[c] = v / np.sqrt(np.dot(v, v))
    N = B.T.copy()
    HN = H @ N
    rows = np.vstack((N, G @ N))
    gx0 = G @ x0
    lo = np.concatenate((lower - x0, g_lower - gx0))
    up = np.concatenate((upper - x0, g_upper - gx0))
    return x0, N, N.T @ HN, N.T @ (H @ x0 + f), rows, lo, up


@kernel
def _orthogonalised(v: Array, B: Array, count: int) -> Array:
    """``v`` without its parts along the first ``count`` rows of ``B`` (orthonormal), twice."""
    for _ in range(2):
        for k in range(count):
            v -= np.dot(B[k], v) * B[k]
    return v


class Quadprog:
    """quadprog (Goldfarb-Idnani, dense), called directly.

    quadprog needs a strictly convex objective: where ``H`` is singular, ``eps ||x||^2``
    is added, then the level is solved again with that term centred on the first
    answer (one proximal step), which takes its bias from ``O(eps / sigma^2)`` to
    ``O((eps / sigma^2)^2)``.
    """

    def __init__(self) -> None:
        self._quadprog = require("quadprog", "quadprog", "quadprog")

    def __call__(self, key: int, qp: LevelQP) -> Outcome:
        eps = tikhonov_shift(qp.H)
        H = qp.H + eps * np.eye(qp.n) if eps > 0.0 else qp.H
        A, b, index = qp.one_sided()
        # quadprog: min 1/2 x'Hx - a'x  s.t.  C'x >= rhs, the first meq of them equalities
        n_eq = qp.E.shape[0]
        C = np.vstack((qp.E, -A)).T if n_eq + b.size else None
        rhs = np.concatenate((qp.d, -b)) if C is not None else None
        out = self._solve(qp, H, qp.f, C, rhs, index)
        if eps > 0.0 and out.x is not None:
            out = self._solve(qp, H, qp.f - eps * out.x, C, rhs, index)
        return out

    def forget(self, key: int) -> bool:
        return False  # nothing kept between calls

    def _solve(self, qp: LevelQP, H: Array, f: Array, C: Array | None, rhs: Array | None, index: Any) -> Outcome:
        n_eq = qp.E.shape[0]
        try:
            x, _, _, _, lagrangian, _ = self._quadprog.solve_qp(H, -f, C, rhs, n_eq)
        except ValueError as exc:
            if "inconsistent" in str(exc):
                return Outcome(None, "infeasible", "found=False (quadprog: constraints are inconsistent, no solution)")
            return Outcome(None, "failed", f"ValueError: {exc}")
        multipliers = np.zeros(qp.n + qp.G.shape[0])
        np.maximum.at(multipliers, index, np.abs(lagrangian[n_eq:]))
        return Outcome(np.asarray(x), "ok", "found", multipliers)


def tikhonov_shift(H: Array) -> float:
    """``eps`` to add to ``H`` for quadprog (0 unless ``H`` is numerically singular)."""
    eig = np.linalg.eigvalsh(H)
    scale = max(1.0, float(eig[-1]))
    return 0.0 if eig[0] > 1e3 * TIKHONOV * scale else TIKHONOV * scale


LEVEL_SOLVERS: dict[str, Callable[[], LevelSolver]] = {
    "proxqp": Proxqp,
    "daqp": Daqp,
    "osqp": Osqp,
    "quadprog": Quadprog,
}
"""The cascade's solvers by name (see :data:`~qpucm.hierarchy.hqp.SOLVERS`)."""
