"""Strict task priorities as a hierarchical QP (lexicographic least squares).

The problem, over ``n`` variables ``x`` (an end-effector twist or joint velocities):

- hard constraints above every level: ``lower <= x <= upper`` and
  ``g_lower <= G x <= g_upper``;
- levels ``k = 1..K`` in priority order, each with equality rows ``J_k x = t_k`` and
  inequality rows ``l_k <= G_k x <= u_k`` (either part may be empty). Level ``k`` solves::

      x_k* = argmin  w_k^2 ||J_k x - t_k||^2 + mu_k^2 ||x||^2 + w_k^2 ||s||^2
             s.t.    l_k <= G_k x + s <= u_k          (s: the rows' violation, free sign)
             over x meeting the hard constraints and, for every level i < k,
                 J_i x = J_i x_i*                                          (equality rows)
                 min(l_i, G_i x_i*) <= G_i x <= max(u_i, G_i x_i*)        (inequality rows)

  i.e. a lower level never changes what a higher one achieved: an inequality row the
  level met stays within its bounds, one it violated may not get worse (``||s||^2`` is
  the squared distance of ``G_k x`` to its box, so ``s`` is the violation). A level of
  weight 0, or with no rows of either kind, is skipped. With no inequality rows this is
  the least-squares hierarchy of equality tasks;
- a last regularisation level ``min ||x||^2`` over what is left, so the solution is
  unique.

For an undamped level the rule for the levels below is the level's optimal set itself:
the optimal ``J x`` and ``s`` are unique (the objective is strictly convex in them), so
a point keeping ``J x = J x*`` and no row worse than at ``x*`` is optimal too, and a
violated row is then met exactly at ``G_i x = G_i x*`` (it cannot improve either). A
damped level's optimum is a single point, and the rule is the definition: the levels
below may reduce a violation it accepted in exchange for a smaller ``||x||``.

Relation with the projection hierarchy (:class:`~qpucm.hierarchy.ProjectionHierarchy`,
``projector="exact"``; equality rows only): with no hard constraint active, ``x_{k-1}*``
lies in the row space of the levels above and the step ``z = x - x_{k-1}*`` in their null
space, so ``w^2 ||J x - t||^2 + mu^2 ||x||^2 = w^2 (||J z - b||^2 + (mu/w)^2 ||z||^2) + const``
with ``b = t - J x_{k-1}*``: the damped step of the projection form. Both definitions
therefore agree when damping is used (if at all) on the last level only, and also for a
level damped near a singularity above others (the projection then passes down the
undamped projector). A level with a *fixed* damping (the weighted UCM level) that is
not the last one is where they part: the QP keeps that level's achieved ``J x`` for
the levels below, whereas the projection passes down ``P - A^# A``, which keeps the
command continuous in the weight but lets the levels below change ``J x`` slightly.

Two solver paths implement this definition (see :data:`SOLVERS`): DAQP's native
hierarchical mode (:mod:`.qp_daqp`) and a cascade of one QP per level
(:mod:`.qp_cascade`), by a native solver or by any solver qpsolvers knows
(``qpsolvers:NAME``). Neither raises for numerical trouble nor returns NaN: a failing
level gives the last solved level's ``x`` and a status saying why.
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache, cached_property
from types import ModuleType
from typing import Literal, NamedTuple, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._jit import kernel
from .._validate import finite_float
from ..errors import InvalidArgumentError, UnknownNameError
from ..tasks.task import Array
from .linalg import jacobi_svd, matmul

QPStatus = Literal["ok", "infeasible", "failed"]
#: The hard constraints as ``(lower, upper, G, g_lower, g_upper)``, every bound explicit (``+-inf``
#: where there is none): what the compiled checks and DAQP's direct path read.
ExplicitBounds = tuple[Array, Array, Array, Array, Array]

SOLVERS: tuple[str, ...] = ("daqp-hierarchical", "proxqp", "osqp", "daqp", "quadprog")
"""The native solver names :class:`HierarchicalQP` accepts (the first is the default); it also
accepts ``qpsolvers:NAME`` for every solver qpsolvers finds installed (:func:`solver_names`)."""

SOLVER_TEXT: dict[str, str] = {
    "daqp-hierarchical": "DAQP's native hierarchical mode, every level in one solve (the default)",
    "proxqp": "cascade of one QP per level, ProxQP (proxsuite) through its own API",
    "osqp": "cascade of one QP per level, OSQP through its own API",
    "daqp": "cascade of one QP per level, DAQP through its own API",
    "quadprog": "cascade of one QP per level, quadprog through its own API",
}
"""What each of :data:`SOLVERS` is, in one line (``qpucm solvers``)."""

QPSOLVERS_PREFIX = "qpsolvers:"
"""``qpsolvers:NAME``: the cascade with each level solved by qpsolvers' solver ``NAME``."""

