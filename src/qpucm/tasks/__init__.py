"""Task objects shared by every hierarchy backend (one class per file; built-ins by name in
:mod:`.registry`)."""

from .approach import ApproachTask
from .clearance import ClearanceTask
from .clearance_repulsion import ClearanceRepulsionTask
from .no_spin import NoSpinTask
from .path_following import PathFollowingTask
from .posture import PostureTask
from .rcm import RCMTask
from .task import Bounds, Space, Task, TaskRecord
from .ucm import UCMTask
from .ucm_wall import UCMWallTask
from .ucm_weight import UCMWeight

__all__ = [
    "ApproachTask",
    "ClearanceRepulsionTask",
    "ClearanceTask",
    "Bounds",
    "NoSpinTask",
    "PathFollowingTask",
    "PostureTask",
    "RCMTask",
    "Space",
    "Task",
    "TaskRecord",
    "UCMTask",
    "UCMWallTask",
    "UCMWeight",
]
