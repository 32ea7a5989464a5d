"""DAQP's native hierarchical mode (``break_points``).

One DAQP problem holds the whole hierarchy: level 0 (hard) is the box, as simple
bounds, and the rows ``g_lower <= G x <= g_upper``; each task level is the soft
rows ``w J x = w t`` (``blower = bupper``) and ``w l <= w G x <= w u`` (its inequality
rows, ``blower < bupper``: the slack of such a row is its violation, 0 inside the
bounds), plus ``mu I x = 0`` in the same level if it is damped; the last level is
``I x = 0`` (minimum norm). DAQP solves the levels in order, each as the
least-distance problem

    min  1/2 ||x||^2 + 1/(2 rho) ||s||^2     (s: the level's slacks; the levels above
                                             hardened at the slacks they reached)

The problem is written in ``y = x / S`` (:func:`~qpucm.hierarchy.hqp.column_scale`)
and each task level (its equality and inequality rows together) divided by its norm,
neither of which changes a minimiser: ``rho``
is then relative to the levels (without it, 1.3e-6 relative off on the RCM/path
stack of the paper's scenarios, where rotations act through millimetre lever arms).

What the hierarchical mode turned out to do, checked on DAQP 0.11:

- ``H=None`` (a pure least-distance problem) is what the hierarchical mode is made
  for, but ``daqp.Model.setup`` of 0.11 rejects it (``daqp.solve`` accepts it);
  ``H = I, f = 0`` is the same problem. That term is ``||y||^2`` in the scaled
  variables (below), not ``||x||^2``: the explicit ``I x = 0`` level (in ``x``) gives
  the minimum-norm answer, and where it cannot act (dependent rows, below) the
  ``||y||^2`` term decides instead, which is not the definition;
- the level's slack norm is ``w^2 ||J x - t||^2 + mu^2 ||x||^2`` only after
  ``Model.soft_weights`` is called; without it DAQP weighs each soft row by its
  *normalised* residual, a different least-squares problem (the ``mu I`` rows then
  weigh as much as unit rows);
- a level is hardened at the slacks it reached only where they exceed
  ``primal_tol`` (default 1e-6); below, at its target. An inequality row is hardened
  on the side it violated only (``daqp_hiqp`` shifts ``blower`` or ``bupper`` by the
  slack): a row below its lower bound gets ``G_i x* <= G_i x <= u_i``, a met row keeps
  ``l_i <= G_i x <= u_i``, which is the rule of :mod:`.hqp` for the levels below
  (checked against the cascade in the tests). With ``primal_tol`` 1e-10 the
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
  the next part starts with ``C x = C x*`` (the equality rows above, as independent
  rows) and the inequality rows above, with the bounds widened to contain ``x*``
  (:class:`Kept`), in its level 0;
- the point a part reached is often a degenerate vertex of what it keeps for the next
  part (more rows tight than variables: the equality rows ``C``, inequality rows met at
  their bounds or violated ones at the value reached, active box bounds). DAQP's level
  0 of the next part then found it, but the next level failed (exit 3) on 10 of 240
  random stacks with inequality rows (113 of them cut after a damped level); a second
  retry with ``primal_tol`` 1e-8 (:data:`AFTER_CUT_SETTINGS`) solved all ten, and
  agrees with the cascade to 5e-8. It is only a retry, so that every other result keeps
  the tighter tolerance. Widening the kept bounds by a margin instead (1e-9 relative)
  ended most failures but moved ``x`` by up to 3e-6 where a kept row barely reaches
  into what is left;
- the minimum-norm level does not act when the rows hardened above it are not independent
  (the robot stacks: ``rcm``, ``path_following`` and ``no_spin``'s 3 rows give 8 rows of rank
  6 over 7 joints): the answer is then the minimum of ``||y||``, not of ``||x||``, and the
  self-motion differed from the cascade's by up to 30 % on the Panda. Such a part ends without
  it, and the minimum-norm level is a part of its own over the independent rows ``C`` it keeps
  (:func:`min_norm_apart`; where the rows fix ``x`` entirely, there is nothing to choose): in
  closed form, ``x = C^T C x*``, where that meets the hard
  constraints and nothing else is kept (:func:`minimum_norm_point`), else one more DAQP solve.
  The self-motion then agrees with the cascade to about 1e-7;
- when a level fails (also when the hard constraints are infeasible) DAQP returns
  exit flag 3 and the point before that level, without saying which one: the failing
  level is then found by solving the hard constraints alone and the hierarchy cut
  after each level.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from .._jit import kernel
from .hqp import (
    FEASIBILITY_TOL,
    SCALE_SPREAD,
    Array,
    ExplicitBounds,
    HQPProblem,
    HQPResult,
    Level,
    QPStatus,
    column_scale,
    extend_basis,
    extend_basis_kernel,
    failure,
    infeasibility,
    kept_bounds,
    level_label,
    level_scale_kernel,
    no_ends,
    no_rows,
    require,
    stacked_inequalities,
    violation_kernel,
)
from .level_solvers import daqp_code
from .linalg import matvec
from .projection import hierarchy_kernel

RHO_SOFT = 1e-6
"""DAQP's soft-constraint weight ``rho`` in the hierarchical mode (see the module docstring)."""