FEASIBILITY_TOL = 1e-6
"""A solver's point violating a hard constraint by more than this (scaled) is a failure."""

SCALE_SPREAD = 1e-2

RANK_TOL = 1e-9
"""Rows of a level whose part outside the higher levels' row space is below this
fraction of the level's norm are treated as dependent on them."""


@dataclass(frozen=True, eq=False)
class Level:
    """One priority level: the equality rows ``w J x = w target`` (least squares) and the
    inequality rows ``lower <= G x <= upper`` (least violation), both soft at this level.

    Attributes:
        name: the task's name (used in messages).
        J: ``(m, n)`` equality rows (``m`` may be 0: an inequality-only level).
        target: ``(m,)``.
        weight: ``w`` in [0, 1]; 0 skips the level.
        damping: ``mu >= 0``; the level minimises
            ``w^2 ||J x - t||^2 + mu^2 ||x||^2 + w^2 ||s||^2`` with ``s`` the violation of
            its inequality rows (see :mod:`.hqp`).
        G: ``(k, n)`` inequality rows, finite; ``(0, n)`` when none were given.
        lower, upper: ``(k,)`` their bounds, without NaN (``+-inf`` where a side is open,
            ``-inf`` / ``+inf`` when not given), ``lower <= upper``.
    """

    name: str
    J: Array
    target: Array
    weight: float = 1.0
    damping: float = 0.0
    G: Array | None = None
    lower: Array | None = None
    upper: Array | None = None

    def __post_init__(self) -> None:
        label = f"level {self.name!r}"
        J = _finite_matrix(f"{label}: J", self.J)
        target = _finite_vector(f"{label}: target", self.target, J.shape[0])
        weight = finite_float(f"{label}: weight", self.weight)
        damping = finite_float(f"{label}: damping", self.damping)
        if not 0.0 <= weight <= 1.0:
            raise InvalidArgumentError(f"{label}: weight", "a number in [0, 1]", self.weight)
        if damping < 0.0:
            raise InvalidArgumentError(f"{label}: damping", "a number >= 0", self.damping)
        n = J.shape[1]
        if self.G is None:
            if self.lower is not None or self.upper is not None:
                raise InvalidArgumentError(f"{label}: G", "a (k, n) matrix when lower or upper is given", None)
            G, lower, upper = no_rows(n)
        else:
            G = _finite_matrix(f"{label}: G", self.G)
            if G.shape[1] != n:
                raise InvalidArgumentError(f"{label}: G", f"{n} columns (as J)", G.shape)
            k = G.shape[0]
            lower = _filled(f"{label}: lower", _optional_bound(f"{label}: lower", self.lower), k, -np.inf)
            upper = _filled(f"{label}: upper", _optional_bound(f"{label}: upper", self.upper), k, np.inf)
            bad = np.flatnonzero(lower > upper)
            if bad.size:
                i = int(bad[0])
                raise InvalidArgumentError(f"{label}: lower", f"<= upper ({upper[i]:.6g}) on row {i}", lower[i])
        for name, value in (("J", J), ("target", target), ("weight", weight), ("damping", damping)):
            object.__setattr__(self, name, value)
        for name, value in (("G", G), ("lower", lower), ("upper", upper)):
            object.__setattr__(self, name, value)

    @classmethod
    def checked_by_caller(
        cls,
        name: str,
        J: Array,
        target: Array,
        weight: float,
        damping: float,
        G: Array | None = None,
        lower: Array | None = None,
        upper: Array | None = None,
    ) -> Level:
        """A level from values the caller produced and checked itself (the controller's own
        task records, at every step): float arrays of matching shapes, ``J`` and ``G`` finite,
        bounds without NaN and ``lower <= upper``, weight in [0, 1], damping >= 0; ``G`` None
        (no inequality rows; then also ``lower`` and ``upper``); an absent bound is open. Skips the
        copies and checks of the constructor."""
        if G is None:
            G, lower, upper = no_rows(J.shape[1])
        else:
            lower = np.full(G.shape[0], -np.inf) if lower is None else lower
            upper = np.full(G.shape[0], np.inf) if upper is None else upper
        level = object.__new__(cls)
        # frozen: no setattr
        level.__dict__.update(
            name=name, J=J, target=target, weight=weight, damping=damping, G=G, lower=lower, upper=upper
        )
        return level

    @property
    def skipped(self) -> bool:
        """True if the level has weight 0 or no rows (of either kind): it does not take part."""
        return self.weight <= 0.0 or self.J.shape[0] + self.inequalities.shape[0] == 0

    @property
    def inequalities(self) -> Array:
        """``G`` as an array (``(0, n)`` without inequality rows); for the type checker."""
        G = self.G
        assert G is not None  # both constructors set it
        return G

    @property
    def bounds(self) -> tuple[Array, Array]:
        """``(lower, upper)`` of the inequality rows, as arrays."""
        lower, upper = self.lower, self.upper
        assert lower is not None and upper is not None  # both constructors set them
        return lower, upper

    @property
    def ratio(self) -> float:
        """``mu / w``: the damping of the unweighted level (the projection form's); 0 if skipped."""
        return self.damping / self.weight if self.weight > 0.0 else 0.0


