"""DAQP's native hierarchical mode (``break_points``).

One DAQP problem holds the whole hierarchy: level 0 (hard) is the box, as simple
bounds, and the rows ``g_lower <= G x <= g_upper``; each task level is the soft
rows ``w J x = w t`` (``blower = bupper``), plus ``mu I x = 0`` in the same level
if it is damped; the last level is ``I x = 0`` (minimum norm). DAQP solves the levels
in order, each as the least-distance problem

    min  1/2 ||x||^2 + 1/(2 rho) ||s||^2     (s: the level's slacks; the levels above
                                             hardened at the slacks they reached)

The problem is written in ``y = x / S`` (:func:`~qpucm.hierarchy.hqp.column_scale`)
and each task level divided by its norm, neither of which changes a minimiser: ``rho``
is then relative to the levels (without it, 1.3e-6 relative off on the RCM/path
stack of the paper's scenarios, where rotations act through millimetre lever arms).

What the hierarchical mode turned out to do, checked on DAQP 0.11:

- ``H=None`` (a pure least-distance problem) is what the hierarchical mode is made
  for, but ``daqp.Model.setup`` of 0.11 rejects it (``daqp.solve`` accepts it);
  ``H = I, f = 0`` is the same problem. The ``||x||^2`` term resolves every level's
  remaining freedom, so the answer is the minimum-norm one even without the
  explicit ``I x = 0`` level (kept: it is the definition, and costs little);
- the level's slack norm is ``w^2 ||J x - t||^2 + mu^2 ||x||^2`` only after
  ``Model.soft_weights`` is called; without it DAQP weighs each soft row by its
  *normalised* residual, a different least-squares problem (the ``mu I`` rows then
  weigh as much as unit rows);
- a level is hardened at the slacks it reached only where they exceed
  ``primal_tol`` (default 1e-6); below, at its target. With ``primal_tol`` 1e-10 the
  result matches the exact projection form to about 1e-8 relative even though each
  level carries a ``rho ||x||^2`` term (``rho`` 1e-6, DAQP's default);
- it is still a regularised solve: a direction whose singular value (in what the
  levels above leave, after scaling) is below about 1e-3 is damped rather than met
  (``rho / sigma^2`` is no longer small); the cascade meets it exactly. Task records
  are reduced and damped near singularities (docs/design.md), which keeps them clear of it;
- smaller ``rho`` is worse, not better: the working-set factorisation degrades as
  ``1/rho`` (hard bounds violated by 2e-8 at ``rho`` 1e-9, 2e-7 at 1e-10) and
  infeasible levels start to fail. A second, proximal pass (``f = -x``) fails on
  active bounds (degenerate start), so there is none; the bounds are clipped at the
  end (DAQP leaves them violated by up to about 1e-9);
- a damped level hardens its ``mu I x = 0`` rows too, which fixes ``x`` completely.
  That is right for the last level but not for a damped level in the middle (the
  definition keeps only ``J x``): the hierarchy is cut after each damped level, and
  the next part starts with ``C x = C x*`` (the levels above, as independent rows)
  in its level 0;
- when a level fails (also when the hard constraints are infeasible) DAQP returns
  exit flag 3 and the point before that level, without saying which one: the failing
  level is then found by solving the hard constraints alone and the hierarchy cut
  after each level.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from .._jit import kernel
from .hqp import (
    FEASIBILITY_TOL,
    Array,
    ExplicitBounds,
    HQPProblem,
    HQPResult,
    Level,
    Status,
    _violation_kernel,
    column_scale,
    extend_basis,
    failure,
    infeasibility,
    level_label,
    require,
    scale_of,
)
from .level_solvers import daqp_code

RHO_SOFT = 1e-6
"""DAQP's soft-constraint weight ``rho`` in the hierarchical mode (see the module docstring)."""

SETTINGS = {"rho_soft": RHO_SOFT, "primal_tol": 1e-10, "iter_limit": 10_000}

LEVEL_FAILED = 3
"""DAQP's exit flag when a level of a hierarchy failed (the previous point is returned)."""

OK_FLAGS = (1, 2)


class Segment(NamedTuple):
    """Consecutive levels solved in one hierarchical call; only the last may be damped."""

    levels: tuple[tuple[int, Level], ...]
    min_norm: bool

    def head(self, count: int) -> Segment:
        """The first ``count`` levels, without the minimum-norm level."""
        return Segment(self.levels[:count], False)


def segments(problem: HQPProblem) -> list[Segment]:
    """The active levels cut after each damped level; the last part ends with ``min ||x||``
    unless its last level is damped (its solution is then unique already)."""
    parts: list[Segment] = []
    current: list[tuple[int, Level]] = []
    for item in problem.active:
        current.append(item)
        if item[1].damping > 0.0:
            parts.append(Segment(tuple(current), False))
            current = []
    if current or not parts:
        parts.append(Segment(tuple(current), True))
    return parts


