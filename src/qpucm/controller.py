"""The controller: one call of :meth:`Controller.step` per control period."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ._jit import kernel
from ._validate import pose, vector
from .command import SEVERITY, Command, Status, StepErrors
from .errors import InvalidArgumentError
from .geometry.incision import IncisionGeometry
from .hierarchy import Phase, Projector, Region, region_of, task_stack
from .hierarchy.backend import BACKENDS, Backend, BackendSolution, HQPBackend, make_backend
from .hierarchy.hqp import ExplicitBounds, HardConstraints
from .inside import InsidePhase, InsideRCM, InsideUCM, UCMRecords, reports, supports
from .scenario import Scenario
from .tasks import ApproachTask, Bounds, PathFollowingTask, RCMTask, TaskRecord, UCMTask
from .tasks.task import Array

if TYPE_CHECKING:
    from .robots import Robot

__all__ = ["BACKENDS", "Backend", "Command", "Controller", "StepErrors"]


class Controller:
    """Task-priority controller for a scenario (section 5.2).

    Args:
        scenario: what to do.
        backend: "projection" (the paper's projection-gradient hierarchy) or "hqp"
            (a hierarchical QP with the limits above every task).
        solver: the "hqp" backend's solver (see :data:`qpucm.hierarchy.hqp.SOLVERS`;
            default "daqp-hierarchical"); None for "projection".
        robot: None (the command is the end-effector twist), "hexapod", "panda" (placed
            for the scenario, see :func:`qpucm.robots.place_for`) or a :class:`qpucm.robots.Robot`
            (the command is then its joint velocities).
        projector: "exact" (successive null-space form) or "paper" (eqs 46-49 as printed;
            projection backend only).
    """

    def __init__(
        self,
        scenario: Scenario,
        backend: Backend = "projection",
        solver: str | None = None,
        robot: str | Robot | None = None,
        projector: Projector = "exact",
    ) -> None:
        if not isinstance(scenario, Scenario):
            raise InvalidArgumentError("scenario", "a qpucm.Scenario", scenario)
        self.backend = make_backend(backend, solver, projector)
        self.scenario = sc = scenario
        self.robot, self.q_start = _robot_for(robot, sc)
        self._data = self.robot.data() if self.robot is not None else None
        self.rcm = RCMTask(sc.tool, sc.incision, sc.lam)
        self.ucm = UCMTask(
            sc.tool, sc.incision, sc.lam, sc.d_min, sc.d_max, sc.d_cri, sc.ucm_weight, sc.ucm_damping, WALL_GAIN / sc.dt
        )
        self.approach = ApproachTask(sc.tool, sc.incision, sc.gamma)
        self.path_following = PathFollowingTask(sc.tool, sc.incision, sc.path, sc.v_tis, sc.beta, sc.path_window)
        self.phase: Phase = "outside"
        # the inside phase in one or two compiled calls (same results; see qpucm.inside)
        hierarchy = getattr(self.backend, "hierarchy", None)
        self._inside: InsidePhase | None = None
        if supports(self.rcm) and hierarchy is not None:
            d, projector = hierarchy.damping, hierarchy.projector
            self._inside = (
                InsideRCM(self.rcm, self.path_following, d, projector)
                if sc.mode == "rcm"
                else InsideUCM(self.ucm, self.path_following, d, projector)
            )
        self._stacks: dict[tuple[Phase, Region], tuple[str, ...]] = {}
        # the largest box inside the norm bounds of the twist
        self._box = np.r_[np.full(3, sc.max_linear_speed), np.full(3, sc.max_angular_speed)] / np.sqrt(3.0)
        self._neg_box = -self._box
        self._wall_and_neg_box = np.concatenate(
            ((-np.inf,), self._neg_box)
        )  # the UCM wall's lower bound, then the box's
        self._twist_bounds: ExplicitBounds = (
            self._neg_box,
            self._box,
            np.zeros((0, 6)),
            np.zeros(0),
            np.zeros(0),
        )

    @property
    def start_state(self) -> pin.SE3 | Array:
        """The state a run starts from: ``scenario.start``, or the robot's IK configuration for it."""
        return self.scenario.start.copy() if self.q_start is None else self.q_start.copy()

    def reset(self) -> None:
        """Back to the outside phase, at the start of the path."""
        self.phase = "outside"
        self.path_following.reset()

    def step(self, state: pin.SE3 | ArrayLike) -> Command:
        """The command for ``state``: the pose ``oMe`` (no robot) or the joint configuration ``q``."""
        oMe, q, J_e = self._read_state(state)
        events = _Events()
        q_bounds = None
        if q is not None and self.robot is not None:
            r = self.robot
            q_bounds = _joint_bounds(q, r.q_min, r.q_max, r.v_max, LIMIT_GAIN / self.scenario.dt)
            if q_bounds[2] > 1e-12:
                events.add("degraded", f"a joint is beyond its limit (by {q_bounds[2]:.3g})")
        n = 6 if J_e is None else J_e.shape[1]
        if isinstance(self._inside, InsideUCM) and self.phase == "inside":
            stack, statuses, solution, region, errors = self._solve_inside_ucm(oMe, q_bounds, J_e, n, events)
        elif isinstance(self._inside, InsideRCM) and self.phase == "inside":
            stack, statuses, solution, region, errors = self._solve_inside_rcm(oMe, q_bounds, J_e, n)
        else:
            stack, statuses, solution, region, errors = self._solve(oMe, q_bounds, J_e, n, events)
        for level in solution.levels:
            if level.adaptive:
                events.add("damped", f"{level.name}: damped near a singularity (sigma_min {level.sigma_min:.2g})")
        for name, status in statuses:
            if status not in ("ok", "end of path"):
                events.add("degraded", f"{name}: {status}")
        if solution.problem:
            events.add("degraded", f"{self.backend.name}: {solution.problem}")
        v, twist = self._bounded(solution.velocity, J_e, events)
        return Command(v, twist, oMe, self.phase, region, stack, events.status, tuple(events.notes), errors)

    def _solve(
        self, oMe: pin.SE3, q_bounds: JointBounds | None, J_e: Array | None, n: int, events: _Events
    ) -> tuple[tuple[str, ...], list[tuple[str, str]], BackendSolution, Region, StepErrors]:
        """The step's stack, its records' ``(name, status)``, the backend's solution, the UCM region
        and the errors (``q_bounds``: :func:`_joint_bounds` on a robot)."""
        g = self.rcm.geometry(oMe)
        records, e_app, d_pf = self._evaluate_tasks(oMe, g)
        if J_e is not None:  # chain every task with the robot's frame Jacobian (LOCAL)
            records = {name: _chained(rec, J_e) for name, rec in records.items()}
        ucm = "ucm" in records
        sc = self.scenario
        region: Region = region_of(g.d_norm, sc.d_min, sc.d_cri) if ucm else "-"
        hard = self._hard_constraints(q_bounds, J_e, records.get("ucm")) if self.backend.enforces_limits else _NO_LIMITS
        stack = self._stack(region)
        stacked = self._records(stack, records, oMe, g, J_e)
        solution = self.backend.solve(stacked, n, hard)
        wall = records["ucm"].bounds if region == "safe" else None
        if wall is not None and g.d_norm + sc.dt * float(wall.G[0] @ solution.velocity) >= sc.d_cri:
            # the safe-region command would cross the wall within one period: alignment first now
            region = "critical"
            stack = self._stack(region)
            stacked = self._records(stack, records, oMe, g, J_e)
            solution = self.backend.solve(stacked, n, hard)
            events.notes.append("wall ahead: alignment first for this step")
        weight = self.ucm.weight(g.d_norm) if ucm else math.nan
        errors = StepErrors(g.angle, g.d_norm, d_pf, e_app, weight, self.path_following.tracker.s)
        return stack, [(rec.name, rec.status) for rec in stacked], solution, region, errors

    def _solve_inside_rcm(
        self, oMe: pin.SE3, q_bounds: JointBounds | None, J_e: Array | None, n: int
    ) -> tuple[tuple[str, ...], list[tuple[str, str]], BackendSolution, Region, StepErrors]:
        """:meth:`_solve` for the inside phase of the RCM mode, by :class:`~qpucm.inside.InsideRCM`.

        The level reports are built only when a level was damped or the general path is
        taken (the step reads them only then)."""
        assert isinstance(self._inside, InsideRCM)
        hqp = self.backend if isinstance(self.backend, HQPBackend) else None
        bounds: ExplicitBounds | None = None  # as explicit_bounds gives them
        if hqp is not None and hqp.solves_stacks:
            bounds = self._twist_bounds
            if q_bounds is not None and J_e is not None:  # joints, then the twist box on J_e v
                bounds = (q_bounds[0], q_bounds[1], J_e, self._neg_box, self._box)
        ins = self._inside.evaluate(oMe.rotation, oMe.translation, J_e, hqp is None, bounds)
        errors = StepErrors(ins.angle, ins.d_norm, ins.d_pf, math.nan, math.nan, ins.s)
        if ins.at_end:
            self.phase = "done"
            return self._stack("-"), [], self.backend.solve([], n, self._hard(q_bounds, J_e)), "-", errors
        statuses = [] if ins.rcm_status == "ok" else [("rcm", ins.rcm_status)]
        x = None if hqp is None or ins.stack is None or bounds is None else hqp.solve_stack(ins.stack, bounds)
        if hqp is None or x is not None:
            reports = ins.reports() if ins.damped else ()
            solution = BackendSolution(ins.velocity if x is None else x, reports)
        else:  # a cut, no rows, or DAQP did not succeed: the general path retries and says why
            solution = hqp.solve_with_reports(ins.records(), ins.reports(), n, self._hard(q_bounds, J_e))
        return self._stack("-"), statuses, solution, "-", errors

    def _solve_inside_ucm(
        self, oMe: pin.SE3, q_bounds: JointBounds | None, J_e: Array | None, n: int, events: _Events
    ) -> tuple[tuple[str, ...], list[tuple[str, str]], BackendSolution, Region, StepErrors]:
        """:meth:`_solve` for the inside phase of the UCM mode, by :class:`~qpucm.inside.InsideUCM`."""
        inside = self._inside
        assert isinstance(inside, InsideUCM)
        sc, ucm = self.scenario, self.ucm
        rec = inside.records(oMe.rotation, oMe.translation, J_e)
        if rec.at_end:
            self.phase = "done"
            errors = StepErrors(rec.angle, rec.d_norm, rec.d_pf, math.nan, math.nan, rec.s)
            return self._stack("-"), [], self.backend.solve([], n, self._hard(q_bounds, J_e)), "-", errors
        region = region_of(rec.d_norm, sc.d_min, sc.d_cri)
        bound = ucm.bound_gain * (ucm.d_cri - ucm.margin - rec.d_norm)
        bounds = None  # the hard constraints as explicit_bounds gives them, the wall first (hqp only)
        if self.backend.enforces_limits:
            if q_bounds is None or J_e is None:
                bounds = (self._neg_box, self._box, rec.wall[None, :], _NO_LOWER, np.array([bound]))
            else:
                G = np.vstack((rec.wall, J_e))
                upper = np.concatenate(((bound,), self._box))
                bounds = (q_bounds[0], q_bounds[1], G, self._wall_and_neg_box, upper)
        stack = self._stack(region)
        solution = self._inside_ucm_solution(rec, stack, n, bounds, bound, q_bounds, J_e)
        if region == "safe" and rec.d_norm + sc.dt * float(rec.wall @ solution.velocity) >= sc.d_cri:
            # the safe-region command would cross the wall within one period: alignment first now
            region = "critical"
            stack = self._stack(region)
            solution = self._inside_ucm_solution(rec, stack, n, bounds, bound, q_bounds, J_e)
            events.notes.append("wall ahead: alignment first for this step")
        errors = StepErrors(rec.angle, rec.d_norm, rec.d_pf, math.nan, rec.alpha, rec.s)
        statuses = [] if rec.status == "ok" else [("ucm" if "ucm" in stack else "rcm", rec.status)]
        return stack, statuses, solution, region, errors

    def _inside_ucm_solution(
        self,
        rec: UCMRecords,
        stack: tuple[str, ...],
        n: int,
        bounds: ExplicitBounds | None,
        bound: float,
        q_bounds: JointBounds | None,
        J_e: Array | None,
    ) -> BackendSolution:
        """The backend's solution for ``stack`` from the compiled records (the general path's
        records only if DAQP's direct path does not take it)."""
        inside = self._inside
        assert isinstance(inside, InsideUCM)
        levels = inside.levels(rec, stack)
        hqp = self.backend if isinstance(self.backend, HQPBackend) else None
        v, info, damped = inside.hierarchy(levels, n, velocity=hqp is None)
        if hqp is None:
            return BackendSolution(v, reports(stack, info) if damped else ())
        x = None
        if hqp.solves_stacks and bounds is not None:
            taking = inside.taking_part(levels, info)
            dstack = inside.stack(taking, bounds)
            x = hqp.solve_stack(dstack, bounds) if dstack is not None else hqp.solve_levels(n, taking, bounds)
        if x is not None:
            return BackendSolution(x, reports(stack, info) if damped else ())
        records = rec.records(stack, self.ucm.damping, bound)
        wall = next(r for r in records if r.name == "ucm") if "ucm" in stack else rec.records(("ucm",), 0.0, bound)[0]
        hard = self._hard_constraints(q_bounds, J_e, wall)
        return hqp.solve_with_reports(records, reports(stack, info), n, hard)

    def _hard(self, q_bounds: JointBounds | None, J_e: Array | None) -> HardConstraints:
        """The backend's hard constraints without the UCM wall (none if it enforces no limits)."""
        return self._hard_constraints(q_bounds, J_e, None) if self.backend.enforces_limits else _NO_LIMITS

    def _read_state(self, state: pin.SE3 | ArrayLike) -> tuple[pin.SE3, Array | None, Array | None]:
        """``(oMe, q, J_e)`` from a pose (no robot: q and J_e are None) or a joint configuration."""
        if self.robot is None:
            return pose("state", state), None, None
        q = vector("state", state, self.robot.model.nq)
        oMe, J_e = self.robot.kinematics(q, self._data)
        return oMe, q, J_e

    def _evaluate_tasks(self, oMe: pin.SE3, g: IncisionGeometry) -> tuple[dict[str, TaskRecord], float, float]:
        """Advance the phase and evaluate its tasks (but the alignment, see :meth:`_records`).

        Returns the records, ``||e_app||`` and ``||d_pf||``.
        """
        sc = self.scenario
        records: dict[str, TaskRecord] = {}
        e_app = d_pf = math.nan
        if self.phase == "outside":
            records["approach"] = rec = self.approach.evaluate(oMe)
            e_app = math.hypot(*rec.error.tolist())
            if e_app < sc.approach_tolerance and g.angle < sc.angle_tolerance:
                self.phase = "inside"
        if self.phase == "inside":
            records["path_following"] = rec = self.path_following.evaluate(oMe)
            d_pf = math.hypot(*rec.error.tolist())
            if rec.status == "end of path":
                self.phase = "done"
        if sc.mode == "ucm" and self.phase == "inside":
            records["ucm"] = self.ucm.evaluate(oMe, g)
        if self.robot is not None:
            records["no_spin"] = _NO_SPIN
        return records, e_app, d_pf

    def _records(
        self,
        stack: tuple[str, ...],
        records: dict[str, TaskRecord],
        oMe: pin.SE3,
        g: IncisionGeometry,
        J_e: Array | None,
    ) -> list[TaskRecord]:
        """The records of ``stack``; the alignment one is evaluated (and chained) only when a stack needs it."""
        if "rcm" in stack and "rcm" not in records:
            rec = self.rcm.evaluate(oMe, g)
            records["rcm"] = rec if J_e is None else _chained(rec, J_e)
        return [records[name] for name in stack]

    def _bounded(self, v: Array, J_e: Array | None, events: _Events) -> tuple[Array, Array]:
        """``(velocity, twist)`` finite and within the speed bounds (and the robot's velocity limits)."""
        sc = self.scenario
        if J_e is None:
            if not math.isfinite(sum(v.tolist())):
                v = np.zeros_like(v)
                events.add("failed", "non-finite velocity replaced by zero")
            twist = v
            vx, vy, vz, wx, wy, wz = twist.tolist()
            scale = min(
                1.0,
                _room(sc.max_linear_speed, math.hypot(vx, vy, vz)),
                _room(sc.max_angular_speed, math.hypot(wx, wy, wz)),
            )
        else:
            assert self.robot is not None
            twist, scale = _twist_and_scale(v, J_e, sc.max_linear_speed, sc.max_angular_speed, self.robot.v_max)
            if math.isnan(scale):  # a non-finite velocity
                v = np.zeros_like(v)
                events.add("failed", "non-finite velocity replaced by zero")
                twist, scale = np.zeros(6), 1.0
        if scale < 1.0 - SPEED_TOL:
            v, twist = v * scale, twist * scale
            events.add("saturated", f"velocity scaled to the speed bounds (by {scale:.3g})")
        return v, twist

    def _stack(self, region: Region) -> tuple[str, ...]:
        """The task stack of :func:`task_stack`; with a robot, a last level ``no_spin``.

        ``no_spin`` asks for zero angular velocity of R_e at the lowest priority: the
        redundancy left by the tasks (for a straight tool, the spin about its own axis)
        is then not resolved by spinning the tool when a joint limit binds.
        """
        key = (self.phase, region)
        stack = self._stacks.get(key)
        if stack is None:
            stack = task_stack(self.phase, self.scenario.mode, region)
            stack = self._stacks[key] = (*stack, "no_spin") if self.robot is not None and stack else stack
        return stack

    def _hard_constraints(
        self, q_bounds: JointBounds | None, J_e: Array | None, ucm: TaskRecord | None
    ) -> HardConstraints:
        """Limits above every task (used by the "hqp" backend).

        The twist bounds ``|v_i| <= max_linear_speed / sqrt(3)``, ``|omega_i| <= max_angular_speed / sqrt(3)``
        (so that the norms stay within the scenario's bounds);
        with a robot, also its joint position limits as velocity bounds over one period
        (``LIMIT_GAIN (q_max - q) / dt``) and its velocity limits; in UCM, the wall
        ``d/dt ||d_rcm|| <= WALL_GAIN (d_cri - ||d_rcm||) / dt``.
        """
        box, neg_box = self._box, self._neg_box
        wall = None if ucm is None else ucm.bounds
        if q_bounds is None or J_e is None:
            if wall is None:
                return HardConstraints.checked_by_caller(neg_box, box, None, None, None)
            return HardConstraints.checked_by_caller(neg_box, box, wall.G, wall.upper, wall.lower)
        if wall is None:
            G, upper, lower = J_e, box, neg_box
        else:
            G = np.vstack((wall.G, J_e))
            upper, lower = np.concatenate((wall.upper, box)), np.concatenate((wall.lower, neg_box))
        return HardConstraints.checked_by_caller(q_bounds[0], q_bounds[1], G, upper, lower)