@cache
def no_rows(n: int) -> tuple[Array, Array, Array]:
    """``(G, lower, upper)`` of a level without inequality rows over ``n`` variables: shared empty
    arrays (the hot path makes one level per task per step; writable, so that compiled code
    sees the same array type as for other levels)."""
    return np.zeros((0, n)), np.zeros(0), np.zeros(0)


@dataclass(frozen=True, eq=False)
class HardConstraints:
    """Constraints above every level: ``lower <= x <= upper``, ``g_lower <= G x <= g_upper``.

    Any part may be None (no constraint); bounds may hold ``+-inf``. ``G`` without
    ``g_upper`` (or ``g_lower``) is unbounded on that side.
    """

    lower: Array | None = None
    upper: Array | None = None
    G: Array | None = None
    g_upper: Array | None = None
    g_lower: Array | None = None

    def __post_init__(self) -> None:
        for name in ("lower", "upper", "g_upper", "g_lower"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, _bound_vector(name, value))
        if self.G is not None:
            object.__setattr__(self, "G", _finite_matrix("G", self.G))
        elif self.g_upper is not None or self.g_lower is not None:
            raise InvalidArgumentError("G", "a (k, n) matrix when g_upper or g_lower is given", None)

    @classmethod
    def checked_by_caller(
        cls, lower: Array, upper: Array, G: Array | None, g_upper: Array | None, g_lower: Array | None
    ) -> HardConstraints:
        """Constraints from float arrays the caller produced and checked itself (no NaN, ``G``
        finite; the controller's own, at every step). Skips the copies and checks of the constructor."""
        hard = object.__new__(cls)
        hard.__dict__.update(lower=lower, upper=upper, G=G, g_upper=g_upper, g_lower=g_lower)  # frozen: no setattr
        return hard

    def size(self) -> int | None:
        """The number of variables the constraints imply (None if they imply none)."""
        v = self.lower if self.lower is not None else self.upper
        if v is not None:
            return v.shape[0]
        return None if self.G is None else self.G.shape[1]


