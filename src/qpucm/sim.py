"""Kinematic simulation: ``Controller.step`` and ``oMe <- oMe * exp6(v_e dt)`` in a loop."""

from __future__ import annotations

import csv
import os
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, cast

import numpy as np
import pinocchio as pin

from .clearance_log import ClearanceLog
from .command import Command, StepErrors
from .controller import BackendName, Controller
from .errors import InvalidArgumentError
from .hierarchy import Projector

if TYPE_CHECKING:
    from .robots import Robot
from ._array import Array
from .metrics import compute_metrics
from .scenario import Scenario
from .sensor import PoseSensor, errors_at, measured_kinematics
from .tasks import Task


@dataclass(frozen=True)
class Trajectory:
    """What a simulation logged, one row per control step (N rows).

    Columns carry their unit in their name where it is not SI:
    ``t`` [s]; ``phase``, ``region``, ``status`` (str); ``oMe`` (N, 7) as
    Pinocchio's XYZQUAT [m, unit quaternion x y z w]; ``tip`` (N, 3) in R_r [m];
    ``rcm_angle_deg``; ``d_rcm_mm``; ``d_pf_mm`` (NaN outside); ``e_app_mm``
    (NaN inside); ``alpha_obs`` (NaN unless UCM inside); ``progress`` [m];
    ``twist`` (N, 6) in R_e [m/s, rad/s]; with a robot, ``q`` (N, nq) and ``dq`` (N, nv)
    the joint positions [m or rad] and velocity commands (shape (N, 0) without one);
    ``clearance_mm``, the smallest distance from the tool's body (and the robot's) to an obstacle
    (NaN without obstacles; < 0: a collision), and ``closest_obstacle``, that obstacle's name.
    """

    t: Array
    phase: np.ndarray
    region: np.ndarray
    status: np.ndarray
    oMe: Array
    tip: Array
    rcm_angle_deg: Array
    d_rcm_mm: Array
    d_pf_mm: Array
    e_app_mm: Array
    alpha_obs: Array
    progress: Array
    twist: Array
    q: Array
    dq: Array
    clearance_mm: Array
    closest_obstacle: np.ndarray

    def __len__(self) -> int:
        return len(self.t)

    def to_csv(self, path: str | os.PathLike[str]) -> None:
        """Write the trajectory as CSV, one row per step; each column's unit is in its name."""
        cols: dict[str, np.ndarray] = {
            "t_s": self.t,
            "phase": self.phase,
            "region": self.region,
            "status": self.status,
            "rcm_angle_deg": self.rcm_angle_deg,
            "d_rcm_mm": self.d_rcm_mm,
            "d_pf_mm": self.d_pf_mm,
            "e_app_mm": self.e_app_mm,
            "alpha_obs": self.alpha_obs,
            "progress_mm": 1e3 * self.progress,
            "clearance_mm": self.clearance_mm,
            "closest_obstacle": self.closest_obstacle,
        }
        for i, axis in enumerate("xyz"):
            cols[f"tip_{axis}_mm"] = 1e3 * self.tip[:, i]
        for i, name in enumerate(("x_m", "y_m", "z_m", "qx", "qy", "qz", "qw")):
            cols[f"oMe_{name}"] = self.oMe[:, i]
        for i, name in enumerate(("vx_m_s", "vy_m_s", "vz_m_s", "wx_rad_s", "wy_rad_s", "wz_rad_s")):
            cols[f"twist_{name}"] = self.twist[:, i]
        for j in range(self.q.shape[1]):
            cols[f"q{j}"] = self.q[:, j]
            cols[f"dq{j}"] = self.dq[:, j]
        with open(path, "w", newline="", encoding="utf-8") as f:
            writer = csv.writer(f)
            writer.writerow(cols)
            writer.writerows(zip(*(c.tolist() for c in cols.values()), strict=True))


@dataclass(frozen=True)
class Result:
    """A finished simulation: its trajectory, metrics and whether it reached the path's end.

    ``robot`` is the robot model used (None without one); ``notes`` counts the kinds of
    events the steps reported.
    """

    scenario: Scenario
    backend: str
    projector: str
    solver: str | None
    robot: Robot | None
    trajectory: Trajectory
    metrics: dict[str, Any]
    completed: bool
    notes: dict[str, int] = field(default_factory=dict)


def trajectory_row(
    ctrl: Controller,
    t: float,
    cmd: Command,
    oMe: pin.SE3,
    errors: StepErrors,
    state: pin.SE3 | Array,
    rMo: pin.SE3,
    tip_e: Array,
    clearance: ClearanceLog,
) -> tuple[Any, ...]:
    """One row of :class:`Trajectory`: the step at time ``t`` [s], its command, the pose ``oMe``
    and ``errors`` the row logs (the true ones when the controller saw a measurement), and
    ``state`` (the joint positions, with a robot); ``rMo`` is the incision frame's inverse,
    ``tip_e`` the tool tip in R_e and ``clearance`` the run's log of the distance to the obstacles."""
    empty = np.zeros(0)
    return (
        t,
        cmd.phase,
        cmd.region,
        cmd.status,
        pin.SE3ToXYZQUAT(oMe),
        rMo.act(oMe.act(tip_e)),
        np.degrees(errors.rcm_angle),
        1e3 * errors.d_rcm,
        1e3 * errors.d_pf,
        1e3 * errors.e_app,
        errors.alpha_obs,
        errors.progress,
        cmd.twist,
        empty if ctrl.robot is None else state,
        empty if ctrl.robot is None else cmd.velocity,
        *_mm(clearance.at(oMe, None if ctrl.robot is None else cast(Array, state))),
    )


