"""The projection-gradient task hierarchy (paper eqs 46-49), the reference backend."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from .._validate import choice
from ..tasks.task import TaskRecord
from .linalg import Array, Damping, damped_pinv, smallest_singular_value

Projector = Literal["exact", "paper"]
PROJECTORS: tuple[Projector, ...] = ("exact", "paper")
#: A level whose weight is below this is skipped (its contribution is O(weight^2 / damping^2)).
MIN_WEIGHT = 1e-9


@dataclass(frozen=True)
class LevelReport:
    """What one priority level did: its name, rank, smallest singular value and damping.

    ``sigma`` is as in :class:`~qpucm.hierarchy.linalg.Inverse` (read :attr:`sigma_min`).
    """

    name: str
    rank: int
    sigma: float | Array
    damping: float
    adaptive: bool

    @property
    def sigma_min(self) -> float:
        """The smallest kept singular value of the level's (projected) Jacobian."""
        return smallest_singular_value(self.sigma)


@dataclass(frozen=True)
class Solution:
    """A hierarchy's answer: the twist ``v_e`` (6,) in R_e and one report per level."""

    velocity: Array
    levels: tuple[LevelReport, ...]

    @property
    def damped(self) -> tuple[LevelReport, ...]:
        """The levels whose adaptive damping was switched on."""
        return tuple(level for level in self.levels if level.adaptive)


class ProjectionHierarchy:
    """Strict priorities by null-space projection, over ``n`` variables (a twist or joint velocities).

    ``projector="exact"`` is the successive form (DESIGN.md erratum 4)::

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
        self._undamped = dataclasses.replace(self.damping, threshold=0.0)
        self._identities: dict[int, Array] = {}

    def solve(self, levels: Sequence[TaskRecord], n: int = 6, velocity: bool = True) -> Solution:
        """The velocity (n,) meeting ``levels`` in priority order (first is highest).

        ``n`` is the number of variables, the records' number of columns (6 for a twist in R_e).
        With ``velocity=False`` only the level reports are computed (the velocity returned is zero).
        """
        identity = self._identity(n)
        v: Array | None = None  # zero
        P: Array | None = None  # the identity: no level above
        reports = []
        last = len(levels) - 1
        for i, rec in enumerate(levels):
            if rec.weight < MIN_WEIGHT:
                reports.append(LevelReport(rec.name, 0, math.nan, math.inf, False))
                continue
            fixed = rec.damping / rec.weight
            J = rec.jacobian
            if self.projector == "exact":
                A = J if P is None else J @ P
                inv = damped_pinv(A, self.damping, fixed)
                if velocity:
                    step = inv.matrix @ (rec.target if v is None else rec.target - J @ v)
                    v = step if v is None else v + step
                if i < last:
                    # the null space left below excludes what this level asked for, damped or not
                    keep = damped_pinv(A, self._undamped, fixed) if inv.adaptive else inv
                    P = (identity if P is None else P) - keep.matrix @ A
            else:
                inv = damped_pinv(J, self.damping, fixed)
                step = inv.matrix @ rec.target
                if P is not None:
                    step = P @ step
                v = step if v is None else v + step
                if i < last:
                    N = identity - inv.matrix @ J
                    P = N if P is None else P @ N
            reports.append(LevelReport(rec.name, inv.rank, inv.sigma, inv.damping, inv.adaptive))
        return Solution(np.zeros(n) if v is None else v, tuple(reports))

    def _identity(self, n: int) -> Array:
        """``I_n``, built once per size (read-only)."""
        eye = self._identities.get(n)
        if eye is None:
            eye = self._identities[n] = np.eye(n)
            eye.setflags(write=False)
        return eye
