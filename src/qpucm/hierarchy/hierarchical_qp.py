"""The hierarchical QP: the definition of :mod:`.hqp` solved by a solver path chosen by name.

Its own module so that the definition (:mod:`.hqp`) imports no solver path: DAQP's hierarchical
mode (:mod:`.qp_daqp`) and the cascade (:mod:`.qp_cascade`) import the definition, this module
imports both.
"""

from __future__ import annotations

from collections.abc import Sequence

from .hqp import HardConstraints, HQPProblem, HQPResult, Level, SolverPath, check_solver, checked_result
from .qp_cascade import Cascade
from .qp_daqp import DaqpHierarchical


class HierarchicalQP:
    """Strict lexicographic least squares under hard constraints.

    Level ``k`` minimises ``w_k^2 ||J_k x - t_k||^2 + mu_k^2 ||x||^2`` over the ``x``
    meeting the hard constraints and ``J_i x = J_i x_i*`` for every level ``i`` above;
    then ``min ||x||^2`` over what is left. With no hard constraint active and damping
    (if any) on the last level only, this is the projection hierarchy's exact form; a
    damped level above others is where the two part (see the module docstring).

    Args:
        solver: one of :data:`SOLVERS`, or ``"qpsolvers:NAME"`` for a solver qpsolvers finds
            installed (:func:`~qpucm.hierarchy.hqp.solver_names`). ``"daqp-hierarchical"``
            uses DAQP's native hierarchical mode (one workspace reused across calls); the
            others solve a cascade of one QP per level with that solver, the native ones
            warm-started from the previous call's solution of the same level.

    Raises:
        UnknownNameError: ``solver`` is not one of :func:`~qpucm.hierarchy.hqp.solver_names`.
        InvalidArgumentError: the solver's package is not installed (the message says
            what to ``pip install``).
    """

    def __init__(self, solver: str = "daqp-hierarchical") -> None:
        self.solver = check_solver(solver)
        self._path = _make_solver_path(self.solver)

    def solve(self, levels: Sequence[Level], hard: HardConstraints | None = None) -> HQPResult:
        """The lexicographic solution of ``levels`` (highest priority first) under ``hard``.

        Never raises for numerical trouble; raises InvalidArgumentError for inputs of
        inconsistent shapes.
        """
        problem = HQPProblem.build(levels, hard)
        result = self._path.solve(problem)
        return checked_result(result, problem, self.solver)


def _make_solver_path(solver: str) -> SolverPath:
    if solver == "daqp-hierarchical":
        return DaqpHierarchical()
    return Cascade(solver)
