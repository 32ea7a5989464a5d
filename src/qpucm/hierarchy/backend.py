"""The hierarchy backends behind one interface: chosen by name, checked up front.

A backend solves one control step: ``solve(levels, hard)`` with ``levels`` one task record per
priority level (highest first, every record's rows over the same ``n`` command variables; the
controller merges the records sharing a level into one, :func:`merged`) and ``hard`` the
constraints above every level.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Literal, NamedTuple, Protocol

import numpy as np
from numpy.typing import NDArray

from .._array import Array
from .._validate import choice
from ..errors import InvalidArgumentError
from ..tasks.task import Bounds, TaskRecord
from .binding import binding_point
from .hierarchical_qp import HierarchicalQP
from .hqp import SCALE_SPREAD, SOLVERS, HardConstraints, Level, no_ends, no_rows
from .linalg import Damping
from .projection import MIN_WEIGHT, LevelReport, ProjectionHierarchy, Projector, damped_reports
from .qp_daqp import DaqpProblem, DirectSolve, closed_form_point, direct_problem, minimum_norm_point

BackendName = Literal["projection", "hqp"]
BACKENDS: tuple[BackendName, ...] = ("projection", "hqp")


class BackendSolution(NamedTuple):
    """A backend's velocity (n,), the levels damped near a singularity, and what went wrong ("" if nothing)."""

    velocity: Array
    damped: tuple[LevelReport, ...]
    problem: str = ""


class HierarchyBackend(Protocol):
    """Solves the levels of one step (highest priority first) under hard constraints."""

    name: str
    #: the QP solver's name (None for the projection backend)
    solver: str | None
    #: whether :meth:`solve` enforces ``hard`` (else it only reads its size)
    enforces_hard_constraints: bool
    #: whether it solves inequality rows (else only the records' equality rows)
    solves_inequalities: bool

    def solve(self, levels: Sequence[TaskRecord], hard: HardConstraints) -> BackendSolution:
        """The command for ``levels`` (one record per level, highest priority first) under ``hard``."""
        ...


class ProjectionBackend:
    """The paper's projection-gradient hierarchy: equality rows only, no hard constraints."""

    name = "projection"
    solver: str | None = None
    enforces_hard_constraints = False
    solves_inequalities = False

    def __init__(self, projector: Projector = "exact") -> None:
        #: the hierarchy that gives the velocity and the level reports
        self.hierarchy = ProjectionHierarchy(projector)

    def solve(self, levels: Sequence[TaskRecord], hard: HardConstraints) -> BackendSolution:
        sol = self.hierarchy.solve(levels, _size(hard))
        return tuple.__new__(BackendSolution, (sol.velocity, sol.damped, ""))


