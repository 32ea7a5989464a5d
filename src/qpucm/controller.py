"""The controller: one call of :meth:`Controller.step` per control period.

One pipeline for every phase, mode and robot (docs/design.md, "The control pipeline"):
the state gives a :class:`~qpucm.Kinematics`; the phase logic picks the step's key; each task of
that key's stack evaluates to a :class:`~qpucm.TaskRecord` (chained with the robot's Jacobian
when its rows are over the twist); one backend call solves the levels under the hard
constraints; the command is checked and bounded.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ._array import Array
from ._validate import pose, vector
from .command import Command, StepErrors, StepEvents
from .errors import InvalidArgumentError, UnknownNameError
from .hierarchy.backend import BACKENDS, BackendName, BackendSolution, make_backend, merged
from .hierarchy.hqp import HardConstraints
from .hierarchy.projection import Projector
from .kinematics import Kinematics, chained
from .limits import Limits
from .phases import Phase, PhaseMachine
from .progress import RunWatch
from .run_stack import PHASE_TASKS, RunStack
from .scenario import Scenario
from .stack import PhaseKey
from .tasks import ApproachTask, Bounds, PathFollowingTask, RCMTask, Task, TaskRecord, UCMWallTask, UCMWeight

if TYPE_CHECKING:
    from .robots import Robot

__all__ = ["BACKENDS", "BackendName", "Command", "Controller", "StepErrors"]


class Controller:
    """Task-priority controller for a scenario (section 5.2), on the scenario's :class:`~qpucm.Stack`.

    Args:
        scenario: what to do (its ``stack`` says which tasks are solved in which order).
        backend: "projection" (the paper's projection-gradient hierarchy) or "hqp"
            (a hierarchical QP with the limits above every task).
        solver: the "hqp" backend's solver (see :data:`qpucm.hierarchy.hqp.SOLVERS`;
            default "daqp-hierarchical"); None for "projection".
        robot: None (the command is the end-effector twist), "hexapod", "panda" (placed
            for the scenario, see :func:`qpucm.robots.place_for`) or a :class:`qpucm.robots.Robot`
            (the command is then its joint velocities).
        projector: "exact" (successive null-space form) or "paper" (eqs 46-49 as printed;
            projection backend only).
        tasks: the user's own tasks by the name the stack gives them (not a built-in name).

    Raises:
        InvalidArgumentError: a bad argument; a stack naming an unknown task (the message lists
            the known ones), a joint task without a robot, an inequality-only task in a level of
            the projection backend, or a hard task the backend cannot enforce.
    """

    def __init__(
        self,
        scenario: Scenario,
        backend: BackendName = "projection",
        solver: str | None = None,
        robot: str | Robot | None = None,
        projector: Projector = "exact",
        tasks: Mapping[str, Task] | None = None,
    ) -> None:
        if not isinstance(scenario, Scenario):
            raise InvalidArgumentError("scenario", "a qpucm.Scenario", scenario)
        self.backend = make_backend(backend, solver, projector)
        self.scenario = sc = scenario
        self.robot, self.q_start = _robot_for(robot, sc)
        self._data = self.robot.data() if self.robot is not None else None
        self._stack = RunStack(sc, self.backend, self.robot, self.q_start, tasks)
        #: the run's tasks by name (the user's and the built-ins the stack or the phase logic needs)
        self.tasks = self._stack.tasks
        rcm, approach, path_following = (self.tasks[name] for name in PHASE_TASKS)
        assert isinstance(rcm, RCMTask) and isinstance(approach, ApproachTask)
        assert isinstance(path_following, PathFollowingTask)  # built-in names: the user's tasks cannot take them
        self.rcm, self.approach, self.path_following = rcm, approach, path_following
        self._incision = rcm.state
        self._phases = PhaseMachine(
            sc.mode, approach, path_following, sc.approach_tolerance, sc.angle_tolerance, sc.d_min, sc.d_cri
        )
        self.ucm_weight = UCMWeight(sc.d_min, sc.d_max, sc.ucm_weight)
        self._limits = Limits(sc, self.robot)
        wall = self.tasks.get("ucm_wall") if sc.mode == "ucm" else None
        assert wall is None or isinstance(wall, UCMWallTask)  # a built-in name
        self._wall = wall
        self._enforced = self.backend.enforces_hard_constraints  # else the hard rows are not built
        self._ucm = sc.mode == "ucm"
        self._watch = RunWatch(sc)

    @property
    def phase(self) -> Phase:
        """ "outside", "inside" or "done"."""
        return self._phases.phase

    @phase.setter
    def phase(self, value: Phase) -> None:
        self._phases.phase = value

    @property
    def start_state(self) -> pin.SE3 | Array:
        """The state a run starts from: ``scenario.start``, or the robot's IK configuration for it."""
        return self.scenario.start.copy() if self.q_start is None else self.q_start.copy()

    def reset(self) -> None:
        """Back to the outside phase, at the start of the path."""
        self._phases.reset()
        self._watch.reset()

    def step(self, state: pin.SE3 | ArrayLike | Kinematics) -> Command:
        """The command for ``state``: the pose ``oMe`` (no robot) or the joint configuration ``q``,
        or a :class:`~qpucm.Kinematics` built by the caller (on a robot: a camera's ``oMe`` with the
        joints' own ``q`` and ``J_e(q)``, see :func:`qpucm.sensor.measured_kinematics`)."""
        k = self._kinematics(state)
        events = StepEvents()
        d_norm, angle = self._incision.distances(k)
        phases = self._phases
        lost = self._watch.lost(phases.phase, d_norm, angle)
        records = {} if lost or self._watch.stalled else phases.advance(k, angle)
        errors = self._errors(d_norm, angle, records)
        stalled = self._watch.update(phases.phase, errors)
        key, region = phases.key(d_norm)
        names: tuple[str, ...] = ()
        if stalled or lost:
            events.add("stalled" if stalled else "fault", stalled or lost)
            key, v = None, np.zeros(k.n)
        elif key is None:  # the path's end: stop
            v = np.zeros(k.n)
        else:
            hard = self._limits.hard(k, self._hard_rows(key, k, records) if self._enforced else [], events)
            solution = self._solve(key, k, records, hard)
            if key == "safe" and self._wall is not None and self._wall_ahead(self._wall, k, d_norm, solution.velocity):
                key, region = "critical", "critical"  # alignment first for this step
                solution = self._solve(key, k, records, hard)
                events.notes.append("wall ahead: alignment first for this step")
            names = self._stack.names[key]
            hard_names = self._stack.hard_names[key] if self._enforced else ()
            self._report(solution, names, hard_names, records, events)
            v = solution.velocity
        v, twist = self._limits.bounded(v, k.J_e, events)
        # the step's named tuples are built by tuple.__new__, every field in order (the named tuples' own
        # __new__ is a Python call: 0.13 us more each, about seven a step; docs/speed.md)
        return tuple.__new__(
            Command, (v, twist, k.oMe, phases.phase, region, names, events.status, tuple(events.notes), errors)
        )

    def _solve(
        self, key: PhaseKey, k: Kinematics, records: dict[str, TaskRecord], hard: HardConstraints
    ) -> BackendSolution:
        record = self._record
        levels = [  # one record per level: its tasks' merged (a lone task's is its own)
            record(level[0], k, records) if len(level) == 1 else merged([record(t, k, records) for t in level])
            for level in self._stack.levels[key]
        ]
        return self.backend.solve(levels, hard)

    def _hard_rows(self, key: PhaseKey, k: Kinematics, records: dict[str, TaskRecord]) -> list[Bounds]:
        """The inequality rows of ``key``'s hard tasks at ``k``, over the command's variables."""
        hard = [self._record(task, k, records) for task in self._stack.hard[key]]
        return [rec.bounds for rec in hard if rec.bounds is not None]

    def _record(self, task: Task, k: Kinematics, records: dict[str, TaskRecord]) -> TaskRecord:
        """``task``'s record at ``k``, over the command's variables (evaluated and chained once per step)."""
        rec = records.get(task.name)
        if rec is None:
            rec = records[task.name] = task.evaluate(k)
        if k.J_e is not None and rec.space == "twist":  # rows over the twist: chain with J_e, once
            b = rec.bounds
            bounds = None if b is None else Bounds(chained(b.G, k.J_e), b.lower, b.upper)
            rec = records[task.name] = TaskRecord(
                rec.name,
                rec.error,
                chained(rec.jacobian, k.J_e),
                rec.target,
                rec.damping,
                rec.weight,
                bounds,
                rec.status,
                "joint",
                rec.note,
            )
        return rec

    def _wall_ahead(self, wall: UCMWallTask, k: Kinematics, d_norm: float, x: Array) -> bool:
        """Whether the command ``x`` would take ``||d_rcm||`` beyond ``d_cri`` within one period."""
        return d_norm + self.scenario.dt * wall.rate(k, x) >= self.scenario.d_cri

    def _report(
        self,
        solution: BackendSolution,
        names: tuple[str, ...],
        hard: tuple[str, ...],
        records: dict[str, TaskRecord],
        events: StepEvents,
    ) -> None:
        for level in solution.damped:
            events.add("damped", f"{level.name}: damped near a singularity (sigma_min {level.sigma_min:.2g})")
        for name in names:
            rec = records[name]
            if rec.status not in ("ok", "end of path"):
                events.add("degraded", f"{name}: {rec.status}")
            if rec.note:
                events.notes.append(f"{name}: {rec.note}")
        for name in hard:  # hard tasks: their notes (what is close to binding)
            if records[name].note:
                events.notes.append(f"{name}: {records[name].note}")
        if solution.problem:
            events.add("degraded", f"{self.backend.name}: {solution.problem}")

    def _errors(self, d_norm: float, angle: float, records: dict[str, TaskRecord]) -> StepErrors:
        app, pf = records.get("approach"), records.get("path_following")
        e_app = math.nan if app is None else math.hypot(*app.error.tolist())
        d_pf = math.nan if pf is None else math.hypot(*pf.error.tolist())
        alpha = self.ucm_weight(d_norm) if self._ucm and self._phases.phase == "inside" else math.nan
        return tuple.__new__(StepErrors, (angle, d_norm, d_pf, e_app, alpha, self.path_following.tracker.s))

    def _kinematics(self, state: pin.SE3 | ArrayLike | Kinematics) -> Kinematics:
        if isinstance(state, Kinematics):
            return self._given(state)
        if self.robot is None:
            return tuple.__new__(Kinematics, (pose("state", state), None, None))
        q = vector("state", state, self.robot.model.nq)
        oMe, J_e = self.robot.kinematics(q, self._data)
        return Kinematics(oMe, q, J_e)

    def _given(self, k: Kinematics) -> Kinematics:
        """A caller's :class:`Kinematics`, checked: ``q`` and ``J_e`` exactly when there is a robot."""
        if self.robot is None:
            if k.q is not None or k.J_e is not None:
                raise InvalidArgumentError("state", "a Kinematics without q and J_e (no robot)", k)
            return Kinematics(pose("state.oMe", k.oMe))
        shape = (6, self.robot.model.nv)
        if k.J_e is None or np.shape(k.J_e) != shape or not np.all(np.isfinite(k.J_e)):
            raise InvalidArgumentError("state", f"a Kinematics with a finite J_e of shape {shape}", k)
        if k.q is None:
            raise InvalidArgumentError("state", "a Kinematics with the joint positions q (on a robot)", k)
        q = vector("state.q", k.q, self.robot.model.nq)
        return Kinematics(pose("state.oMe", k.oMe), q, np.asarray(k.J_e, dtype=float))


def _robot_for(robot: str | Robot | None, scenario: Scenario) -> tuple[Robot | None, Array | None]:
    """The placed robot and its start configuration, or (None, None) without a robot."""
    if robot is None:
        return None, None
    from . import robots

    if isinstance(robot, robots.Robot):
        return robot, robots.inverse_kinematics(robot, scenario.start)
    if not isinstance(robot, str) or robot not in robots.ROBOTS:
        raise UnknownNameError("robot", robot, ["None", *robots.ROBOTS])
    return robots.place_for(robot, scenario)