ZERO_TOL = 1e-11
"""DAQP's ``zero_tol``: its setup reads a row of squared norm below it as a zero row, and calls the
problem infeasible (exit -1) if that row's bounds exclude 0. :func:`_assemble_part` writes such a task
row as a zero row whose bounds contain 0 (what it asks of ``x`` is below round-off)."""

SETTINGS = {"rho_soft": RHO_SOFT, "primal_tol": 1e-10, "zero_tol": ZERO_TOL, "iter_limit": 10_000}

AFTER_CUT_SETTINGS = {**SETTINGS, "primal_tol": 1e-8}
"""The settings of a second retry of a part after a cut (see the module docstring)."""

LEVEL_FAILED = 3
"""DAQP's exit flag when a level of a hierarchy failed (the previous point is returned)."""

OK_FLAGS = (1, 2)

CLOSED_FORM_TOL = 1e-12
"""How far (relative, as :func:`~qpucm.hierarchy.hqp.violation`) the closed-form point may be outside a
constraint and still be taken as the answer (round-off: the QP's own point is then the same to 1e-12)."""

DROPPED_TOL = 1e-10
"""The largest singular value a level's rank may leave out for the closed form (round-off of rows that
depend on the levels above; a larger one is a direction the QP acts on)."""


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


class Kept(NamedTuple):
    """What the parts above a cut keep for the next one, in ``x``: ``C x = C x*`` (``C``: an
    orthonormal basis of their equality rows) and their inequality rows ``G`` with the bounds
    widened to contain ``x*`` (:func:`~qpucm.hierarchy.hqp.kept_bounds`)."""

    C: Array
    G: Array
    g_lower: Array
    g_upper: Array

    @staticmethod
    def nothing(n: int) -> Kept:
        """Nothing kept (the first part)."""
        return Kept(np.zeros((0, n)), np.zeros((0, n)), np.zeros(0), np.zeros(0))

    @property
    def empty(self) -> bool:
        """True if nothing is kept: level 0 is the hard constraints alone."""
        return self.C.shape[0] == 0 and self.G.shape[0] == 0

    def after(self, levels: Sequence[Level], x: Array) -> Kept:
        """This and what ``levels`` (a part) leave at its solution ``x``."""
        C = self.C
        for level in levels:
            C = extend_basis(C, level.J)
        G, lower, upper, _ = stacked_inequalities(levels, x.shape[0])
        if G.shape[0] == 0:
            return Kept(C, self.G, self.g_lower, self.g_upper)
        Gx = G @ x
        lower, upper = kept_bounds(lower, upper, Gx)
        return Kept(
            C, np.vstack((self.G, G)), np.concatenate((self.g_lower, lower)), np.concatenate((self.g_upper, upper))
        )

    def rows(self, G: Array, g_upper: Array, g_lower: Array) -> tuple[Array, Array, Array]:
        """The hard rows ``(G, g_upper, g_lower)`` with the kept inequality rows below them."""
        if self.G.shape[0] == 0:
            return G, g_upper, g_lower
        return (
            np.vstack((G, self.G)),
            np.concatenate((g_upper, self.g_upper)),
            np.concatenate((g_lower, self.g_lower)),
        )