class HQPBackend:
    """Strict priorities as a hierarchical QP, with the hard constraints above every level.

    Each level carries the damping the projection hierarchy would give it (the level's fixed
    damping and the adaptive one near a singularity), so that both backends solve the same
    hierarchy (see :class:`~qpucm.hierarchy.hierarchical_qp.HierarchicalQP`); a level's inequality rows are
    soft at its priority. With "daqp-hierarchical", the direct path comes first: the hierarchy's
    point in closed form where nothing binds (:func:`~qpucm.hierarchy.qp_daqp.closed_form_holds`:
    the QP's answer then, with no solve), else DAQP's direct solve
    (:class:`~qpucm.hierarchy.qp_daqp.DirectSolve`); the general path retries whatever it does not
    take, and says why a step failed. (The level dampings come from the hierarchy with strict null
    spaces: below a damped level, what its rows leave, as the QP keeps them.)
    """

    name = "hqp"
    enforces_hard_constraints = True
    solves_inequalities = True

    def __init__(self, solver: str = "daqp-hierarchical") -> None:
        self.qp = HierarchicalQP(solver)
        self.solver: str | None = self.qp.solver
        #: the projection hierarchy's damping settings, which give each level its damping here too
        self.damping = Damping()
        self._direct = DirectSolve() if self.qp.solver == "daqp-hierarchical" else None
        d = self.damping
        self._damping = (d.rcond, d.atol, d.threshold, d.max_damping)

    def solve(self, levels: Sequence[TaskRecord], hard: HardConstraints) -> BackendSolution:
        n = _size(hard)
        records: list[TaskRecord] = []
        Js, ts, fixed, weights, inequalities = [], [], [], [], False
        for r in levels:  # one pass: this runs at every control step
            if r.weight >= MIN_WEIGHT and (r.rows or r.bounds is not None):
                records.append(r)
                Js.append(r.jacobian)
                ts.append(r.target)
                fixed.append(r.damping / r.weight)
                weights.append(r.weight)
                inequalities = inequalities or r.bounds is not None
        if not records:  # nothing takes part: the minimum-norm point within the hard constraints
            res = self.qp.solve([], hard)
            return BackendSolution(res.x, (), "" if res.ok else f"{res.status}: {res.message}")
        info = np.empty((len(records), 5))
        if inequalities:
            Gl, lo, up, ends = _stacked_bounds(records, n)
        else:
            (Gl, lo, up), ends = no_rows(n), no_ends(len(records))
        bounds = _explicit(hard, n)
        # the hierarchy's point in closed form, where it is the answer (else direct_problem runs the hierarchy
        # kernel once more for the dampings: the rare path pays that, not every step)
        if self._direct is not None:
            closed = np.empty(n)
            holds, adaptive = closed_form_point(
                tuple(Js), tuple(ts), tuple(fixed), Gl, lo, up, bounds, self._damping, info, closed
            )
            if not holds and inequalities:  # rows that bind, held as equality rows (an active set)
                holds, adaptive = binding_point(
                    tuple(Js), tuple(ts), tuple(fixed), Gl, lo, up, ends, bounds, self._damping, info, closed
                )
            if holds:
                return BackendSolution(closed, damped_reports([r.name for r in records], info) if adaptive else ())
        A, bu, bl, breaks, S, C, dampings, whole, adaptive = direct_problem(
            tuple(Js), tuple(ts), tuple(fixed), np.array(weights), Gl, lo, up, ends, bounds, self._damping,
            SCALE_SPREAD, self._direct is not None, info,
        )  # fmt: skip
        damped = damped_reports([r.name for r in records], info) if adaptive else ()
        cut = not whole  # the direct path in parts: a cut, or min ||x|| needing a DAQP part of its own
        if self._direct is not None and whole:
            x = self._direct.solve_part(0, DaqpProblem(A, bu, bl, breaks, S, (A.shape, tuple(breaks.tolist()))), bounds)
            if x is not None and C.shape[0]:
                x_mn = minimum_norm_point(C, x, bounds)  # dependent rows: min ||x|| after the part
                if x_mn.shape[0]:
                    return BackendSolution(x_mn, damped)
                cut = True
            elif x is not None:
                return BackendSolution(x, damped)
        taking = [
            Level.checked_by_caller(r.name, r.jacobian, r.target, r.weight, mu, *_rows(r.bounds))
            for r, mu in zip(records, dampings.tolist(), strict=True)
        ]
        if self._direct is not None and cut:  # (DAQP failed on the whole problem: the full path retries)
            x = self._direct.solve(n, taking, bounds)
            if x is not None:
                return BackendSolution(x, damped)
        res = self.qp.solve(taking, hard)  # the full path: retries, and says what failed
        x = res.x if math.isfinite(float(res.x.sum())) else np.zeros(n)
        if not res.ok and 0 < res.levels_solved < len(taking):
            # the point before the failed level leaves the freedom below it to chance (a robot's self-motion
            # at the speed bounds); the levels above it alone end in the least-norm point
            above = self.qp.solve(taking[: res.levels_solved], hard)
            if above.ok:
                x = above.x
        return BackendSolution(x, damped, "" if res.ok else f"{res.status}: {res.message}")