class Stack(NamedTuple):
    """One DAQP problem over ``y = x / S``: ``blower <= [y; A y] <= bupper`` split by ``break_points``."""

    A: Array
    bupper: Array
    blower: Array
    break_points: NDArray[np.int32]
    S: Array
    shape: tuple[tuple[int, ...], tuple[int, ...]]

    @staticmethod
    def of(problem: HQPProblem, segment: Segment, C: Array, d: Array) -> Stack:
        """Level 0: box (simple bounds), ``G`` rows and ``C x = d``; then the levels.

        In the variables ``y = x / S`` (see :func:`column_scale`); each task level is
        divided by its norm, which changes none of its minimisers.
        """
        levels = [level for _, level in segment.levels]
        return Stack.build(
            problem.n,
            [lv.J for lv in levels],
            [lv.target for lv in levels],
            [lv.weight for lv in levels],
            [lv.damping for lv in levels],
            problem.G,
            problem.g_upper,
            problem.g_lower,
            problem.lower,
            problem.upper,
            column_scale(problem),
            segment.min_norm,
            C,
            d,
        )

    @staticmethod
    def build(
        n: int,
        Js: list[Array],
        targets: list[Array],
        weights: list[float],
        dampings: list[float],
        G: Array,
        g_upper: Array,
        g_lower: Array,
        lower: Array,
        upper: Array,
        S: Array,
        min_norm: bool,
        C: Array | None = None,
        d: Array | None = None,
    ) -> Stack:
        """The stack of the given levels (all taking part) over the hard constraints, ``C x = d``
        in level 0 (see :meth:`of`); compiled in :func:`_assemble`."""
        count = len(Js)
        if count == 0:  # a placeholder level the kernel skips (it needs one to type the tuple)
            Js, targets, weights, dampings = [np.zeros((0, n))], [np.zeros(0)], [1.0], [0.0]
        C = np.zeros((0, n)) if C is None else C
        d = np.zeros(0) if d is None else d
        A, bu, bl, breaks = _assemble(
            G, g_upper, g_lower, C, d, tuple(Js), tuple(targets), np.array(weights), np.array(dampings),
            count, lower, upper, S, min_norm,
        )  # fmt: skip
        return Stack(A, bu, bl, breaks, S, (A.shape, tuple(breaks.tolist())))

    @property
    def signature(self) -> tuple[tuple[int, ...], tuple[int, ...]]:
        """What must match for a workspace to be updated rather than set up again."""
        return self.shape


@kernel
def _assemble(
    G: Array,
    g_upper: Array,
    g_lower: Array,
    C: Array,
    d: Array,
    Js: tuple[Array, ...],
    ts: tuple[Array, ...],
    weights: Array,
    dampings: Array,
    levels: int,
    lower: Array,
    upper: Array,
    S: Array,
    min_norm: bool,
) -> tuple[Array, Array, Array, NDArray[np.int32]]:
    """The rows and bounds of :meth:`Stack.of` in ``y = x / S``, and DAQP's break points.

    Level 0: the box as simple bounds (the first ``n`` bounds), then ``G`` and ``C x = d``;
    each level ``w J x = w t`` and, if damped, ``mu I x = 0`` (the slack norm is the level's
    objective), divided by the rows' norm (undamped, the weight cancels); then ``I x = 0`` if
    ``min_norm``. An empty ``A`` gets one free row (DAQP's setup needs one).
    """
    n = S.shape[0]
    count = G.shape[0] + C.shape[0]
    for lv in range(levels):
        count += Js[lv].shape[0] + (n if dampings[lv] > 0.0 else 0)
    if min_norm:
        count += n
    free = count == 0
    rows = max(count, 1)
    A = np.zeros((rows, n))
    bu = np.zeros(n + rows)
    bl = np.zeros(n + rows)
    ends = np.zeros(levels + 1 + (1 if min_norm else 0), np.int32)
    bu[:n] = upper / S
    bl[:n] = lower / S
    r = 0
    for i in range(G.shape[0]):
        A[r] = G[i] * S
        bu[n + r], bl[n + r] = g_upper[i], g_lower[i]
        r += 1
    for i in range(C.shape[0]):
        A[r] = C[i] * S
        bu[n + r] = bl[n + r] = d[i]
        r += 1
    if free:
        A[0, 0] = 1.0
        bu[n], bl[n] = np.inf, -np.inf
        r = 1
    ends[0] = n + r
    for lv in range(levels):
        JS, t = Js[lv] * S, ts[lv]
        if dampings[lv] > 0.0:
            w, mu = weights[lv], dampings[lv]
            c = 1.0 / max(np.sqrt(w * w * np.sum(JS * JS) + mu * mu * np.sum(S * S)), 1e-300)
            for i in range(JS.shape[0]):
                A[r] = c * w * JS[i]
                bu[n + r] = bl[n + r] = c * w * t[i]
                r += 1
            for j in range(n):
                A[r, j] = c * mu * S[j]  # bounds stay 0
                r += 1
        else:
            c = 1.0 / max(np.sqrt(np.sum(JS * JS)), 1e-300)
            for i in range(JS.shape[0]):
                A[r] = c * JS[i]
                bu[n + r] = bl[n + r] = c * t[i]
                r += 1
        ends[lv + 1] = n + r
    if min_norm:
        for j in range(n):
            A[r, j] = S[j]
            r += 1
        ends[levels + 1] = n + r
    return A, bu, bl, ends