class HQPResult(NamedTuple):
    """What :meth:`HierarchicalQP.solve` returns.

    Attributes:
        x: ``(n,)`` solution, never NaN (the last solved level's on failure, zeros
            if no level could be solved).
        status: "ok", "infeasible" (the solver proved a level infeasible: the hard
            constraints) or "failed" (numerical trouble).
        message: "" when ok, else e.g. ``"proxqp level 2 (path_following): exit
            PROXQP_MAX_ITER_REACHED"`` (levels are numbered from 1 in the order given,
            level 0 is the hard constraints).
        levels_solved: how many of the given levels (skipped ones included) were
            solved before a failure; ``len(levels)`` when ok.
    """

    x: Array
    status: QPStatus
    message: str
    levels_solved: int

    @property
    def ok(self) -> bool:
        """True if every level was solved."""
        return self.status == "ok"


@dataclass(frozen=True, eq=False)
class HQPProblem:
    """A validated problem: ``n``, the levels (all of them, in priority order) and the
    hard constraints with every bound explicit (``+-inf`` where there is none)."""

    n: int
    levels: tuple[Level, ...]
    lower: Array
    upper: Array
    G: Array
    g_lower: Array
    g_upper: Array

    @staticmethod
    def build(levels: Sequence[Level], hard: HardConstraints | None) -> HQPProblem:
        """Check shapes and fill in absent bounds."""
        hard = HardConstraints() if hard is None else hard
        levels = tuple(levels)
        n = levels[0].J.shape[1] if levels else hard.size()
        if n is None:
            raise InvalidArgumentError("levels", "at least one level, or hard constraints giving n", levels)
        for level in levels:
            if level.J.shape[1] != n:
                raise InvalidArgumentError(f"level {level.name!r}: J", f"{n} columns", level.J.shape)
            if level.inequalities.shape[1] != n:
                raise InvalidArgumentError(f"level {level.name!r}: G", f"{n} columns", level.inequalities.shape)
        G = np.zeros((0, n)) if hard.G is None else hard.G
        if G.shape[1] != n:
            raise InvalidArgumentError("G", f"{n} columns", G.shape)
        k = G.shape[0]
        return HQPProblem(
            n,
            levels,
            _filled("lower", hard.lower, n, -np.inf),
            _filled("upper", hard.upper, n, np.inf),
            G,
            _filled("g_lower", hard.g_lower, k, -np.inf),
            _filled("g_upper", hard.g_upper, k, np.inf),
        )

    @property
    def active(self) -> list[tuple[int, Level]]:
        """``(index, level)`` of the levels that take part (not skipped)."""
        return [(i, lv) for i, lv in enumerate(self.levels) if not lv.skipped]

    def contradiction(self) -> str:
        """Why the hard constraints are trivially infeasible ("" if they are not)."""
        for name, lo, up in (("x", self.lower, self.upper), ("G x", self.g_lower, self.g_upper)):
            bad = np.flatnonzero(lo > up)
            if bad.size:
                i = int(bad[0])
                return f"lower bound {lo[i]:.6g} > upper bound {up[i]:.6g} on {name}[{i}]"
        return ""

    def violation(self, x: Array) -> float:
        """Largest violation of the hard constraints at ``x``, relative to ``1 + |bound|`` (0 if feasible)."""
        return violation(x, self.lower, self.upper, self.G, self.g_lower, self.g_upper)

    @cached_property
    def scale(self) -> Array:
        """:func:`column_scale` of this problem (computed once)."""
        return scale_of([lv for lv in self.levels if not lv.skipped], self.n)


class SolverPath(Protocol):
    """A solver path (:data:`SOLVERS`): turns a validated problem into a result."""

    name: str

    def solve(self, problem: HQPProblem) -> HQPResult: ...


