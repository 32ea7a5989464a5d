"""Task objects shared by every hierarchy backend (one class per file; built-ins by name in
:mod:`.registry`)."""

from .approach import ApproachTask
from .clearance import ClearanceTask
from .clearance_repulsion import ClearanceRepulsionTask
from .depth_limit import DepthLimitTask
from .no_spin import NoSpinTask
from .path_following import PathFollowingTask
from .posture import PostureTask
from .rcm import RCMTask
from .task import Bounds, Space, Task, TaskRecord
from .tilt_limit import TiltLimitTask
from .ucm import UCMTask
from .ucm_wall import UCMWallTask
from .ucm_weight import UCMWeight

__all__ = [
    "ApproachTask",
    "ClearanceRepulsionTask",
    "ClearanceTask",
    "Bounds",
    "DepthLimitTask",
    "NoSpinTask",
    "PathFollowingTask",
    "PostureTask",
    "RCMTask",
    "Space",
    "Task",
    "TaskRecord",
    "TiltLimitTask",
    "UCMTask",
    "UCMWallTask",
    "UCMWeight",
]