class LevelArrays(NamedTuple):
    """Levels (all taking part) as the compiled kernels read them: tuples of ``J`` and targets,
    arrays of weights and dampings, and the inequality rows stacked (level ``i``'s are
    ``G[ends[i]:ends[i + 1]]``, :func:`~qpucm.hierarchy.hqp.stacked_inequalities`). Without
    levels, one placeholder level without rows (the kernels need one to type the tuples)."""

    Js: tuple[Array, ...]
    ts: tuple[Array, ...]
    weights: Array
    dampings: Array
    G: Array
    lower: Array
    upper: Array
    ends: NDArray[np.int64]

    @staticmethod
    def of(levels: Sequence[Level], n: int) -> LevelArrays:
        """The arrays of ``levels`` over ``n`` variables."""
        if not levels:
            G, lower, upper = no_rows(n)
            return LevelArrays((G,), (lower,), np.ones(1), np.zeros(1), G, lower, upper, np.zeros(2, np.int64))
        Js, ts, weights, dampings = [], [], [], []
        rows = 0
        for lv in levels:  # one pass: this runs at every control step
            Js.append(lv.J)
            ts.append(lv.target)
            weights.append(lv.weight)
            dampings.append(lv.damping)
            rows += lv.inequalities.shape[0]
        if rows:
            G, lower, upper, ends = stacked_inequalities(levels, n)
        else:
            G, lower, upper = no_rows(n)
            ends = no_ends(len(levels))
        return LevelArrays(tuple(Js), tuple(ts), np.array(weights), np.array(dampings), G, lower, upper, ends)


class DaqpProblem(NamedTuple):
    """One DAQP problem over ``y = x / S``: ``blower <= [y; A y] <= bupper`` split by ``break_points``."""

    A: Array
    bupper: Array
    blower: Array
    break_points: NDArray[np.int32]
    S: Array
    shape: tuple[tuple[int, ...], tuple[int, ...]]

    @staticmethod
    def of(problem: HQPProblem, segment: Segment, kept: Kept, x: Array) -> DaqpProblem:
        """Level 0: box (simple bounds), ``G`` rows, what the parts above ``kept`` (at their
        solution ``x``); then the levels.

        In the variables ``y = x / S`` (see :func:`column_scale`); each task level is
        divided by its norm, which changes none of its minimisers.
        """
        G, g_upper, g_lower = kept.rows(problem.G, problem.g_upper, problem.g_lower)
        return DaqpProblem.build(
            problem.n,
            [level for _, level in segment.levels],
            G,
            g_upper,
            g_lower,
            problem.lower,
            problem.upper,
            column_scale(problem),
            segment.min_norm,
            kept.C,
            kept.C @ x,
        )

    @staticmethod
    def build(
        n: int,
        levels: Sequence[Level],
        G: Array,
        g_upper: Array,
        g_lower: Array,
        lower: Array,
        upper: Array,
        S: Array,
        min_norm: bool,
        C: Array | None = None,
        d: Array | None = None,
    ) -> DaqpProblem:
        """The problem of ``levels`` (all taking part, each with the damping to use) over the hard
        constraints, ``C x = d`` in level 0 (see :meth:`of`); compiled in :func:`_assemble_part`."""
        a = LevelArrays.of(levels, n)
        C = np.zeros((0, n)) if C is None else C
        d = np.zeros(0) if d is None else d
        A, bu, bl, breaks = _assemble_part(
            G, g_upper, g_lower, C, d, a.Js, a.ts, a.G, a.lower, a.upper, a.ends, a.weights, a.dampings,
            0, len(levels), lower, upper, S, min_norm,
        )  # fmt: skip
        return DaqpProblem(A, bu, bl, breaks, S, (A.shape, tuple(breaks.tolist())))

    @property
    def signature(self) -> tuple[tuple[int, ...], tuple[int, ...]]:
        """What must match for a workspace to be updated rather than set up again."""
        return self.shape


@kernel
def _first_part(
    G: Array,
    g_upper: Array,
    g_lower: Array,
    Js: tuple[Array, ...],
    ts: tuple[Array, ...],
    Gl: Array,
    l_lower: Array,
    l_upper: Array,
    ends: NDArray[np.int64],
    weights: Array,
    dampings: Array,
    end: int,
    lower: Array,
    upper: Array,
    spread: float,
    min_norm: bool,
) -> tuple[Array, Array, Array, NDArray[np.int32], Array]:
    """:class:`DirectSolve`'s first part in one call: the column scale ``S`` of all the levels
    (:func:`~qpucm.hierarchy.hqp.column_scale`), then :func:`_assemble_part` of the levels
    ``[0, end)`` with nothing kept; ``(A, bupper, blower, break_points, S)``."""
    n = lower.shape[0]
    S = level_scale_kernel(Js, Gl, ends, spread)
    A, bu, bl, breaks = _assemble_part(
        G, g_upper, g_lower, np.zeros((0, n)), np.zeros(0), Js, ts, Gl, l_lower, l_upper, ends, weights,
        dampings, 0, end, lower, upper, S, min_norm,
    )  # fmt: skip
    return A, bu, bl, breaks, S


