"""The clearance a run logs at each step: the smallest distance from the tool's body (and a robot's)
to any obstacle, measured at the true state (not pruned by the task's influence distance)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import pinocchio as pin

from ._array import Array
from .obstacles import ToolClearance
from .tasks import ClearanceRepulsionTask, ClearanceTask

if TYPE_CHECKING:
    from .controller import Controller


class ClearanceLog:
    """``at(oMe, q)``: ``(clearance [m], closest obstacle's name)``; ``(nan, "")`` without obstacles."""

    def __init__(self, ctrl: Controller) -> None:
        sc = ctrl.scenario
        self.obstacles = sc.obstacles
        self.tool = ToolClearance(sc.tool_body, sc.obstacles, sc.incision)
        task = ctrl.tasks.get("clearance")
        if isinstance(task, ClearanceRepulsionTask):
            task = task.clearance
        #: the robot body's pairs, those of the run's clearance task (None without a robot)
        self.robot = task.robot if isinstance(task, ClearanceTask) and ctrl.robot is not None else None

    def at(self, oMe: pin.SE3, q: Array | None) -> tuple[float, str]:
        """The clearance [m] at the pose ``oMe`` (and the joint positions ``q`` on a robot), and of which obstacle."""
        if not self.obstacles:
            return math.nan, ""
        best, which = math.inf, ""
        pair = self.tool.closest(oMe)
        if pair is not None:
            best, which = pair.distance, self.obstacles[pair.obstacle].name
        if self.robot is not None and q is not None:  # only a link closer than the tool matters
            for d, _, j, _ in self.robot.pairs(q, best, rows=False):
                if d < best:
                    best, which = d, self.obstacles[j].name
        return best, which