@cache
def qpsolvers_names() -> tuple[str, ...]:
    """``qpsolvers:NAME`` for every NAME in ``qpsolvers.available_solvers``, sorted (importing
    qpsolvers imports every solver it finds: about 0.5 s, so only when asked); none without qpsolvers."""
    try:
        import qpsolvers
    except ImportError:
        return ()
    return tuple(QPSOLVERS_PREFIX + name for name in sorted(qpsolvers.available_solvers))


def solver_names() -> tuple[str, ...]:
    """Every solver name :class:`HierarchicalQP` accepts here: :data:`SOLVERS`, then :func:`qpsolvers_names`."""
    return SOLVERS + qpsolvers_names()


def check_solver(name: object, argument: str = "solver") -> str:
    """``name`` if it is a solver name :class:`HierarchicalQP` accepts.

    Raises:
        UnknownNameError: it is not, listing :func:`solver_names` (the installed ``qpsolvers:NAME``).
    """
    if isinstance(name, str) and (name in SOLVERS or name.startswith(QPSOLVERS_PREFIX) and name in qpsolvers_names()):
        return name
    raise UnknownNameError(argument, name, list(solver_names()))


def require(module: str, package: str, solver: str) -> ModuleType:
    """Import ``module`` or raise InvalidArgumentError saying how to install it."""
    try:
        return importlib.import_module(module)
    except ImportError:
        raise InvalidArgumentError(
            "solver", f"an installed solver; {solver!r} needs `pip install {package}`", solver
        ) from None


def failure(problem: HQPProblem, x: Array, status: QPStatus, message: str, solved: int) -> HQPResult:
    """A failed result: ``x`` (finite) as the last solved point, and why."""
    if problem.contradiction():
        status = "infeasible"
        message = f"{message}; {problem.contradiction()}"
    return HQPResult(_finite_or_zero(x), status, message, solved)


def level_label(problem: HQPProblem, index: int | None) -> str:
    """``"level 2 (path_following)"``; ``index`` None is the final min-norm level."""
    if index is None:
        return f"level {len(problem.levels) + 1} (min_norm)"
    return f"level {index + 1} ({problem.levels[index].name})"


def extend_basis(C: Array, J: Array) -> Array:
    """Orthonormal rows spanning ``rowspace(C) + rowspace(J)``; ``C`` has orthonormal rows.

    Directions of ``J`` whose part outside ``rowspace(C)`` is below ``RANK_TOL ||J||_F``
    count as dependent (they are already fixed, up to round-off).
    """
    return np.asarray(extend_basis_kernel(np.ascontiguousarray(C, dtype=float), np.ascontiguousarray(J, dtype=float)))


@kernel
def extend_basis_kernel(C: Array, J: Array) -> Array:
    """:func:`extend_basis` compiled (the rows of the right singular vectors of the rest, by
    decreasing singular value, from :func:`~qpucm.hierarchy.linalg.jacobi_svd`)."""
    scale = np.sqrt(np.sum(J * J))
    if scale == 0.0 or J.shape[0] == 0:
        return C.copy()
    R = J - matmul(matmul(J, C.T.copy()), C)
    R = R - matmul(matmul(R, C.T.copy()), C)  # re-orthogonalise once ("twice is enough")
    B, _, s = jacobi_svd(R)
    order = np.argsort(-s)
    keep = 0
    for j in order:
        if s[j] > RANK_TOL * scale:
            keep += 1
    out = np.empty((C.shape[0] + keep, C.shape[1]))
    out[: C.shape[0]] = C
    r = C.shape[0]
    for j in order[:keep]:
        out[r] = B[:, j] / s[j]
        r += 1
    return out