@kernel
def _assemble_part(
    G: Array,
    g_upper: Array,
    g_lower: Array,
    C: Array,
    d: Array,
    Js: tuple[Array, ...],
    ts: tuple[Array, ...],
    Gl: Array,
    l_lower: Array,
    l_upper: Array,
    ends: NDArray[np.int64],
    weights: Array,
    dampings: Array,
    start: int,
    end: int,
    lower: Array,
    upper: Array,
    S: Array,
    min_norm: bool,
) -> tuple[Array, Array, Array, NDArray[np.int32]]:
    """The rows and bounds of :meth:`DaqpProblem.of` for the levels ``[start, end)``, in ``y = x / S``,
    and DAQP's break points.

    Level 0: the box as simple bounds (the first ``n`` bounds), then ``G`` and ``C x = d``;
    each level ``w J x = w t``, its inequality rows ``w l <= w G x <= w u`` (``Gl[ends[lv]:
    ends[lv + 1]]`` and their bounds, :class:`LevelArrays`) and, if damped, ``mu I x = 0`` (the
    slack norm is the level's objective), divided by the rows' norm (undamped, the weight
    cancels); then ``I x = 0`` if ``min_norm``. An empty ``A`` gets one free row (DAQP's
    setup needs one).
    """
    n = S.shape[0]
    levels = end - start
    count = G.shape[0] + C.shape[0]
    for lv in range(start, end):
        count += Js[lv].shape[0] + ends[lv + 1] - ends[lv] + (n if dampings[lv] > 0.0 else 0)
    if min_norm:
        count += n
    free = count == 0
    rows = max(count, 1)
    A = np.zeros((rows, n))
    bu = np.zeros(n + rows)
    bl = np.zeros(n + rows)
    breaks = np.zeros(levels + 1 + (1 if min_norm else 0), np.int32)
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
    breaks[0] = n + r
    for lv in range(start, end):
        J, t, w, mu = Js[lv], ts[lv], weights[lv], dampings[lv]
        damped = mu > 0.0
        norm2 = _scaled_squares(J, 0, J.shape[0], S) + _scaled_squares(Gl, ends[lv], ends[lv + 1], S)
        if damped:
            c = 1.0 / max(np.sqrt(w * w * norm2 + mu * mu * np.sum(S * S)), 1e-300)
            cw = c * w
        else:
            c = 1.0 / max(np.sqrt(norm2), 1e-300)
            cw = c
        for i in range(J.shape[0]):
            for j in range(n):
                A[r, j] = cw * (J[i, j] * S[j])
            bu[n + r] = bl[n + r] = cw * t[i]
            _negligible_to_zero(A, bu, bl, n, r)
            r += 1
        for i in range(ends[lv], ends[lv + 1]):
            for j in range(n):
                A[r, j] = cw * (Gl[i, j] * S[j])
            bu[n + r], bl[n + r] = cw * l_upper[i], cw * l_lower[i]  # +-inf stays +-inf (cw > 0)
            _negligible_to_zero(A, bu, bl, n, r)
            r += 1
        if damped:
            for j in range(n):
                A[r, j] = c * mu * S[j]  # bounds stay 0
                r += 1
        breaks[lv - start + 1] = n + r
    if min_norm:
        for j in range(n):
            A[r, j] = S[j]
            r += 1
        breaks[levels + 1] = n + r
    return A, bu, bl, breaks


@kernel
def _negligible_to_zero(A: Array, bu: Array, bl: Array, n: int, r: int) -> None:
    """Row ``r`` of a task level as DAQP reads it: a zero row if its squared norm is below
    :data:`ZERO_TOL`, and then bounds that contain 0 (else DAQP's setup calls it infeasible).

    Such a row arises in a damped level of weight near 0 (the UCM level at ``alpha_obs`` ~ 1e-8,
    whose damping rows outweigh its task rows by 1e4): its pull on ``x`` is below 1e-12 relative."""
    total = 0.0
    for j in range(A.shape[1]):
        total += A[r, j] * A[r, j]
    if total < ZERO_TOL:
        for j in range(A.shape[1]):
            A[r, j] = 0.0
        bl[n + r] = min(bl[n + r], 0.0)
        bu[n + r] = max(bu[n + r], 0.0)


