"""The hierarchy backends behind one interface: chosen by name, checked up front."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Literal, NamedTuple, Protocol

import numpy as np

from .._validate import choice
from ..errors import InvalidArgumentError
from ..tasks.task import Array, TaskRecord
from .hqp import SOLVERS, ExplicitBounds, HardConstraints, HierarchicalQP, Level
from .projection import MIN_WEIGHT, LevelReport, ProjectionHierarchy, Projector
from .qp_daqp import DaqpProblem as Stack
from .qp_daqp import DirectSolve

Backend = Literal["projection", "hqp"]
BACKENDS: tuple[Backend, ...] = ("projection", "hqp")


class BackendSolution(NamedTuple):
    """A backend's velocity (n,), its per-level reports, and what went wrong ("" if nothing)."""

    velocity: Array
    levels: tuple[LevelReport, ...]
    problem: str = ""


class HierarchyBackend(Protocol):
    """Solves a stack of task records (highest priority first) over ``n`` variables."""

    name: str
    #: whether :meth:`solve` reads ``hard`` (the controller builds it only then)
    enforces_limits: bool

    def solve(self, records: Sequence[TaskRecord], n: int, hard: HardConstraints) -> BackendSolution: ...


class ProjectionBackend:
    """The paper's projection-gradient hierarchy; it has no notion of hard constraints."""

    name = "projection"
    enforces_limits = False

    def __init__(self, projector: Projector = "exact") -> None:
        #: the hierarchy that gives the velocity and the level reports
        self.hierarchy = ProjectionHierarchy(projector)

    def solve(self, records: Sequence[TaskRecord], n: int, hard: HardConstraints) -> BackendSolution:
        sol = self.hierarchy.solve(records, n)
        return BackendSolution(sol.velocity, sol.levels)


class HQPBackend:
    """Strict priorities as a hierarchical QP, with the hard constraints above every level.

    Each level carries the damping the projection hierarchy would give it (the
    level's fixed damping and the adaptive one near a singularity), so that both
    backends solve the same hierarchy; see :class:`~qpucm.hierarchy.hqp.HierarchicalQP`.
    """

    name = "hqp"
    enforces_limits = True

    def __init__(self, solver: str = "daqp-hierarchical") -> None:
        self.qp = HierarchicalQP(solver)
        #: the projection hierarchy whose reports give each level its damping
        self.hierarchy = ProjectionHierarchy("exact")
        self._direct = DirectSolve() if self.qp.solver == "daqp-hierarchical" else None

    def solve(self, records: Sequence[TaskRecord], n: int, hard: HardConstraints) -> BackendSolution:
        return self.solve_with_reports(records, self.hierarchy.solve(records, n, velocity=False).levels, n, hard)

    def solve_with_reports(
        self, records: Sequence[TaskRecord], reports: Sequence[LevelReport], n: int, hard: HardConstraints
    ) -> BackendSolution:
        """:meth:`solve` given the projection hierarchy's reports of ``records`` (their dampings)."""
        reports = tuple(reports)
        if self._direct is not None:
            x = self._direct_solve(records, reports, n, hard)
            if x is not None:
                return BackendSolution(x, reports)
        levels = [  # the records are the controller's own, already checked
            Level.checked_by_caller(r.name, r.jacobian, r.target, r.weight, r.weight * rep.damping)
            if r.weight >= MIN_WEIGHT
            else Level.checked_by_caller(r.name, r.jacobian, r.target, 0.0, 0.0)
            for r, rep in zip(records, reports, strict=True)
        ]
        res = self.qp.solve(levels, hard)
        x = res.x if math.isfinite(float(res.x.sum())) else np.zeros(n)
        return BackendSolution(x, reports, "" if res.status == "ok" else f"{res.status}: {res.message}")

    @property
    def solves_stacks(self) -> bool:
        """Whether :meth:`solve_stack` is available (the "daqp-hierarchical" solver)."""
        return self._direct is not None

    def solve_stack(self, stack: Stack, bounds: ExplicitBounds) -> Array | None:
        """The DAQP solve of a stack needing no cut (see :class:`~qpucm.hierarchy.qp_daqp.DirectSolve`)
        under ``bounds`` (:func:`explicit_bounds`), or None (not "daqp-hierarchical", or no success)."""
        if self._direct is None:
            return None
        return self._direct.solve_part(0, stack, bounds)

    def solve_levels(
        self,
        n: int,
        levels: Sequence[tuple[Array, Array, float, float]],
        bounds: ExplicitBounds,
    ) -> Array | None:
        """DAQP's direct path (:class:`~qpucm.hierarchy.qp_daqp.DirectSolve`, cut after each damped
        level) for ``levels`` ``(J, target, weight, damping)`` that all take part, under ``bounds``
        (:func:`explicit_bounds`); None if the solver is not "daqp-hierarchical" or it did not succeed."""
        if self._direct is None:
            return None
        return self._direct.solve(
            n, [J for J, _, _, _ in levels], [t for _, t, _, _ in levels], [w for _, _, w, _ in levels],
            [mu for _, _, _, mu in levels], bounds,
        )  # fmt: skip

    def _direct_solve(
        self, records: Sequence[TaskRecord], reports: Sequence[LevelReport], n: int, hard: HardConstraints
    ) -> Array | None:
        """The DAQP solve of :class:`~qpucm.hierarchy.qp_daqp.DirectSolve`, or None (then the full path)."""
        assert self._direct is not None
        taking_part = [(r, rep) for r, rep in zip(records, reports, strict=True) if r.weight >= MIN_WEIGHT and r.rows]
        bounds = explicit_bounds(hard, n)
        return self._direct.solve(
            n,
            [r.jacobian for r, _ in taking_part],
            [r.target for r, _ in taking_part],
            [r.weight for r, _ in taking_part],
            [r.weight * rep.damping for r, rep in taking_part],
            bounds,
        )


def explicit_bounds(hard: HardConstraints, n: int) -> ExplicitBounds:
    """``(lower, upper, G, g_lower, g_upper)`` of ``hard`` over ``n`` variables, ``+-inf`` where absent."""
    G = np.zeros((0, n)) if hard.G is None else hard.G
    k = G.shape[0]
    return (
        np.full(n, -np.inf) if hard.lower is None else hard.lower,
        np.full(n, np.inf) if hard.upper is None else hard.upper,
        G,
        np.full(k, -np.inf) if hard.g_lower is None else hard.g_lower,
        np.full(k, np.inf) if hard.g_upper is None else hard.g_upper,
    )


def make_backend(backend: str, solver: str | None, projector: str) -> HierarchyBackend:
    """The backend ``backend`` ("projection" or "hqp"), validated with its options.

    ``solver`` is None for "projection"; for "hqp" one of
    :data:`~qpucm.hierarchy.hqp.SOLVERS` (default "daqp-hierarchical").
    ``projector`` is "exact" or "paper" for "projection", "exact" for "hqp".
    """
    choice("backend", backend, BACKENDS)
    if backend == "projection":
        if solver is not None:
            raise InvalidArgumentError("solver", "None: the projection backend uses no QP solver", solver)
        return ProjectionBackend(choice("projector", projector, ("exact", "paper")))  # type: ignore[arg-type]
    if projector != "exact":
        raise InvalidArgumentError("projector", "'exact' with the hqp backend (strict priorities)", projector)
    return HQPBackend(choice("solver", solver or SOLVERS[0], SOLVERS))