def _mm(clearance: tuple[float, str]) -> tuple[float, str]:
    return 1e3 * clearance[0], clearance[1]


def run_outcome(traj: Trajectory, completed: bool, notes: Sequence[str] = ()) -> dict[str, Any]:
    """How a run ended, as metrics: ``outcome`` "completed", "stalled" (the controller stopped it: no
    progress for the scenario's ``stall_time``), "fault" (stalled on a lost state) or "time limit";
    ``stop_reason``, why the controller stopped it ("" otherwise); ``fault_steps``, the steps with a
    lost state. ``notes``: the last step's notes."""
    faults = int(np.count_nonzero(traj.status == "fault"))
    stalled = next((n for n in notes if n.startswith("stalled: ")), "") if len(traj) else ""
    if completed or not stalled:
        return {"outcome": "completed" if completed else "time limit", "stop_reason": "", "fault_steps": faults}
    reason = stalled.removeprefix("stalled: ")
    return {"outcome": "fault" if "; lost: " in reason else "stalled", "stop_reason": reason, "fault_steps": faults}


def simulate(
    scenario: Scenario,
    backend: BackendName = "projection",
    robot: str | Robot | None = None,
    solver: str | None = None,
    projector: Projector = "exact",
    progress: Callable[[float, float], None] | None = None,
    sensor: PoseSensor | None = None,
    tasks: Mapping[str, Task] | None = None,
) -> Result:
    """Run ``scenario`` from its start until the path's end or ``scenario.duration``.

    Without a robot the pose is integrated as ``oMe <- oMe * exp6(v_e dt)``; with one,
    ``q <- integrate(q, dq dt)`` from the configuration inverse kinematics finds for
    ``scenario.start``. Returns a :class:`Result`; ``Result.metrics`` summarises the
    inside phase (see :func:`~qpucm.metrics.compute_metrics`). ``progress(s, length)`` is
    called after each step with the arc length ``s`` reached on the path and the path's ``length`` [m].

    With a ``sensor``, the controller steps on ``sensor.measure(t, oMe)`` (a held, noisy, late camera
    frame; on a robot, with the true joint positions and Jacobian: :func:`~qpucm.sensor.measured_kinematics`)
    while the trajectory logs the true pose and its errors.
    ``tasks``: the user's own tasks, by the names ``scenario.stack`` gives them (see :class:`Controller`).
    """
    if sensor is not None and not isinstance(sensor, PoseSensor):
        raise InvalidArgumentError("sensor", "None or a qpucm.PoseSensor", sensor)
    ctrl = Controller(scenario, backend=backend, solver=solver, robot=robot, projector=projector, tasks=tasks)
    if sensor is not None:
        sensor.reset()
    data = None if ctrl.robot is None else ctrl.robot.data()  # the true pose, for the sensor
    dt = scenario.dt
    n_max = int(np.ceil(scenario.duration / dt)) + 1
    state = ctrl.start_state
    rMo = scenario.incision.inverse()
    tip_e = scenario.tool.tip
    rows: list[tuple[Any, ...]] = []
    notes: Counter[str] = Counter()
    log = ClearanceLog(ctrl)
    completed = False
    for k in range(n_max):
        if sensor is None:
            cmd = ctrl.step(state)
            oMe = cmd.oMe
        elif ctrl.robot is None:
            oMe = cast(pin.SE3, state)  # the true pose
            cmd = ctrl.step(sensor.measure(k * dt, oMe))
        else:
            assert data is not None
            oMe, seen = measured_kinematics(sensor, k * dt, ctrl.robot, cast(Array, state), data)
            cmd = ctrl.step(seen)
        e = cmd.errors if sensor is None else errors_at(ctrl, oMe)
        rows.append(trajectory_row(ctrl, k * dt, cmd, oMe, e, state, rMo, tip_e, log))
        notes.update(note.split(" (")[0] for note in cmd.notes)
        if progress is not None:
            progress(float(e.progress), scenario.path.length)
        if cmd.phase == "done":
            completed = True
            break
        if cmd.status == "stalled":  # the controller stopped the run
            break
        if ctrl.robot is None:
            state = oMe * pin.exp6(cmd.velocity * dt)
        else:
            state = pin.integrate(ctrl.robot.model, state, cmd.velocity * dt)
    cols = list(zip(*rows, strict=True))
    traj = Trajectory(*(np.array(c) for c in cols))
    metrics = compute_metrics(traj, completed, ctrl.robot, obstacles=bool(scenario.obstacles))
    metrics.update(run_outcome(traj, completed, cmd.notes))
    solver = ctrl.backend.solver
    return Result(scenario, backend, projector, solver, ctrl.robot, traj, metrics, completed, dict(notes))