@kernel
def _scaled_squares(M: Array, first: int, last: int, S: Array) -> float:
    """``sum ((M S)[first:last])^2``, without a temporary."""
    total = 0.0
    for i in range(first, last):
        for j in range(M.shape[1]):
            v = M[i, j] * S[j]
            total += v * v
    return total


class Workspace:
    """A reused ``daqp.Model``: ``setup`` when the problem's shape changes, ``update``
    otherwise (which keeps the previous working set of level 0: a warm start)."""

    def __init__(self, daqp: Any, settings: dict[str, float] = SETTINGS) -> None:
        self._daqp = daqp
        self._settings = settings
        self._model: Any = None
        self._signature: object = None

    def solve(self, qp: DaqpProblem) -> tuple[int, Array | None]:
        """Exit flag and point ``x = S y`` of the hierarchical solve."""
        try:
            flag = self._load(qp)
            if flag < 0:
                return flag, None
            y, _, flag, _ = self._model.solve()
            return int(flag), qp.S * np.asarray(y)
        except Exception:  # DAQP's own errors are numerical trouble; start afresh next time
            self._model = None
            return -8, None

    def _load(self, qp: DaqpProblem) -> int:
        n = qp.A.shape[1]
        bu, bl = qp.bupper.copy(), qp.blower.copy()
        if self._model is not None and self._signature == qp.signature:
            return int(self._model.update(A=qp.A, bupper=bu, blower=bl))
        model = self._daqp.Model()
        model.settings = self._settings
        sense = np.zeros(bu.shape[0], dtype=np.int32)
        flag, _ = model.setup(np.eye(n), np.zeros(n), qp.A, bu, bl, sense, qp.break_points)
        if flag < 0:  # a failed setup leaves a model that must not be touched again
            self._model = None
            return int(flag)
        rho = np.full(bu.shape[0], RHO_SOFT)
        model.soft_weights(rho_l=rho, rho_u=rho.copy())
        self._model, self._signature = model, qp.signature
        return int(flag)


class DaqpHierarchical:
    """The ``"daqp-hierarchical"`` solver path (see the module docstring)."""

    name = "daqp-hierarchical"

    def __init__(self) -> None:
        self._daqp = require("daqp", "daqp", self.name)
        self._workspaces: dict[int, Workspace] = {}

    def solve(self, problem: HQPProblem) -> HQPResult:
        """Each segment in one hierarchical solve, what the levels above it keep in its level 0."""
        n = problem.n
        x = np.zeros(n)
        kept = Kept.nothing(n)
        parts = segments(problem)
        key = 0
        while key < len(parts):
            segment = parts[key]
            if kept.C.shape[0] == n:
                break  # nothing left to choose
            if segment.min_norm and segment.levels and min_norm_apart(kept.C, tuple(lv.J for _, lv in segment.levels)):
                parts[key : key + 1] = [Segment(segment.levels, False), Segment((), True)]
                segment = parts[key]
            if not segment.levels and kept.G.shape[0] == 0:  # min ||x|| alone: closed form if feasible
                x_mn = minimum_norm_point(
                    kept.C, x, (problem.lower, problem.upper, problem.G, problem.g_lower, problem.g_upper)
                )
                if x_mn.shape[0]:
                    x = x_mn
                    key += 1
                    continue
            qp = DaqpProblem.of(problem, segment, kept, x)
            flag, x_new = self._workspaces.setdefault(key, Workspace(self._daqp)).solve(qp)
            if not _usable(problem, flag, x_new):  # once more from a cold start, then find out why
                self._workspaces[key] = Workspace(self._daqp)
                flag, x_new = self._workspaces[key].solve(qp)
            if not _usable(problem, flag, x_new) and not kept.empty:  # a degenerate level 0: looser
                flag, x_new = Workspace(self._daqp, AFTER_CUT_SETTINGS).solve(qp)
            if not _usable(problem, flag, x_new):
                return self._diagnose(problem, segment, kept, x, flag, x_new)
            assert x_new is not None
            x = np.clip(x_new, problem.lower, problem.upper)
            if key + 1 < len(parts):  # the next part keeps what this one reached
                kept = kept.after([level for _, level in segment.levels], x)
            key += 1
        return HQPResult(x, "ok", "", len(problem.levels))

    def _diagnose(
        self, problem: HQPProblem, segment: Segment, kept: Kept, x_prev: Array, flag: int, x_new: Array | None
    ) -> HQPResult:
        """Which level failed: the hard constraints alone, then the segment cut after each level."""
        if kept.empty:
            hard = DaqpProblem.of(problem, Segment((), False), kept, x_prev)
            hard_flag, _ = Workspace(self._daqp).solve(hard)
            if hard_flag not in OK_FLAGS:
                status: QPStatus = "infeasible" if hard_flag in (-1, LEVEL_FAILED) else "failed"
                message = f"{self.name} level 0 (hard constraints): exit {daqp_code(hard_flag)}"
                return failure(problem, np.zeros(problem.n), status, message, 0)
        x, before = x_prev, x_prev
        for count, (index, _) in enumerate(segment.levels, start=1):
            head_flag, x_head = Workspace(self._daqp).solve(DaqpProblem.of(problem, segment.head(count), kept, x_prev))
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


