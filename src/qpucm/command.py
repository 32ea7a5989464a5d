"""What one control step returns."""

from __future__ import annotations

from typing import Literal, NamedTuple

import pinocchio as pin

from ._array import Array
from .phases import Phase, Region

#: What a step did, from best to worst; a command carries the worst that applied. "fault": the state
#: is lost (beyond any reachable one); "stalled": no progress for the scenario's ``stall_time``. Both
#: come with a zero command.
Status = Literal["ok", "damped", "degraded", "saturated", "failed", "fault", "stalled"]
SEVERITY: tuple[Status, ...] = ("ok", "damped", "degraded", "saturated", "failed", "fault", "stalled")


class StepErrors(NamedTuple):
    """The errors measured at the state a command was computed from (SI units).

    ``rcm_angle`` [rad] between ``u_et'`` and ``u_er``; ``d_rcm`` = ``||d_rcm||`` [m];
    ``d_pf`` = ``||d_pf||`` [m] (NaN outside); ``e_app`` = tip to incision [m];
    ``alpha_obs`` the UCM weight; ``progress`` the arc length reached on the path [m].
    """

    rcm_angle: float
    d_rcm: float
    d_pf: float
    e_app: float
    alpha_obs: float
    progress: float


class Command(NamedTuple):
    """One control step's output.

    Attributes:
        velocity: the command: without a robot the twist ``v_e = [v, omega]`` (6,) in R_e
            [m/s, rad/s]; with a robot the joint velocities (nv,). Never NaN, within the
            scenario's speed bounds (and the robot's velocity limits).
        twist: the end-effector twist (6,) in R_e that ``velocity`` produces.
        oMe: the end-effector pose the command was computed at (world frame).
        phase: "outside" | "inside" | "done".
        region: UCM region ("free" | "safe" | "critical"), "-" in RCM mode or outside.
        stack: the task names in priority order that were solved.
        status: the worst of "ok" < "damped" < "degraded" < "saturated" < "failed" < "fault"
            (a lost state: zero command) < "stalled" (no progress: zero command, the run stops).
        notes: what happened, one sentence per event (damping, degenerate geometry,
            a solver's exit code, saturation, a switch to alignment-first ahead of the UCM wall).
        errors: the errors at the state the command was computed from.
    """

    velocity: Array
    twist: Array
    oMe: pin.SE3
    phase: Phase
    region: Region
    stack: tuple[str, ...]
    status: Status
    notes: tuple[str, ...]
    errors: StepErrors


class StepEvents:
    """What happened during a step: the worst status so far and one note per event."""

    def __init__(self) -> None:
        self.status: Status = "ok"
        self.notes: list[str] = []

    def add(self, level: Status, note: str) -> None:
        """Record an event of severity ``level``."""
        if SEVERITY.index(level) > SEVERITY.index(self.status):
            self.status = level
        self.notes.append(note)
