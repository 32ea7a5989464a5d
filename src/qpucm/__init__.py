"""qpucm: constrained motion control of surgical tools through an incision.

A rigid tool, straight or curved, follows a 3D path with its tip while its body
passes through the incision point (RCM) or stays inside a wider hole (UCM).
See the README for the notation table and the paper's equations.
"""

from . import obstacles, paths, robots, scenarios
from .command import Command, StepErrors
from .controller import BACKENDS, Controller
from .errors import InvalidArgumentError, QpucmError, UnknownNameError
from .geometry import CurvedTool, SplineTool, StraightTool, Tool, ToolPoint
from .geometry.tool_body import ToolBody
from .hierarchy import ProjectionHierarchy
from .kinematics import Kinematics
from .scenario import PaperFigures, Scenario, aligned_start
from .sensor import PoseSensor
from .sim import Result, Trajectory, simulate
from .stack import CLEARANCE_STACK, PAPER_STACK, Stack
from .tasks import (
    ApproachTask,
    Bounds,
    ClearanceTask,
    DepthLimitTask,
    NoSpinTask,
    PathFollowingTask,
    PostureTask,
    RCMTask,
    Task,
    TaskRecord,
    TiltLimitTask,
    UCMTask,
    UCMWallTask,
)

__version__ = "0.1.0"

__all__ = [
    "ApproachTask",
    "BACKENDS",
    "Bounds",
    "CLEARANCE_STACK",
    "ClearanceTask",
    "Command",
    "Controller",
    "CurvedTool",
    "DepthLimitTask",
    "InvalidArgumentError",
    "Kinematics",
    "NoSpinTask",
    "PAPER_STACK",
    "PaperFigures",
    "PathFollowingTask",
    "PoseSensor",
    "PostureTask",
    "ProjectionHierarchy",
    "QpucmError",
    "RCMTask",
    "Result",
    "Scenario",
    "SplineTool",
    "Stack",
    "StepErrors",
    "StraightTool",
    "Task",
    "TaskRecord",
    "TiltLimitTask",
    "Tool",
    "ToolBody",
    "ToolPoint",
    "Trajectory",
    "UCMTask",
    "UCMWallTask",
    "UnknownNameError",
    "__version__",
    "aligned_start",
    "obstacles",
    "paths",
    "robots",
    "scenarios",
    "simulate",
]