_NOTHING_KEPT: dict[int, Kept] = {}
"""``Kept.nothing(n)`` by ``n`` (never modified: :meth:`Kept.after` makes new arrays)."""


class DirectSolve:
    """:class:`DaqpHierarchical` for the controller's common case, without its layers.

    The same definition, cuts and workspace reuse (so the same answer), over plain arrays:
    the levels cut after each damped one, each part in one DAQP solve, what the levels above
    keep (:class:`Kept`) in its level 0. Returns None whenever anything is unusual (a DAQP exit
    other than optimal, a non-finite or infeasible point): the caller then takes the full
    :class:`DaqpHierarchical` path, which retries from a cold start and says what failed.
    """

    def __init__(self) -> None:
        self._daqp = require("daqp", "daqp", DaqpHierarchical.name)
        self._workspaces: list[Workspace] = []

    def solve(self, n: int, levels: Sequence[Level], hard: ExplicitBounds) -> Array | None:
        """``x`` (n,) for ``levels`` (those taking part, in priority order, each with the damping
        to use) under ``hard = (lower, upper, G, g_lower, g_upper)``, or None (see the class
        docstring)."""
        lower, upper, G, g_lower, g_upper = hard
        a = LevelArrays.of(levels, n)
        count = len(levels)
        cuts = [i + 1 for i, mu in enumerate(a.dampings.tolist()[:count]) if mu > 0.0]
        if not cuts or cuts[-1] != count:
            cuts.append(count)  # the last part ends with min ||x||
        x = np.zeros(n)
        kept = _NOTHING_KEPT.get(n) or _NOTHING_KEPT.setdefault(n, Kept.nothing(n))
        start = 0
        S = np.ones(n)
        part = 0
        while part < len(cuts):
            end = cuts[part]
            if kept.C.shape[0] == n:
                break  # nothing left to choose
            min_norm = end == count and not (end and levels[end - 1].damping > 0.0)
            basis = row_basis(kept.C, a.Js[start:end]) if min_norm and end > start else None
            if basis is not None and _apart(basis, kept.C.shape[0] + _row_count(a.Js[start:end]), n):
                cuts.append(count)  # min ||x|| in a part of its own (see the module docstring)
                min_norm = False
            else:
                basis = None
            if part == 0:
                A, bu, bl, breaks, S = _first_part(
                    G, g_upper, g_lower, a.Js, a.ts, a.G, a.lower, a.upper, a.ends, a.weights, a.dampings,
                    end, lower, upper, SCALE_SPREAD, min_norm,
                )  # fmt: skip
            else:
                Gh, gu, gl = kept.rows(G, g_upper, g_lower)
                A, bu, bl, breaks = _assemble_part(
                    Gh, gu, gl, kept.C, kept.C @ x, a.Js, a.ts, a.G, a.lower, a.upper, a.ends, a.weights,
                    a.dampings, start, end, lower, upper, S, min_norm,
                )  # fmt: skip
            x_part = self.solve_part(part, DaqpProblem(A, bu, bl, breaks, S, (A.shape, tuple(breaks.tolist()))), hard)
            if x_part is None:
                return None
            x = x_part
            if basis is not None and kept.G.shape[0] == 0 and a.ends[end] == a.ends[start]:
                x_mn = minimum_norm_point(basis, x, hard)  # what the next part gives, where it is feasible
                if x_mn.shape[0]:
                    return x_mn
            if part + 1 < len(cuts):
                kept = kept.after(levels[start:end], x)
            start = end
            part += 1
        return x

    def solve_part(self, part: int, qp: DaqpProblem, hard: ExplicitBounds) -> Array | None:
        """The solve of one part (``part`` 0 is a problem needing no cut), checked and clipped to the
        box; None if DAQP did not succeed or the point is not feasible."""
        if part == len(self._workspaces):
            self._workspaces.append(Workspace(self._daqp))
        flag, x = self._workspaces[part].solve(qp)
        if flag not in OK_FLAGS or x is None:
            return None
        clipped = _feasible_clipped(x, *hard, FEASIBILITY_TOL)
        return clipped if clipped.shape[0] else None