#: Fraction of the distance to the UCM wall the tool may cover in one period: below 1 the
#: first-order bound keeps a margin for the second-order error of the step.
WALL_GAIN = 0.5
#: A velocity beyond its bounds by at most this fraction is not scaled: the ``hqp`` backend meets
#: its rows to the solvers' tolerance, and its twist box touches the norm bound when all three
#: components bind.
SPEED_TOL = 1e-9
#: Fraction of the distance to a position limit a joint may cover in one period: below 1 the
#: joint slows down before the limit, so the others take over its motion gradually.
LIMIT_GAIN = 0.2

_NO_LIMITS = HardConstraints()
_NO_LOWER = np.array([-np.inf])


@kernel
def _twist_and_scale(v: Array, J_e: Array, max_linear: float, max_angular: float, v_max: Array) -> tuple[Array, float]:
    """``(J_e v, scale)``: the largest ``scale <= 1`` that keeps the twist's linear and angular
    norms within their bounds and every joint velocity within ``v_max`` (see :meth:`Controller._bounded`);
    ``scale`` is NaN if ``v`` is not finite."""
    for i in range(v.shape[0]):
        if not np.isfinite(v[i]):
            return np.zeros(6), np.nan
    twist = J_e @ v
    scale = 1.0
    lin = np.sqrt(twist[0] ** 2 + twist[1] ** 2 + twist[2] ** 2)
    ang = np.sqrt(twist[3] ** 2 + twist[4] ** 2 + twist[5] ** 2)
    if lin > 0.0:
        scale = min(scale, max_linear / lin)
    if ang > 0.0:
        scale = min(scale, max_angular / ang)
    for i in range(v.shape[0]):
        if abs(v[i]) * scale > v_max[i]:
            scale = v_max[i] / abs(v[i])
    return twist, scale


