"""The phases and UCM regions of section 5.2: which phase key a step is in, written once.

outside -> inside -> done: the inside phase starts when the tool tip is at the incision and the
tool aligned with it; it ends at the path's end. Inside, the UCM mode's stack depends on the
region of ``||d_rcm||``. What each key solves is the :class:`~qpucm.Stack`'s business.
"""

from __future__ import annotations

import math
from typing import Literal

from .kinematics import Kinematics
from .stack import PhaseKey
from .tasks import ApproachTask, PathFollowingTask, TaskRecord

Phase = Literal["outside", "inside", "done"]
Mode = Literal["rcm", "ucm"]
#: UCM regions by ``||d_rcm||``: free (<= d_min), safe (< d_cri), critical (>= d_cri).
Region = Literal["-", "free", "safe", "critical"]


def region_of(d_norm: float, d_min: float, d_cri: float) -> Region:
    """The UCM region of a lateral distance ``||d_rcm||`` [m]."""
    if d_norm <= d_min:
        return "free"
    if d_norm < d_cri:
        return "safe"
    return "critical"


class PhaseMachine:
    """The phase of a run and the phase key of each step.

    Args:
        mode: "rcm" or "ucm".
        approach, path_following: the tasks whose records decide the phase (evaluated whether or
            not the stack solves them).
        approach_tolerance: the inside phase starts when ``||e_app||`` is below this [m] ...
        angle_tolerance: ... and the RCM angle below this [rad].
        d_min, d_cri: the UCM radii [m].
    """

    def __init__(
        self,
        mode: Mode,
        approach: ApproachTask,
        path_following: PathFollowingTask,
        approach_tolerance: float,
        angle_tolerance: float,
        d_min: float,
        d_cri: float,
    ) -> None:
        self.mode = mode
        self.approach, self.path_following = approach, path_following
        self.approach_tolerance, self.angle_tolerance = approach_tolerance, angle_tolerance
        self.d_min, self.d_cri = d_min, d_cri
        self.phase: Phase = "outside"

    def advance(self, k: Kinematics, angle: float) -> dict[str, TaskRecord]:
        """Advance the phase at the state ``k`` (RCM angle ``angle`` [rad]); returns the records it
        evaluated on the way (the approach outside, the path following inside, which advances
        the path's progress)."""
        records: dict[str, TaskRecord] = {}
        if self.phase == "outside":
            records["approach"] = rec = self.approach.evaluate(k)
            if math.hypot(*rec.error.tolist()) < self.approach_tolerance and angle < self.angle_tolerance:
                self.phase = "inside"
        if self.phase == "inside":
            records["path_following"] = rec = self.path_following.evaluate(k)
            if rec.status == "end of path":
                self.phase = "done"
        return records

    def key(self, d_norm: float) -> tuple[PhaseKey | None, Region]:
        """The stack's key and the UCM region ("-" outside or in RCM mode) of this step; the key is
        None when the run is done. ``d_norm``: ``||d_rcm||`` [m]."""
        if self.phase == "outside":
            return "outside", "-"
        if self.phase == "done":
            return None, "-"
        if self.mode == "rcm":
            return "inside", "-"
        region = region_of(d_norm, self.d_min, self.d_cri)
        return region, region  # type: ignore[return-value]

    def reset(self) -> None:
        """Back to the outside phase, at the start of the path."""
        self.phase = "outside"
        self.path_following.reset()