@kernel
def direct_problem(
    Js: tuple[Array, ...],
    ts: tuple[Array, ...],
    fixed: tuple[float, ...],
    weights: Array,
    Gl: Array,
    l_lower: Array,
    l_upper: Array,
    ends: NDArray[np.int64],
    hard: ExplicitBounds,
    damping: tuple[float, float, float, float],
    spread: float,
    build: bool,
    info: Array,
) -> tuple[Array, Array, Array, NDArray[np.int32], Array, Array, Array, bool, bool]:
    """The ``hqp`` backend's step in one call, for levels that all take part: each level's damping
    (the hierarchy's with strict null spaces, :func:`~qpucm.hierarchy.projection.hierarchy_kernel`,
    whose ``(rank, sigma_min, damping, adaptive, dropped)`` land in ``info``, times the level's weight),
    then, if no level but the last is damped, the one DAQP problem of :class:`DirectSolve` (its first part).

    ``fixed``: each level's fixed damping over its weight; ``damping``: the hierarchy's
    ``(rcond, atol, threshold, max_damping)``; ``hard``: ``(lower, upper, G, g_lower, g_upper)``;
    ``build``: False for the dampings alone (the QP cascade's solvers need no DAQP problem).
    Returns ``(A, bupper, blower, break_points, S, C, dampings, whole, adaptive)``; ``whole`` is False
    (and ``A`` has no rows) when a damped level above another needs a cut, or without ``build``; ``adaptive``: whether a
    level's adaptive damping was switched on. ``C`` has rows when the levels' rows are dependent (see
    :func:`min_norm_apart`): the problem then ends without ``min ||x||``, which is ``C^T C x`` after it
    (:func:`minimum_norm_point`) where that is feasible."""
    rcond, atol, threshold, max_damping = damping
    lower, upper, G, g_lower, g_upper = hard
    n = lower.shape[0]
    adaptive = hierarchy_kernel(
        Js, ts, fixed, True, True, False, rcond, atol, threshold, max_damping, np.zeros(n), info
    )
    count = len(Js)
    dampings = weights * info[:, 2]
    whole = build
    for i in range(count - 1):
        if dampings[i] > 0.0:
            whole = False
    min_norm = not dampings[count - 1] > 0.0
    C = np.zeros((0, n))
    rank = 0.0
    for i in range(count):
        rank += info[i, 0]
    # the levels' ranks (the hierarchy kernel's) rule out most steps without the basis: rows that are
    # independent, or that fix x entirely, need no part of their own for min ||x||
    if whole and min_norm and rank < _row_count(Js) and rank < n:
        basis = row_basis(C, Js)
        if _apart(basis, _row_count(Js), n):  # dependent rows: min ||x|| in closed form after the part
            whole, min_norm, C = Gl.shape[0] == 0, False, basis
    if not whole:
        none = np.zeros((0, n)), np.zeros(0), np.zeros(0), np.zeros(0, np.int32), np.ones(n)
        return none[0], none[1], none[2], none[3], none[4], C, dampings, False, adaptive
    A, bu, bl, breaks, S = _first_part(
        G, g_upper, g_lower, Js, ts, Gl, l_lower, l_upper, ends, weights, dampings, count, lower, upper, spread,
        min_norm,
    )  # fmt: skip
    return A, bu, bl, breaks, S, C, dampings, True, adaptive


@kernel
def closed_form_point(
    Js: tuple[Array, ...],
    ts: tuple[Array, ...],
    fixed: tuple[float, ...],
    Gl: Array,
    l_lower: Array,
    l_upper: Array,
    hard: ExplicitBounds,
    damping: tuple[float, float, float, float],
    info: Array,
    x: Array,
) -> tuple[bool, bool]:
    """``(holds, adaptive)``: writes to ``x`` the hierarchy's point (exact projector, strict null spaces, each
    level's damping, the arguments as :func:`direct_problem`'s) clipped to the box, and says whether it is the
    QP's answer (:func:`closed_form_holds`); ``info`` as :func:`direct_problem` writes it."""
    rcond, atol, threshold, max_damping = damping
    lower, upper = hard[0], hard[1]
    x[:] = 0.0
    adaptive = hierarchy_kernel(Js, ts, fixed, True, True, True, rcond, atol, threshold, max_damping, x, info)
    holds = closed_form_holds(x, info, Gl, l_lower, l_upper, hard)
    for i in range(x.shape[0]):
        x[i] = min(max(x[i], lower[i]), upper[i])
    return holds, adaptive