#: ``(lower, upper, beyond)`` of :func:`_joint_bounds`.
JointBounds = tuple[Array, Array, float]


@kernel
def _joint_bounds(q: Array, q_min: Array, q_max: Array, v_max: Array, gain: float) -> JointBounds:
    """The joint velocity bounds of :meth:`Controller._hard_constraints` and how far [rad or m] the
    farthest joint is beyond its position limits (<= 0 within them).

    ``max(-v_max, gain (q_min - q)) <= qdot <= min(v_max, gain (q_max - q))``; a joint beyond a
    limit by more than one period at full speed goes back at full speed."""
    n = q.shape[0]
    lower, upper = np.empty(n), np.empty(n)
    beyond = -np.inf
    for i in range(n):
        beyond = max(beyond, q_min[i] - q[i], q[i] - q_max[i])
        lower[i] = max(-v_max[i], gain * (q_min[i] - q[i]))
        upper[i] = min(v_max[i], gain * (q_max[i] - q[i]))
        if lower[i] > upper[i]:
            lower[i] = upper[i] = -v_max[i] if q[i] > q_max[i] else v_max[i]
    return lower, upper, beyond


_NO_SPIN = TaskRecord("no_spin", np.zeros(3), np.hstack((np.zeros((3, 3)), np.eye(3))), np.zeros(3))


