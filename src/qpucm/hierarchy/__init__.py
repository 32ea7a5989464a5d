"""Task hierarchies: the phase logic and the backends that solve a stack of task records."""

from .backend import BACKENDS, Backend, BackendSolution, make_backend
from .hqp import SOLVERS, HardConstraints, HierarchicalQP, HQPResult, Level
from .linalg import Damping, damped_pinv
from .phases import Mode, Phase, Region, region_of, task_stack
from .projection import PROJECTORS, LevelReport, ProjectionHierarchy, Projector, Solution

__all__ = [
    "BACKENDS",
    "Backend",
    "BackendSolution",
    "HQPResult",
    "HardConstraints",
    "HierarchicalQP",
    "Level",
    "SOLVERS",
    "make_backend",
    "Damping",
    "LevelReport",
    "Mode",
    "PROJECTORS",
    "Phase",
    "ProjectionHierarchy",
    "Projector",
    "Region",
    "Solution",
    "damped_pinv",
    "region_of",
    "task_stack",
]
