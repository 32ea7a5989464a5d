"""One point of a reachability map: the controller run from the incision to it, and its record.

The run is :func:`qpucm.simulate` of the setup with a straight path from O_r to the point
(:meth:`ReachSpec.scenario_for`). The point is **reachable** when every one of these holds:

- the run completed: the tip reached the path's end (not stalled, not at the time limit);
- the tip ended within ``tolerance`` of the point;
- no step was a fault (a lost state);
- the incision held: at every step inside, the tool's centre line passed within the incision
  tolerance of O_r (``incision_error_mm``), going into the body (along r_y), at a point of the
  tool's body: not beyond its tip (the tip came back out) nor beyond O_e (the end-effector
  inside; the controller works on the tool's extended centre line and does not see that);
- with obstacles: no step in collision and a minimum clearance of at least ``margin``;
- with a robot: no joint beyond its limits.

Otherwise ``why`` says which failed. The **screen** (``ReachSpec.screen``) records a point farther
from O_r than :attr:`ReachSpec.reach_bound` as unreachable without a run (``screened``): the tip is
no farther from O_r than the incision tolerance plus the arc length of the tool inside (at most its
length), so no run could call such a point reachable. It rejects nothing else.
"""

from __future__ import annotations

import math
import os
import socket
import time
from typing import Any

import numpy as np
import pinocchio as pin

from ..errors import InvalidArgumentError
from ..robots import Robot, UnreachablePoseError
from ..sim import Result, simulate
from ..sweep.worker import failed_record, versions
from .spec import ReachCase, ReachSpec

__all__ = ["FIELDS", "evaluate", "reach_point", "run_point"]

#: The measures of a record, beside ``reachable``, ``screened``, ``outcome`` and ``why``.
FIELDS = (
    "min_clearance_mm",
    "collision_steps",
    "incision_error_mm",
    "rcm_angle_deg",
    "insertion_mm",
    "joint_margin",
    "joint_limit_violation",
    "tip_error_mm",
    "steps",
)
_SLACK = 1e-9  # [m] rounding allowed on the incision's place on the tool's body
_ROBOTS: dict[str, Robot] = {}  # a worker's placed robots, by the spec's identity


def _robot(spec: ReachSpec, case: ReachCase) -> Robot | None:
    """The robot placed for the reference start, once per worker (a URDF arm loaded once)."""
    if spec.robot is None:
        return None
    tag = f"{case.setup}/{spec.robot_identity()}/{spec.start}"
    if tag not in _ROBOTS:
        placed = spec.placed_robot()
        assert placed is not None
        _ROBOTS[tag] = placed
    return _ROBOTS[tag]


def _record(case: ReachCase, seconds: float, **fields: Any) -> dict[str, Any]:
    return {
        "key": case.key,
        "seed": case.seed,
        **case.identity(),
        "status": "ok",
        "error": None,
        **fields,
        "run": {"host": socket.gethostname(), "pid": os.getpid(), "seconds": seconds},
        "versions": versions(),
    }


def _screened(spec: ReachSpec, distance: float) -> dict[str, Any]:
    why = (
        f"screened: {distance / 1e-3:.4g} mm from O_r, beyond the tool's reach of {spec.reach_bound / 1e-3:.4g} mm "
        "(its length + the incision tolerance + the tolerance)"
    )
    nan = math.nan
    measures: dict[str, Any] = dict.fromkeys(FIELDS, nan)
    measures |= {"collision_steps": 0, "steps": 0, "joint_limit_violation": 0.0}
    return {"reachable": False, "screened": True, "outcome": "screened", "why": [why], **measures}


def _incision_on_tool(result: Result) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """At each step past the approach, of the closest point of the tool's extended centre line to
    O_r: the arc length from it to the tip (the tool inside) [m], its distance to O_r [m], and the
    tool's tangent there along r_y (> 0: the tool goes into the body there)."""
    sc, traj = result.scenario, result.trajectory
    tool, origin, r_y = sc.tool, sc.incision.translation, sc.incision.rotation[:, 1]
    rows = np.flatnonzero(traj.phase != "outside")
    inside, off, inward = np.empty(len(rows)), np.empty(len(rows)), np.empty(len(rows))
    for n, k in enumerate(rows):
        oMe = pin.XYZQUATToSE3(traj.oMe[k])
        p = oMe.actInv(origin)
        tp = tool.project(p)
        inside[n], off[n] = tool.length - tp.s, float(np.linalg.norm(p - tp.point))
        inward[n] = float(r_y @ (oMe.rotation @ tp.tangent))
    return inside, off, inward


def _joint_margin(result: Result) -> float:
    """The smallest distance of a joint to its nearest limit over the run [rad or m] (NaN without a
    robot, or with no finite limit); < 0: beyond it."""
    robot, q = result.robot, result.trajectory.q
    if robot is None or q.size == 0:
        return math.nan
    finite = np.isfinite(robot.q_min) & np.isfinite(robot.q_max)
    if not finite.any():
        return math.nan
    return float(np.min(np.minimum(q[:, finite] - robot.q_min[finite], robot.q_max[finite] - q[:, finite])))


