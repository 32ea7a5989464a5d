"""The built-in tasks by name: what a :class:`~qpucm.Stack` (and a TOML ``[stack]`` table) can name.

Each entry builds its task from the scenario (and the robot and its start configuration, None
without a robot). Adding a built-in task is one line here (docs/design.md, "How to add a task");
a user's own tasks need none: they come in through ``Controller(..., tasks={name: task})``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

from .._array import Array
from ..errors import InvalidArgumentError
from ..robots.body_clearance import robot_body
from .approach import ApproachTask
from .clearance import ClearanceTask
from .depth_limit import DepthLimitTask
from .no_spin import NoSpinTask
from .path_following import PathFollowingTask
from .posture import PostureTask
from .rcm import RCMTask
from .task import Task
from .tilt_limit import TiltLimitTask, tilt_margin
from .ucm import UCMTask
from .ucm_wall import UCMWallTask

if TYPE_CHECKING:
    from ..robots import Robot
    from ..scenario import Scenario

#: Fraction of the distance to the UCM wall the tool may cover in one period: below 1 the
#: first-order bound keeps a margin for the second-order error of the step.
WALL_GAIN = 0.5

Factory = Callable[["Scenario", "Robot | None", "Array | None"], Task]


def _posture(sc: Scenario, robot: Robot | None, q_start: Array | None) -> Task:
    if robot is None or q_start is None:
        raise InvalidArgumentError(
            "stack", "no 'posture' task in a run without a robot (it is a joint task)", "posture"
        )
    return PostureTask(robot.model, q_start)


BUILTIN_TASKS: dict[str, Factory] = {
    "rcm": lambda sc, robot, q: RCMTask(sc.tool, sc.incision, sc.lam),
    "ucm": lambda sc, robot, q: UCMTask(
        sc.tool, sc.incision, sc.lam, sc.d_min, sc.d_max, sc.ucm_weight, sc.ucm_damping
    ),
    "ucm_wall": lambda sc, robot, q: UCMWallTask(sc.tool, sc.incision, sc.d_cri, WALL_GAIN / sc.dt),
    "approach": lambda sc, robot, q: ApproachTask(sc.tool, sc.incision, sc.gamma),
    "path_following": lambda sc, robot, q: PathFollowingTask(
        sc.tool, sc.incision, sc.path, sc.v_tis, sc.beta, sc.path_window
    ),
    "clearance": lambda sc, robot, q: ClearanceTask(
        sc.tool_body, sc.obstacles, sc.incision, sc.d_influence, sc.d_safety, sc.clearance_speed, robot_body(robot, sc)
    ),
    "tilt": lambda sc, robot, q: TiltLimitTask(
        sc.tool,
        sc.incision,
        sc.max_tilt,
        WALL_GAIN / sc.dt,
        tilt_margin(sc.max_tilt, sc.max_angular_speed * sc.dt, WALL_GAIN),
    ),
    "depth": lambda sc, robot, q: DepthLimitTask(sc.tool, sc.incision, sc.max_depth, WALL_GAIN / sc.dt),
    "no_spin": lambda sc, robot, q: NoSpinTask(),
    "posture": _posture,
}