class _Events:
    """What happened during a step: the worst status so far and one note per event."""

    def __init__(self) -> None:
        self.status: Status = "ok"
        self.notes: list[str] = []

    def add(self, level: Status, note: str) -> None:
        self.status = max(self.status, level, key=SEVERITY.index)
        self.notes.append(note)


def _chained(rec: TaskRecord, J_e: Array) -> TaskRecord:
    """The record with its Jacobian (and bound rows) w.r.t. the joint velocities: ``J J_e``."""
    bounds = None if rec.bounds is None else Bounds(rec.bounds.G @ J_e, rec.bounds.lower, rec.bounds.upper)
    return TaskRecord(rec.name, rec.error, rec.jacobian @ J_e, rec.target, rec.damping, rec.weight, bounds, rec.status)


def _robot_for(robot: str | Robot | None, scenario: Scenario) -> tuple[Robot | None, Array | None]:
    """The placed robot and its start configuration, or (None, None) without a robot."""
    if robot is None:
        return None, None
    from . import robots

    if isinstance(robot, robots.Robot):
        return robot, robots.inverse_kinematics(robot, scenario.start)
    if not isinstance(robot, str) or robot not in robots.ROBOTS:
        from .errors import UnknownNameError

        raise UnknownNameError("robot", robot, ["None", *robots.ROBOTS])
    return robots.place_for(robot, scenario)


def _room(bound: float, norm: float) -> float:
    """``bound / norm``: the largest scale that keeps a vector of this norm within ``bound`` (inf for 0)."""
    return bound / norm if norm > 0.0 else math.inf
