"""The projection-gradient task hierarchy (paper eqs 46-49), the reference backend."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal, NamedTuple

import numpy as np

from .._jit import kernel
from .._validate import choice
from ..tasks.task import TaskRecord
from .linalg import Array, Damping, add_correction, damped_pinv_pair, matmul, matvec, subtract_product

Projector = Literal["exact", "paper"]
PROJECTORS: tuple[Projector, ...] = ("exact", "paper")
#: A level whose weight is below this is skipped (its contribution is O(weight^2 / damping^2)).
MIN_WEIGHT = 1e-9


class LevelReport(NamedTuple):
    """What one priority level did: its name, rank, smallest singular value and damping."""

    name: str
    rank: int
    sigma_min: float
    damping: float
    adaptive: bool


class Solution(NamedTuple):
    """A hierarchy's answer: the velocity (n,) and, per level, ``(rank, sigma_min, damping,
    adaptive, dropped)`` in ``info`` (levels, 5), whose reports :attr:`levels` builds when asked
    (``dropped``: the largest singular value left out of the rank, 0 if none)."""

    velocity: Array
    info: Array
    names: tuple[str, ...]
    #: whether a level's adaptive damping was switched on
    adaptive: bool = False

    @property
    def levels(self) -> tuple[LevelReport, ...]:
        """One :class:`LevelReport` per level."""
        return tuple(_report(name, row) for name, row in zip(self.names, self.info.tolist(), strict=True))

    @property
    def damped(self) -> tuple[LevelReport, ...]:
        """The levels whose adaptive damping was switched on (only theirs are built: this is read at every step)."""
        return damped_reports(self.names, self.info) if self.adaptive else ()


def damped_reports(names: Sequence[str], info: Array) -> tuple[LevelReport, ...]:
    """The reports of the levels ``names`` whose adaptive damping was switched on, from ``info`` (levels, 5)
    as :func:`hierarchy_kernel` writes it (the HQP backend's levels carry the same dampings)."""
    return tuple(_report(name, row) for name, row in zip(names, info.tolist(), strict=True) if row[3] > 0.0)


def _report(name: str, info: list[float]) -> LevelReport:
    """The report of level ``name`` from its row of :attr:`Solution.info`."""
    rank, sigma, mu, adaptive, _ = info
    return LevelReport(name, int(rank), sigma, mu, adaptive > 0.0)


class ProjectionHierarchy:
    """Strict priorities by null-space projection, over ``n`` variables (a twist or joint velocities).

    ``projector="exact"`` is the successive form (docs/design.md erratum 4)::

        v_i = v_{i-1} + (J_i P_{i-1})^# (x_i - J_i v_{i-1}),   P_i = P_{i-1} - (J_i P_{i-1})^# J_i P_{i-1}

    which meets a lower level exactly whenever the levels above leave it feasible.
    ``projector="paper"`` is the literal ``J_1^# x_1 + (I - J_1^# J_1) J_2^# x_2`` of
    eqs 46-49 (generalised as ``v += N J_i^# x_i``, ``N <- N (I - J_i^# J_i)``).
    ``^#`` is :func:`~qpucm.hierarchy.linalg.damped_pinv` with the level's fixed
    damping and the hierarchy's adaptive one; the projector passed down uses the
    inverse without the adaptive damping, so a level damped near a singularity is
    not disturbed by the levels below it (what the QP backend does too). A level of weight ``w`` and damping
    ``mu`` (``min w^2 ||J v - x||^2 + mu^2 ||v||^2``) is the unweighted level with
    damping ``mu / w``; a level of weight below :data:`MIN_WEIGHT` is skipped.
    """

    def __init__(self, projector: Projector = "exact", damping: Damping | None = None) -> None:
        self.projector = choice("projector", projector, PROJECTORS)
        self.damping = Damping() if damping is None else damping

    def solve(self, levels: Sequence[TaskRecord], n: int = 6, velocity: bool = True) -> Solution:
        """The velocity (n,) meeting ``levels`` in priority order (first is highest).

        ``n`` is the number of variables, the records' number of columns (6 for a twist in R_e).
        With ``velocity=False`` only the level reports are computed (the velocity returned is zero).
        """
        if not levels:
            return Solution(np.zeros(n), np.zeros((0, 5)), ())
        # one compiled call; level l's rank, sigma_min, damping, adaptive flag and dropped land in info[l]
        Js, ts, fixed, names = [], [], [], []
        for rec in levels:  # one pass: this runs at every control step
            Js.append(np.ascontiguousarray(rec.jacobian))
            ts.append(rec.target)
            fixed.append(rec.damping / rec.weight if rec.weight >= MIN_WEIGHT else -1.0)  # -1: skipped
            names.append(rec.name)
        v = np.zeros(n)
        info = np.empty((len(levels), 5))
        d = self.damping
        adaptive = hierarchy_kernel(
            tuple(Js), tuple(ts), tuple(fixed), self.projector == "exact", False, velocity,
            d.rcond, d.atol, d.threshold, d.max_damping, v, info,
        )  # fmt: skip
        return tuple.__new__(Solution, (v, info, tuple(names), adaptive))


@kernel
def hierarchy_kernel(
    Js: tuple[Array, ...],
    targets: tuple[Array, ...],
    fixed: tuple[float, ...],
    exact: bool,
    strict: bool,
    velocity: bool,
    rcond: float,
    atol: float,
    threshold: float,
    max_damping: float,
    v: Array,
    info: Array,
) -> bool:
    """:meth:`ProjectionHierarchy.solve` compiled: adds the velocity to ``v`` (zeros on entry) and
    writes, per level, ``(rank, sigma_min, damping, adaptive, dropped)`` to ``info`` (see :class:`Solution`);
    ``fixed[l] < 0``: skipped. ``strict`` (with ``exact``): the null space left below a damped level
    excludes its rows entirely, as the hierarchical QP keeps them (else what its fixed damping let it
    ask for, as the paper's hierarchy). Returns whether a level's adaptive damping was switched on."""
    n = v.shape[0]
    P = np.eye(n)
    any_adaptive = False
    for lv in range(len(Js)):
        Jl, x = Js[lv], targets[lv]
        info[lv, 0], info[lv, 1], info[lv, 2], info[lv, 3], info[lv, 4] = 0.0, np.nan, np.inf, 0.0, 0.0
        if fixed[lv] < 0.0:  # weight below MIN_WEIGHT
            continue
        if Jl.shape[0] == 0:
            info[lv, 1], info[lv, 2] = np.inf, fixed[lv]
            continue
        A = matmul(Jl, P) if exact and lv > 0 else Jl  # (P is the identity at the first level)
        inv, keep, sigma, rank, mu, adaptive, dropped = damped_pinv_pair(
            A, fixed[lv], rcond, atol, threshold, max_damping, strict
        )
        info[lv, 0], info[lv, 1], info[lv, 2], info[lv, 3] = rank, sigma, mu, 1.0 if adaptive else 0.0
        info[lv, 4] = dropped
        any_adaptive = any_adaptive or adaptive
        if exact:
            if velocity:
                add_correction(v, inv, Jl, x)  # v += inv (x - Jl v)
            # the null space left below excludes what this level asked for, damped or not: the
            # projector uses the inverse without the adaptive damping (``keep``; undamped if strict)
            if lv < len(Js) - 1:  # (none is left below the last level)
                subtract_product(P, keep, A)  # P -= keep A
        else:
            v += matvec(P, matvec(inv, x))
            if lv < len(Js) - 1:
                P = matmul(P, np.eye(n) - matmul(inv, Jl))
    return any_adaptive