def column_scale(problem: HQPProblem) -> Array:
    """``S``: ``x = S y`` equilibrates the columns of the stacked (normalised) levels.

    Twist and joint variables mix units (a rotation moves a point by its lever arm,
    millimetres here), so the levels' singular values spread over decades. The
    solvers' regularisation and tolerances are absolute: DAQP's ``rho`` weighed on
    the small-lever directions (1.3e-6 relative off on the RCM/path stack, 8e-8 in
    ``y``), as did ProxQP's and OSQP's ``eps_abs`` (1e-5). Scaling the variables
    changes none of the definition: bounds, rows, and the ``||x||^2`` of the damping
    and minimum-norm terms are all written in ``y``. A level's rows are its equality
    and its inequality rows together.
    """
    return problem.scale


def scale_of(levels: Sequence[Level], n: int) -> Array:
    """:func:`column_scale` of ``levels`` (all taking part) over ``n`` variables."""
    if not levels:
        return np.ones(n)
    G, _, _, ends = stacked_inequalities(levels, n)
    return np.asarray(level_scale_kernel(tuple(lv.J for lv in levels), G, ends, SCALE_SPREAD))


def kept_bounds(lower: Array, upper: Array, Gx: Array) -> tuple[Array, Array]:
    """The bounds the levels below keep on inequality rows with bounds ``lower``, ``upper`` that
    their level left at ``Gx = G x*``: ``min(lower, Gx)``, ``max(upper, Gx)`` (a met row within its
    bounds, a violated one no worse)."""
    return np.minimum(lower, Gx), np.maximum(upper, Gx)


def stacked_inequalities(levels: Sequence[Level], n: int) -> tuple[Array, Array, Array, NDArray[np.int64]]:
    """The inequality rows of ``levels`` stacked: ``(G, lower, upper, ends)``, level ``i``'s rows
    ``ends[i]:ends[i + 1]`` (the form the compiled kernels read)."""
    counts = [lv.inequalities.shape[0] for lv in levels]
    if not any(counts):
        G, lower, upper = no_rows(n)
        return G, lower, upper, no_ends(len(levels))
    bounds = [lv.bounds for lv in levels]
    return (
        np.concatenate([lv.inequalities for lv in levels]),
        np.concatenate([lo for lo, _ in bounds]),
        np.concatenate([up for _, up in bounds]),
        np.concatenate(([0], np.cumsum(counts))).astype(np.int64),
    )


@cache
def no_ends(count: int) -> NDArray[np.int64]:
    """The ``ends`` of :func:`stacked_inequalities` for ``count`` levels without inequality rows
    (shared: never written)."""
    return np.zeros(count + 1, np.int64)


@kernel
def level_scale_kernel(Js: tuple[Array, ...], G: Array, ends: NDArray[np.int64], spread: float) -> Array:
    """:func:`column_scale` of the levels ``Js`` with their inequality rows ``G[ends[i]:ends[i + 1]]``
    (:func:`stacked_inequalities`)."""
    sq = np.zeros(Js[0].shape[1])
    for lv in range(len(Js)):
        J, Gl = Js[lv], G[ends[lv] : ends[lv + 1]]
        w = 1.0 / max(_sum_squares(J) + _sum_squares(Gl), 1e-300)
        _add_squares(sq, J, w)
        _add_squares(sq, Gl, w)
    return _equilibrated(sq, spread)


@kernel
def _sum_squares(M: Array) -> float:
    """``sum M^2`` (as ``np.sum(M * M)``, without the temporary)."""
    total = 0.0
    for i in range(M.shape[0]):
        for j in range(M.shape[1]):
            total += M[i, j] * M[i, j]
    return total


@kernel
def _add_squares(sq: Array, M: Array, w: float) -> None:
    """``sq[j] += w * sum_i M[i, j]^2``: one level's normalised column norms, squared."""
    for i in range(M.shape[0]):
        for j in range(M.shape[1]):
            sq[j] += w * M[i, j] * M[i, j]


@kernel
def _equilibrated(sq: Array, spread: float) -> Array:
    """``S`` from the squared column norms ``sq`` of the stacked normalised levels."""
    n = sq.shape[0]
    norms = np.sqrt(sq)
    top = norms.max() if n else 0.0
    if top == 0.0:
        return np.ones(n)
    norms = np.maximum(norms, spread * top)  # columns the levels barely use: bounded
    S = 1.0 / norms
    return S * np.exp(-np.log(S).sum() / n)  # geometric mean 1


