"""qpucm: constrained motion control of surgical tools through an incision.

A rigid tool, straight or curved, follows a 3D path with its tip while its body
passes through the incision point (RCM) or stays inside a wider hole (UCM).
See the README for the notation table and the paper's equations.
"""

from . import paths, robots, scenarios
from .command import Command, StepErrors
from .controller import BACKENDS, Controller
from .errors import InvalidArgumentError, QpucmError, UnknownNameError
from .geometry import CurvedTool, SplineTool, StraightTool, Tool, ToolPoint
from .hierarchy import ProjectionHierarchy
from .scenario import PaperFigures, Scenario, aligned_start
from .sensor import PoseSensor
from .sim import Result, Trajectory, simulate
from .tasks import ApproachTask, PathFollowingTask, RCMTask, TaskRecord, UCMTask

__version__ = "0.1.0"

__all__ = [
    "ApproachTask",
    "BACKENDS",
    "Command",
    "Controller",
    "CurvedTool",
    "InvalidArgumentError",
    "PaperFigures",
    "PathFollowingTask",
    "PoseSensor",
    "ProjectionHierarchy",
    "QpucmError",
    "RCMTask",
    "Result",
    "Scenario",
    "SplineTool",
    "StepErrors",
    "StraightTool",
    "TaskRecord",
    "Tool",
    "ToolPoint",
    "Trajectory",
    "UCMTask",
    "UnknownNameError",
    "__version__",
    "aligned_start",
    "paths",
    "robots",
    "scenarios",
    "simulate",
]