def _judge(spec: ReachSpec, point: np.ndarray, result: Result) -> dict[str, Any]:
    """The record's fields of a finished run: the measures, ``reachable`` and ``why`` (not)."""
    m, traj, sc = result.metrics, result.trajectory, result.scenario
    inside, off, inward = _incision_on_tool(result)
    obstacles = bool(sc.obstacles)
    fields: dict[str, Any] = {
        "min_clearance_mm": float(m["clearance_mm"]["min"]) if obstacles else math.nan,
        "collision_steps": int(m["collision_steps"]) if obstacles else 0,
        "incision_error_mm": float(np.max(off)) / 1e-3 if off.size else math.nan,
        "rcm_angle_deg": float(np.max(traj.rcm_angle_deg[traj.phase != "outside"])) if off.size else math.nan,
        "insertion_mm": float(np.max(inside)) / 1e-3 if inside.size else math.nan,
        "joint_margin": _joint_margin(result),
        "joint_limit_violation": float(m["joint_limit_violation"]),
        "tip_error_mm": float(np.linalg.norm(traj.tip[-1] - point)) / 1e-3 if len(traj) else math.nan,
        "steps": len(traj),
    }
    why = []
    if m["outcome"] != "completed":
        reason = m.get("stop_reason") or f"{sc.duration:g} s"
        why.append(f"{m['outcome']}: {reason}")
    if not fields["tip_error_mm"] <= spec.tolerance / 1e-3:
        why.append(
            f"the tip ended {fields['tip_error_mm']:.3g} mm from the point (tolerance {spec.tolerance / 1e-3:g})"
        )
    if m.get("fault_steps"):
        why.append(f"{m['fault_steps']} fault steps (a lost state)")
    if off.size == 0:
        why.append("the tip never reached the incision")
    else:
        if not fields["incision_error_mm"] <= spec.incision_bound / 1e-3:
            bound = spec.incision_bound / 1e-3
            why.append(f"the tool passed {fields['incision_error_mm']:.3g} mm from O_r (tolerance {bound:g})")
        if float(np.max(inside)) > sc.tool.length + _SLACK:
            length = sc.tool.length / 1e-3
            why.append(f"the tool went {fields['insertion_mm']:.4g} mm in, beyond its length {length:g} mm")
        if float(np.min(inward)) <= 0.0:
            why.append("the tool passed the incision going out of the body (its tangent there against r_y)")
        if float(np.min(inside)) < -spec.tolerance:
            why.append(f"the tip came {-1e3 * float(np.min(inside)):.3g} mm back out through the incision")
    if obstacles:
        if fields["collision_steps"]:
            why.append(f"{fields['collision_steps']} steps in collision")
        elif not fields["min_clearance_mm"] >= spec.margin / 1e-3:
            why.append(f"clearance {fields['min_clearance_mm']:.3g} mm < margin {spec.margin / 1e-3:g} mm")
    if fields["joint_limit_violation"] > 0.0:
        why.append(f"a joint {fields['joint_limit_violation']:.3g} beyond its limit")
    return {"reachable": not why, "screened": False, "outcome": m["outcome"], "why": why, **fields}


def _no_start(why: str) -> dict[str, Any]:
    """The fields of a point whose run cannot start (the tool aimed at it is in an obstacle, or the
    robot cannot reach that start)."""
    measures: dict[str, Any] = dict.fromkeys(FIELDS, math.nan)
    measures |= {"collision_steps": 0, "steps": 0, "joint_limit_violation": 0.0}
    return {"reachable": False, "screened": False, "outcome": "no start", "why": [why], **measures}


def evaluate(case: ReachCase, spec: ReachSpec) -> dict[str, Any]:
    """The record of ``case`` (a point of ``spec``'s map): screened, or judged from its run.
    Raises what the run raises (but a start that cannot be: a record of that)."""
    t0 = time.perf_counter()
    point = case.point
    distance = float(np.linalg.norm(point))
    if spec.screen and distance > spec.reach_bound:
        return _record(case, time.perf_counter() - t0, **_screened(spec, distance))
    try:
        sc = spec.scenario_for(point)
    except InvalidArgumentError as e:
        if not e.argument.startswith("obstacles["):
            raise
        return _record(case, time.perf_counter() - t0, **_no_start(f"the tool aimed at the point: {e}"))
    try:
        result = simulate(sc, robot=_robot(spec, case), **spec.simulate_options())
    except UnreachablePoseError as e:
        return _record(case, time.perf_counter() - t0, **_no_start(f"the robot cannot reach the start: {e}"))
    return _record(case, time.perf_counter() - t0, **_judge(spec, point, result))


def run_point(case: ReachCase, spec: ReachSpec) -> dict[str, Any]:
    """The sweep engine's job for a map's point: its record; a run that raised is recorded as
    failed (``status`` "failed", ``error``) and never raises."""
    t0 = time.perf_counter()
    try:
        return evaluate(case, spec)
    except Exception as e:
        return failed_record(case, e, time.perf_counter() - t0)


def reach_point(spec: ReachSpec, point: Any) -> dict[str, Any]:
    """The record of one point (R_r [m]) of ``spec``'s map, run here: ``reachable``, ``screened``,
    ``outcome``, ``why`` (what failed), :data:`FIELDS` and ``run.seconds`` (the wall time [s])."""
    return run_point(spec.case(point), spec)
