"""Summary metrics of a simulated run, over its inside phase."""

from __future__ import annotations

from collections import Counter
from typing import TYPE_CHECKING, Any

import numpy as np

from .errors import InvalidArgumentError

if TYPE_CHECKING:
    from .robots import Robot
    from .sim import Trajectory

#: Metric name -> the trajectory column it summarises (inside phase only).
SUMMARISED = {"rcm_angle_deg": "rcm_angle_deg", "ucm_lateral_mm": "d_rcm_mm", "pf_mm": "d_pf_mm"}
#: The summarised metrics of a run in each mode: an RCM run has no UCM wall, so no ``ucm_lateral_mm``.
MODE_METRICS = {"rcm": ("rcm_angle_deg", "pf_mm"), "ucm": ("rcm_angle_deg", "ucm_lateral_mm", "pf_mm")}


def summary(x: np.ndarray) -> dict[str, float]:
    """Median, mean, standard deviation and maximum of ``x`` (NaN for an empty ``x``)."""
    if x.size == 0:
        return {"median": float("nan"), "mean": float("nan"), "std": float("nan"), "max": float("nan")}
    return {"median": float(np.median(x)), "mean": float(np.mean(x)), "std": float(np.std(x)), "max": float(np.max(x))}


def _names(mode: str) -> tuple[str, ...]:
    if mode not in MODE_METRICS:
        raise InvalidArgumentError("mode", "'rcm' or 'ucm'", mode)
    return MODE_METRICS[mode]


def for_mode(metrics: dict[str, Any], mode: str) -> dict[str, Any]:
    """``metrics`` without the summaries a run in ``mode`` ("rcm" | "ucm") does not report."""
    foreign = set(SUMMARISED) - set(_names(mode))
    return {k: v for k, v in metrics.items() if k not in foreign}


def compute_metrics(
    traj: Trajectory, completed: bool, robot: Robot | None = None, mode: str | None = None, obstacles: bool = False
) -> dict[str, Any]:
    """The docs/design.md metrics: for each of ``rcm_angle_deg``, ``ucm_lateral_mm`` (``||d_rcm||``)
    and ``pf_mm`` (``||d_pf||``), median / mean / std / max over the inside phase; plus
    ``joint_limit_violation`` (the largest excursion of a joint beyond its position limits
    over the whole run, in the joint's unit [m or rad]; 0 without a robot), ``steps``,
    ``inside_steps``, ``completed``, ``duration_s`` and ``status_counts``.

    With ``mode`` ("rcm" | "ucm", the scenario's), only that mode's summaries (:data:`MODE_METRICS`):
    an RCM run has no ``ucm_lateral_mm``. Without it, every summary.

    With ``obstacles``, over the whole run: ``clearance_mm`` (``min``, ``median``: the distance from the
    tool's body, and the robot's, to the closest obstacle), ``collision_steps`` (the steps where it is
    < 0) and ``closest_obstacle`` (the obstacle at the minimum).
    """
    inside = traj.phase == "inside"
    names = _names(mode) if mode is not None else tuple(SUMMARISED)
    out: dict[str, Any] = {name: summary(getattr(traj, SUMMARISED[name])[inside]) for name in names}
    out["joint_limit_violation"] = (
        0.0
        if robot is None or traj.q.size == 0
        else float(
            max(0.0, np.max(robot.q_min - traj.q), np.max(traj.q - robot.q_max))
        )  # Robot.limit_violation, all rows
    )
    out["steps"] = len(traj)
    out["inside_steps"] = int(np.count_nonzero(inside))
    out["completed"] = bool(completed)
    out["duration_s"] = float(traj.t[-1]) if len(traj) else 0.0
    out["status_counts"] = dict(Counter(str(s) for s in traj.status))
    if obstacles:
        c = traj.clearance_mm
        i = int(np.argmin(c)) if len(c) else -1
        out["clearance_mm"] = {
            "min": float(c[i]) if len(c) else float("nan"),
            "median": float(np.median(c)) if len(c) else float("nan"),
        }
        out["collision_steps"] = int(np.count_nonzero(c < 0.0))
        out["closest_obstacle"] = str(traj.closest_obstacle[i]) if len(c) else ""
    return out