class Workspace:
    """A reused ``daqp.Model``: ``setup`` when the problem's shape changes, ``update``
    otherwise (which keeps the previous working set of level 0: a warm start)."""

    def __init__(self, daqp: Any) -> None:
        self._daqp = daqp
        self._model: Any = None
        self._signature: object = None

    def solve(self, stack: Stack) -> tuple[int, Array | None]:
        """Exit flag and point ``x = S y`` of the hierarchical solve."""
        try:
            flag = self._load(stack)
            if flag < 0:
                return flag, None
            y, _, flag, _ = self._model.solve()
            return int(flag), stack.S * np.asarray(y)
        except Exception:  # DAQP's own errors are numerical trouble; start afresh next time
            self._model = None
            return -8, None

    def _load(self, stack: Stack) -> int:
        n = stack.A.shape[1]
        bu, bl = stack.bupper.copy(), stack.blower.copy()
        if self._model is not None and self._signature == stack.signature:
            return int(self._model.update(A=stack.A, bupper=bu, blower=bl))
        model = self._daqp.Model()
        model.settings = SETTINGS
        sense = np.zeros(bu.shape[0], dtype=np.int32)
        flag, _ = model.setup(np.eye(n), np.zeros(n), stack.A, bu, bl, sense, stack.break_points)
        if flag < 0:  # a failed setup leaves a model that must not be touched again
            self._model = None
            return int(flag)
        rho = np.full(bu.shape[0], RHO_SOFT)
        model.soft_weights(rho_l=rho, rho_u=rho.copy())
        self._model, self._signature = model, stack.signature
        return int(flag)


class DaqpHierarchical:
    """The ``"daqp-hierarchical"`` solver path (see the module docstring)."""

    name = "daqp-hierarchical"

    def __init__(self) -> None:
        self._daqp = require("daqp", "daqp", self.name)
        self._workspaces: dict[int, Workspace] = {}

    def solve(self, problem: HQPProblem) -> HQPResult:
        """Each segment in one hierarchical solve, the levels above it fixed in its level 0."""
        n = problem.n
        x = np.zeros(n)
        C = np.zeros((0, n))
        parts = segments(problem)
        for key, segment in enumerate(parts):
            if C.shape[0] == n:
                break  # nothing left to choose
            stack = Stack.of(problem, segment, C, C @ x)
            flag, x_new = self._workspaces.setdefault(key, Workspace(self._daqp)).solve(stack)
            if not _usable(problem, flag, x_new):  # once more from a cold start, then find out why
                self._workspaces[key] = Workspace(self._daqp)
                flag, x_new = self._workspaces[key].solve(stack)
            if not _usable(problem, flag, x_new):
                return self._diagnose(problem, segment, C, x, flag, x_new)
            assert x_new is not None
            x = np.clip(x_new, problem.lower, problem.upper)
            if key + 1 < len(parts):  # the next part keeps what this one reached
                for _, level in segment.levels:
                    C = extend_basis(C, level.J)
        return HQPResult(x, "ok", "", len(problem.levels))

    def _diagnose(
        self, problem: HQPProblem, segment: Segment, C: Array, x_prev: Array, flag: int, x_new: Array | None
    ) -> HQPResult:
        """Which level failed: the hard constraints alone, then the segment cut after each level."""
        if C.shape[0] == 0:
            hard_flag, _ = Workspace(self._daqp).solve(Stack.of(problem, Segment((), False), C, np.zeros(0)))
            if hard_flag not in OK_FLAGS:
                status: Status = "infeasible" if hard_flag in (-1, LEVEL_FAILED) else "failed"
                message = f"{self.name} level 0 (hard constraints): exit {daqp_code(hard_flag)}"
                return failure(problem, np.zeros(problem.n), status, message, 0)
        x, before = x_prev, x_prev
        for count, (index, _) in enumerate(segment.levels, start=1):
            head_flag, x_head = Workspace(self._daqp).solve(Stack.of(problem, segment.head(count), C, C @ x_prev))
            if not _usable(problem, head_flag, x_head):
                return self._failed(problem, index, head_flag, x_head, x)
            assert x_head is not None
            x, before = x_head, x
        if segment.min_norm:
            return self._failed(problem, None, flag, x_new, x)
        return self._failed(problem, segment.levels[-1][0], flag, x_new, before)  # not reproduced when cut

    def _failed(self, problem: HQPProblem, index: int | None, flag: int, x_bad: Array | None, x: Array) -> HQPResult:
        label = level_label(problem, index)
        why = infeasibility(problem, x_bad) if flag in OK_FLAGS and x_bad is not None else ""
        detail = f" but {why}" if why else ""
        solved = len(problem.levels) if index is None else index
        return failure(problem, x, "failed", f"{self.name} {label}: exit {daqp_code(flag)}{detail}", solved)