@kernel
def closed_form_holds(v: Array, info: Array, Gl: Array, l_lower: Array, l_upper: Array, hard: ExplicitBounds) -> bool:
    """Whether the hierarchy kernel's point ``v`` (exact projector, strict null spaces, each level with the
    damping DAQP is given) is the hierarchical QP's answer. It is the minimum-norm lexicographic least-squares
    point of the levels' equality rows (a damped level's ``mu^2 ||x||^2`` included: the point of the levels
    above is orthogonal to what they leave), so it is the answer wherever it also meets the levels' inequality
    rows and the hard constraints (to :data:`CLOSED_FORM_TOL`), and no level's rank left out a singular value
    above :data:`DROPPED_TOL` (a direction the QP would act on and the projection drops). Never for a
    non-finite ``v`` (the violation test reads NaN as met)."""
    for i in range(v.shape[0]):
        if not np.isfinite(v[i]):
            return False
    for lv in range(info.shape[0]):
        if info[lv, 4] > DROPPED_TOL:
            return False
    lower, upper, G, g_lower, g_upper = hard
    if violation_kernel(v, lower, upper, G, g_lower, g_upper) > CLOSED_FORM_TOL:
        return False
    free = np.full(v.shape[0], np.inf)
    return violation_kernel(v, -free, free, Gl, l_lower, l_upper) <= CLOSED_FORM_TOL


@kernel
def _row_count(Js: tuple[Array, ...]) -> int:
    rows = 0
    for J in Js:
        rows += J.shape[0]
    return rows


@kernel
def row_basis(C: Array, Js: tuple[Array, ...]) -> Array:
    """Orthonormal rows spanning ``C``'s (orthonormal rows kept from the parts above) and those of
    ``Js`` (the levels of a part, in order), as :class:`Kept` finds them
    (:func:`~qpucm.hierarchy.hqp.extend_basis`)."""
    basis = C
    for J in Js:
        basis = extend_basis_kernel(basis, J)
    return basis


def min_norm_apart(C: Array, Js: tuple[Array, ...]) -> bool:
    """Whether ``min ||x||`` needs a part of its own after the levels ``Js`` (with ``C``, see
    :func:`row_basis`): their rows are not independent, so DAQP's minimum-norm level would not act,
    and they leave some freedom for it (see the module docstring)."""
    return _apart(row_basis(C, Js), C.shape[0] + _row_count(Js), C.shape[1])


@kernel
def _apart(basis: Array, rows: int, n: int) -> bool:
    """:func:`min_norm_apart` from the levels' ``basis`` and their number of ``rows``, over ``n`` variables."""
    return basis.shape[0] < rows and basis.shape[0] < n


@kernel
def minimum_norm_point(C: Array, x: Array, hard: ExplicitBounds) -> Array:
    """The minimum-norm point with ``C x' = C x`` (``C``: orthonormal rows), ``C^T C x``, clipped to
    the box if it meets ``hard = (lower, upper, G, g_lower, g_upper)`` within the feasibility
    tolerance; else an empty array (a DAQP part then finds it)."""
    lower, upper, G, g_lower, g_upper = hard
    return _feasible_clipped(matvec(C.T.copy(), matvec(C, x)), lower, upper, G, g_lower, g_upper, FEASIBILITY_TOL)


@kernel
def _feasible_clipped(
    x: Array, lower: Array, upper: Array, G: Array, g_lower: Array, g_upper: Array, tol: float
) -> Array:
    """``x`` clipped to the box if it is finite and meets the hard constraints within ``tol``
    (:func:`~qpucm.hierarchy.hqp.violation`), else an empty array."""
    for i in range(x.shape[0]):
        if not np.isfinite(x[i]):
            return np.zeros(0)
    if violation_kernel(x, lower, upper, G, g_lower, g_upper) > tol:
        return np.zeros(0)
    return np.minimum(np.maximum(x, lower), upper)


def _usable(problem: HQPProblem, flag: int, x: Array | None) -> bool:
    """A successful exit with a finite point that meets the hard constraints."""
    return flag in OK_FLAGS and x is not None and not infeasibility(problem, x)
