"""Task hierarchies: the phase logic and the backends that solve a stack of task records."""

from .linalg import Damping, damped_pinv
from .phases import Mode, Phase, Region, region_of, task_stack
from .projection import PROJECTORS, LevelReport, ProjectionHierarchy, Projector, Solution

__all__ = [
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
