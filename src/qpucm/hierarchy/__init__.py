"""Task hierarchies: the backends that solve the levels of a control step."""

from .backend import BACKENDS, BackendName, BackendSolution, HierarchyBackend, make_backend
from .hierarchical_qp import HierarchicalQP
from .hqp import SOLVERS, HardConstraints, HQPResult, Level
from .linalg import Damping, damped_pinv
from .projection import PROJECTORS, LevelReport, ProjectionHierarchy, Projector, Solution

__all__ = [
    "BACKENDS",
    "SOLVERS",
    "PROJECTORS",
    "BackendName",
    "BackendSolution",
    "Damping",
    "HQPResult",
    "HardConstraints",
    "HierarchicalQP",
    "HierarchyBackend",
    "Level",
    "LevelReport",
    "ProjectionHierarchy",
    "Projector",
    "Solution",
    "damped_pinv",
    "make_backend",
]