class DirectSolve:
    """:class:`DaqpHierarchical` for the controller's common case, without its layers.

    The same definition, cuts and workspace reuse (so the same answer), over plain arrays:
    the levels cut after each damped one, each part in one DAQP solve, the levels above
    fixed in its level 0. Returns None whenever anything is unusual (a DAQP exit other
    than optimal, a non-finite or infeasible point): the caller then takes the full
    :class:`DaqpHierarchical` path, which retries from a cold start and says what failed.
    """

    def __init__(self) -> None:
        self._daqp = require("daqp", "daqp", DaqpHierarchical.name)
        self._workspaces: list[Workspace] = []

    def solve(
        self,
        n: int,
        Js: list[Array],
        targets: list[Array],
        weights: list[float],
        dampings: list[float],
        hard: ExplicitBounds,
    ) -> Array | None:
        """``x`` (n,) for the levels taking part (weight > 0, rows > 0; in priority order) under
        ``hard = (lower, upper, G, g_lower, g_upper)``, or None (see the class docstring)."""
        lower, upper, G, g_lower, g_upper = hard
        S = scale_of(Js, n)
        cuts = [i + 1 for i, mu in enumerate(dampings) if mu > 0.0]
        if not cuts or cuts[-1] != len(Js):
            cuts.append(len(Js))  # the last part ends with min ||x||
        x = np.zeros(n)
        C = np.zeros((0, n))
        start = 0
        for part, end in enumerate(cuts):
            if C.shape[0] == n:
                break  # nothing left to choose
            min_norm = end == len(Js) and not (end and dampings[end - 1] > 0.0)
            sl = slice(start, end)
            stack = Stack.build(
                n, Js[sl], targets[sl], weights[sl], dampings[sl], G, g_upper, g_lower, lower, upper, S, min_norm,
                C, C @ x,
            )  # fmt: skip
            x_part = self.solve_part(part, stack, hard)
            if x_part is None:
                return None
            x = x_part
            if end < len(Js):
                for J in Js[sl]:
                    C = extend_basis(C, J)
            start = end
        return x

    def solve_part(self, part: int, stack: Stack, hard: ExplicitBounds) -> Array | None:
        """The solve of one part (``part`` 0 is a stack needing no cut), checked and clipped to the
        box; None if DAQP did not succeed or the point is not feasible."""
        if part == len(self._workspaces):
            self._workspaces.append(Workspace(self._daqp))
        flag, x = self._workspaces[part].solve(stack)
        if flag not in OK_FLAGS or x is None:
            return None
        clipped = _feasible_clipped(x, *hard, FEASIBILITY_TOL)
        return clipped if clipped.shape[0] else None


@kernel
def _feasible_clipped(
    x: Array, lower: Array, upper: Array, G: Array, g_lower: Array, g_upper: Array, tol: float
) -> Array:
    """``x`` clipped to the box if it is finite and meets the hard constraints within ``tol``
    (:func:`~qpucm.hierarchy.hqp.violation`), else an empty array."""
    for i in range(x.shape[0]):
        if not np.isfinite(x[i]):
            return np.zeros(0)
    if _violation_kernel(x, lower, upper, G, g_lower, g_upper) > tol:
        return np.zeros(0)
    return np.minimum(np.maximum(x, lower), upper)


def _usable(problem: HQPProblem, flag: int, x: Array | None) -> bool:
    """A successful exit with a finite point that meets the hard constraints."""
    return flag in OK_FLAGS and x is not None and not infeasibility(problem, x)
