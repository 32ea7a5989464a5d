"""The controller: one call of :meth:`Controller.step` per control period."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
import pinocchio as pin

from ._validate import choice, pose
from .errors import InvalidArgumentError
from .geometry.incision import IncisionGeometry
from .hierarchy import Phase, ProjectionHierarchy, Projector, Region, Solution, region_of, task_stack
from .scenario import Scenario
from .tasks import ApproachTask, PathFollowingTask, RCMTask, TaskRecord, UCMTask
from .tasks.task import Array

Backend = Literal["projection"]
BACKENDS: tuple[str, ...] = ("projection",)
#: What a step did, from best to worst; a command carries the worst that applied.
Status = Literal["ok", "damped", "degraded", "saturated", "failed"]
_SEVERITY: tuple[Status, ...] = ("ok", "damped", "degraded", "saturated", "failed")


@dataclass(frozen=True)
class StepErrors:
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


@dataclass(frozen=True)
class Command:
    """One control step's output.

    Attributes:
        velocity: the twist ``v_e = [v, omega]`` (6,) in R_e [m/s, rad/s]; never NaN,
            and within the scenario's speed bounds.
        phase: "outside" | "inside" | "done".
        region: UCM region ("free" | "safe" | "critical"), "-" in RCM mode or outside.
        stack: the task names in priority order that were solved.
        status: the worst of "ok" < "damped" < "degraded" < "saturated" < "failed".
        notes: what happened, one sentence per event (damping, degenerate geometry,
            saturation, a switch to alignment-first ahead of the UCM wall).
        errors: the errors at the state the command was computed from.
    """

    velocity: Array
    phase: Phase
    region: Region
    stack: tuple[str, ...]
    status: Status
    notes: tuple[str, ...]
    errors: StepErrors


class Controller:
    """Task-priority controller for a scenario (section 5.2).

    Args:
        scenario: what to do.
        backend: "projection" (the paper's projection-gradient hierarchy).
        solver: QP solver of the "hqp" backend; must be None for "projection".
        robot: None: the command is the end-effector twist.
        projector: "exact" (successive null-space form) or "paper" (eqs 46-49 as printed).
    """

    def __init__(
        self,
        scenario: Scenario,
        backend: Backend = "projection",
        solver: str | None = None,
        robot: str | None = None,
        projector: Projector = "exact",
    ) -> None:
        if not isinstance(scenario, Scenario):
            raise InvalidArgumentError("scenario", "a qpucm.Scenario", scenario)
        self.backend = choice("backend", backend, BACKENDS)
        if solver is not None:
            raise InvalidArgumentError("solver", "None: the projection backend uses no QP solver", solver)
        if robot is not None:
            raise InvalidArgumentError("robot", "None (robot models are not available in this version)", robot)
        self.scenario = sc = scenario
        self.hierarchy = ProjectionHierarchy(projector)
        self.rcm = RCMTask(sc.tool, sc.incision, sc.lam)
        self.ucm = UCMTask(
            sc.tool, sc.incision, sc.lam, sc.d_min, sc.d_max, sc.d_cri, sc.ucm_weight, sc.ucm_damping, 1.0 / sc.dt
        )
        self.approach = ApproachTask(sc.tool, sc.incision, sc.gamma)
        self.path_following = PathFollowingTask(sc.tool, sc.incision, sc.path, sc.v_tis, sc.beta, sc.path_window)
        self.phase: Phase = "outside"

    def reset(self) -> None:
        """Back to the outside phase, at the start of the path."""
        self.phase = "outside"
        self.path_following.reset()

    def step(self, state: pin.SE3) -> Command:
        """The command for the end-effector pose ``state`` (``oMe``, in the world)."""
        oMe = pose("state", state)
        sc = self.scenario
        g = self.rcm.geometry(oMe)
        records: dict[str, TaskRecord] = {}
        e_app = math.nan
        if self.phase == "outside":
            records["approach"] = rec = self.approach.evaluate(oMe)
            e_app = float(np.linalg.norm(rec.error))
            if e_app < sc.approach_tolerance and g.angle < sc.angle_tolerance:
                self.phase = "inside"
        d_pf = math.nan
        if self.phase == "inside":
            records["path_following"] = rec = self.path_following.evaluate(oMe)
            d_pf = float(np.linalg.norm(rec.error))
            if rec.status == "end of path":
                self.phase = "done"
        ucm = sc.mode == "ucm" and self.phase == "inside"
        region: Region = region_of(g.d_norm, sc.d_min, sc.d_cri) if ucm else "-"
        status: Status = "ok"
        notes: list[str] = []

        def worsen(level: Status, note: str) -> None:
            nonlocal status
            status = max(status, level, key=_SEVERITY.index)
            notes.append(note)

        stack = task_stack(self.phase, sc.mode, region)
        solution = self._solve(stack, records, oMe, g)
        wall = records["ucm"].bounds if region == "safe" else None
        if wall is not None and g.d_norm + sc.dt * float(wall.G[0] @ solution.velocity) >= sc.d_cri:
            # the safe-region command would cross the wall within one period: alignment first now
            region = "critical"
            stack = task_stack(self.phase, sc.mode, region)
            solution = self._solve(stack, records, oMe, g)
            worsen("ok", "wall ahead: alignment first for this step")

        for level in solution.damped:
            worsen("damped", f"{level.name}: damped near a singularity (sigma_min {level.sigma_min:.2g})")
        for name in stack:
            if records[name].status not in ("ok", "end of path"):
                worsen("degraded", f"{name}: {records[name].status}")
        v = solution.velocity
        if not np.all(np.isfinite(v)):
            v = np.zeros(6)
            worsen("failed", "non-finite twist replaced by zero")
        scale = min(1.0, _room(sc.max_linear_speed, v[:3]), _room(sc.max_angular_speed, v[3:]))
        if scale < 1.0:
            v = v * scale
            worsen("saturated", f"twist scaled to the speed bounds (by {scale:.3g})")
        errors = StepErrors(
            g.angle,
            g.d_norm,
            d_pf,
            e_app,
            self.ucm.weight(g.d_norm) if ucm else math.nan,
            self.path_following.tracker.s,
        )
        return Command(v, self.phase, region, stack, status, tuple(notes), errors)

    def _solve(
        self, stack: tuple[str, ...], records: dict[str, TaskRecord], oMe: pin.SE3, g: IncisionGeometry
    ) -> Solution:
        """Evaluate the alignment tasks of ``stack`` not yet in ``records``, then solve it."""
        if "rcm" in stack and "rcm" not in records:
            records["rcm"] = self.rcm.evaluate(oMe, g)
        if "ucm" in stack and "ucm" not in records:
            records["ucm"] = self.ucm.evaluate(oMe, g)
        return self.hierarchy.solve([records[name] for name in stack])


def _room(bound: float, x: Array) -> float:
    """``bound / ||x||``: the largest scale that keeps ``x`` within ``bound`` (inf for x = 0)."""
    n = float(np.linalg.norm(x))
    return bound / n if n > 0.0 else math.inf