def violation(x: Array, lower: Array, upper: Array, G: Array, g_lower: Array, g_upper: Array) -> float:
    """:meth:`HQPProblem.violation` of explicit bounds (``+-inf`` where there is none)."""
    return float(violation_kernel(x, lower, upper, G, g_lower, g_upper))


@kernel
def violation_kernel(x: Array, lower: Array, upper: Array, G: Array, g_lower: Array, g_upper: Array) -> float:
    """:meth:`HQPProblem.violation`: the worst of ``max(lo - v, v - up) / (1 + |finite bound|)`` over
    ``v = [x; G x]`` (the smaller finite bound's magnitude of each row), or 0."""
    worst = 0.0
    for i in range(x.shape[0] + G.shape[0]):
        if i < x.shape[0]:
            v, lo, up = x[i], lower[i], upper[i]
        else:
            r = i - x.shape[0]
            v = 0.0
            for j in range(x.shape[0]):
                v += G[r, j] * x[j]
            lo, up = g_lower[r], g_upper[r]
        gap = max(lo - v, v - up)
        if gap > 0.0:
            bound = np.inf
            if np.isfinite(lo):
                bound = abs(lo)
            if np.isfinite(up):
                bound = min(bound, abs(up))
            worst = max(worst, gap / (1.0 + (bound if np.isfinite(bound) else 0.0)))
    return worst


def checked_result(result: HQPResult, problem: HQPProblem, solver: str) -> HQPResult:
    """Guard the contract: a finite x of the right shape, feasible when "ok"."""
    x = result.x
    if x.shape != (problem.n,) or not math.isfinite(float(x.sum())):
        return HQPResult(np.zeros(problem.n), "failed", f"{solver}: returned a non-finite point", 0)
    why = infeasibility(problem, x) if result.ok else ""
    if why:
        return failure(problem, np.zeros(problem.n), "failed", f"{solver}: {why}", 0)
    return result


def infeasibility(problem: HQPProblem, x: Array) -> str:
    """Why a solver's ``x`` is not acceptable ("" if it is finite and feasible)."""
    if not math.isfinite(float(x.sum())):
        return "returned a non-finite point"
    gap = problem.violation(x)
    return f"returned a point violating the hard constraints by {gap:.2e}" if gap > FEASIBILITY_TOL else ""


def _finite_or_zero(x: Array) -> Array:
    return x if np.all(np.isfinite(x)) else np.zeros_like(x)


def _finite_matrix(name: str, value: ArrayLike) -> Array:
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidArgumentError(name, "a finite 2-D array", value) from None
    if a.ndim != 2 or not np.all(np.isfinite(a)):
        raise InvalidArgumentError(name, "a finite 2-D array", value)
    return a


def _finite_vector(name: str, value: ArrayLike, size: int) -> Array:
    a = _bound_vector(name, value)
    if a.shape != (size,) or not np.all(np.isfinite(a)):
        raise InvalidArgumentError(name, f"a finite array of shape ({size},)", value)
    return a


def _optional_bound(name: str, value: ArrayLike | None) -> Array | None:
    return None if value is None else _bound_vector(name, value)


def _bound_vector(name: str, value: ArrayLike) -> Array:
    """A 1-D float array without NaN (``+-inf`` allowed)."""
    try:
        a = np.array(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise InvalidArgumentError(name, "a 1-D array of numbers", value) from None
    if np.any(np.isnan(a)):
        raise InvalidArgumentError(name, "a 1-D array without NaN", value)
    return a


def _filled(name: str, value: Array | None, size: int, default: float) -> Array:
    if value is None:
        return np.full(size, default)
    if value.shape != (size,):
        raise InvalidArgumentError(name, f"an array of shape ({size},)", value.shape)
    return value
