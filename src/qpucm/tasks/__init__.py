"""Task objects shared by every hierarchy backend."""

from .approach import ApproachTask
from .path_following import PathFollowingTask
from .rcm import RCMTask
from .task import Bounds, Task, TaskRecord
from .ucm import UCMTask
from .ucm_weight import UCMWeight

__all__ = [
    "ApproachTask",
    "Bounds",
    "PathFollowingTask",
    "RCMTask",
    "Task",
    "TaskRecord",
    "UCMTask",
    "UCMWeight",
]