def _stacked_bounds(records: Sequence[TaskRecord], n: int) -> tuple[Array, Array, Array, NDArray[np.int64]]:
    """The records' inequality rows stacked as the compiled kernels read them: ``(G, lower, upper, ends)``,
    level ``i``'s rows ``ends[i]:ends[i + 1]`` (as :func:`~qpucm.hierarchy.hqp.stacked_inequalities`)."""
    having = [i for i, r in enumerate(records) if r.bounds is not None]
    if not having:
        G, lower, upper = no_rows(n)
        return G, lower, upper, no_ends(len(records))
    if len(having) == 1:  # the common case (one inequality level): its arrays as they are
        i, b = having[0], records[having[0]].bounds
        assert b is not None
        ends = np.zeros(len(records) + 1, np.int64)
        ends[i + 1 :] = b.G.shape[0]
        as_rows = np.ascontiguousarray  # (a no-op on the tasks' own arrays; the kernels read C order)
        return as_rows(b.G, dtype=float), as_rows(b.lower, dtype=float), as_rows(b.upper, dtype=float), ends
    parts = [r.bounds if r.bounds is not None else Bounds(*no_rows(n)) for r in records]
    counts = [b.G.shape[0] for b in parts]
    return (
        np.vstack([b.G for b in parts]),
        np.concatenate([b.lower for b in parts]),
        np.concatenate([b.upper for b in parts]),
        np.concatenate(([0], np.cumsum(counts))).astype(np.int64),
    )


def merged(records: Sequence[TaskRecord]) -> TaskRecord:
    """The records of one level as one record: itself if alone; else the rows of those of weight
    ``w >= MIN_WEIGHT``, each scaled by its ``w`` (``sum w^2 ||J x - t||^2`` is then the level's
    residual), with weight 1 and the damping ``sqrt(sum mu^2)``."""
    if len(records) == 1:
        return records[0]
    keep = [r for r in records if r.weight >= MIN_WEIGHT]
    name = "+".join(r.name for r in records)
    status = "; ".join(f"{r.name}: {r.status}" for r in records if r.status not in ("ok", "end of path")) or "ok"
    if not keep:
        return TaskRecord(name, np.zeros(0), records[0].jacobian[:0], np.zeros(0), weight=0.0, status=status)
    ineq = [(r.weight, r.bounds) for r in keep if r.bounds is not None]
    bounds = None
    if ineq:
        bounds = Bounds(
            np.vstack([w * b.G for w, b in ineq]),
            np.concatenate([w * b.lower for w, b in ineq]),
            np.concatenate([w * b.upper for w, b in ineq]),
        )
    return TaskRecord(
        name,
        np.concatenate([r.error for r in keep]),
        np.vstack([r.weight * r.jacobian for r in keep]),
        np.concatenate([r.weight * r.target for r in keep]),
        math.sqrt(sum(r.damping**2 for r in keep)),
        1.0,
        bounds,
        status,
        keep[0].space,
    )


def _rows(bounds: Bounds | None) -> tuple[Array | None, Array | None, Array | None]:
    return (None, None, None) if bounds is None else (bounds.G, bounds.lower, bounds.upper)


def _size(hard: HardConstraints) -> int:
    n = hard.size()
    if n is None:
        raise InvalidArgumentError("hard", "hard constraints with the box bounds (they give the size n)", hard)
    return n


def _explicit(hard: HardConstraints, n: int) -> tuple[Array, Array, Array, Array, Array]:
    """``(lower, upper, G, g_lower, g_upper)`` of ``hard``, ``+-inf`` where absent."""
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
    :func:`~qpucm.hierarchy.hqp.solver_names` (default "daqp-hierarchical").
    ``projector`` is "exact" or "paper" for "projection", "exact" for "hqp".
    """
    choice("backend", backend, BACKENDS)
    if backend == "projection":
        if solver is not None:
            raise InvalidArgumentError("solver", "None: the projection backend uses no QP solver", solver)
        return ProjectionBackend(choice("projector", projector, ("exact", "paper")))  # type: ignore[arg-type]
    if projector != "exact":
        raise InvalidArgumentError("projector", "'exact' with the hqp backend (strict priorities)", projector)
    return HQPBackend(solver or SOLVERS[0])  # HierarchicalQP checks the name
