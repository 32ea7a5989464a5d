"""What bounds every command: the twist box and the robot's joint limits (the hard constraints
of the ``hqp`` backend, above every task), and the final check and scaling of a command."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from ._array import Array
from ._jit import kernel
from .command import StepEvents
from .hierarchy.hqp import HardConstraints
from .hierarchy.linalg import matvec
from .kinematics import Kinematics
from .tasks import Bounds

if TYPE_CHECKING:
    from .robots import Robot
    from .scenario import Scenario

#: Fraction of the distance to a position limit a joint may cover in one period: below 1 the
#: joint slows down before the limit, so the others take over its motion gradually.
LIMIT_GAIN = 0.2
#: A velocity beyond its bounds by at most this fraction is not scaled: the ``hqp`` backend meets
#: its rows to the solvers' tolerance, and its twist box touches the norm bound when all three
#: components bind.
SPEED_TOL = 1e-9


class Limits:
    """The limits of a run: the scenario's speed bounds and, on a robot, its joint limits.

    Hard constraints (:meth:`hard`), over the command ``x`` (the twist, or the joint velocities):
    the twist box ``|v_i| <= max_linear_speed / sqrt(3)``, ``|omega_i| <= max_angular_speed / sqrt(3)``
    (so that the norms stay within the scenario's bounds: on ``J_e x`` on a robot); the joint
    position limits as velocity bounds over one period (``LIMIT_GAIN (q_max - q) / dt``) and the
    velocity limits; then the rows of the stack's hard tasks (the UCM wall), first.
    """

    def __init__(self, scenario: Scenario, robot: Robot | None) -> None:
        sc = scenario
        self.robot = robot
        self.max_linear, self.max_angular = sc.max_linear_speed, sc.max_angular_speed
        self._gain = LIMIT_GAIN / sc.dt
        self._box = np.r_[np.full(3, sc.max_linear_speed), np.full(3, sc.max_angular_speed)] / np.sqrt(3.0)
        self._neg_box = -self._box
        self._no_rows = np.zeros((0, 6))
        self._none = np.zeros(0)
        self._no_joint_rows = self._no_rows if robot is None else np.zeros((0, robot.model.nv))
        self._box_only = HardConstraints.checked_by_caller(  # (frozen: one for every step without hard rows)
            self._neg_box, self._box, self._no_rows, self._none, self._none
        )

    def hard(self, k: Kinematics, rows: Sequence[Bounds], events: StepEvents) -> HardConstraints:
        """The hard constraints at ``k``, the ``rows`` of hard tasks (over the command) first."""
        r = self.robot
        if r is None or k.q is None or k.J_e is None:
            if not rows:
                return self._box_only
            G, lower, upper = _stacked(rows, self._no_rows, self._none, self._none)
            return HardConstraints.checked_by_caller(self._neg_box, self._box, G, upper, lower)
        # (the kernels write into arrays made here: a kernel's returned array costs more than one made outside)
        n = k.J_e.shape[1]
        q_lower, q_upper = np.empty(n), np.empty(n)
        if not rows:  # the twist box alone: its rows are J_e's, its bounds the box (no copies)
            beyond = _joint_bounds(k.q, r.q_min, r.q_max, r.v_max, self._gain, q_lower, q_upper)
            G, lower, upper = k.J_e, self._neg_box, self._box
        else:
            G_rows, lo_rows, up_rows = (
                rows[0] if len(rows) == 1 else _stacked(rows, self._no_joint_rows, self._none, self._none)
            )
            m = G_rows.shape[0] + 6
            G, lower, upper = np.empty((m, n)), np.empty(m), np.empty(m)
            beyond = _robot_bounds(
                k.q, r.q_min, r.q_max, r.v_max, self._gain, G_rows, lo_rows, up_rows, k.J_e, self._neg_box, self._box,
                q_lower, q_upper, G, lower, upper,
            )  # fmt: skip
        if beyond > 1e-12:
            events.add("degraded", f"a joint is beyond its limit (by {beyond:.3g})")
        return HardConstraints.checked_by_caller(q_lower, q_upper, G, upper, lower)

    def bounded(self, v: Array, J_e: Array | None, events: StepEvents) -> tuple[Array, Array]:
        """``(velocity, twist)``: finite, within the speed bounds and the joint velocity limits."""
        if J_e is None or self.robot is None:
            twist = v
            scale = speed_scale(v, self.max_linear, self.max_angular)
        else:
            twist = np.empty(6)
            scale = _twist_and_scale(v, J_e, self.max_linear, self.max_angular, self.robot.v_max, twist)
        if math.isnan(scale):  # a non-finite velocity
            v = np.zeros_like(v)
            events.add("failed", "non-finite velocity replaced by zero")
            twist, scale = np.zeros(6), 1.0
        if scale < 1.0 - SPEED_TOL:
            v, twist = v * scale, twist * scale
            events.add("saturated", f"velocity scaled to the speed bounds (by {scale:.3g})")
        return v, twist


def _stacked(rows: Sequence[Bounds], G: Array, lower: Array, upper: Array) -> tuple[Array, Array, Array]:
    """``rows`` then ``lower <= G x <= upper``, as one ``(G, lower, upper)`` (filled in place: this
    runs at every step)."""
    if not rows:
        return G, lower, upper
    k = sum(b.G.shape[0] for b in rows)
    n, m = G.shape[1], G.shape[0]
    G_all, lo, up = np.empty((k + m, n)), np.empty(k + m), np.empty(k + m)
    r = 0
    for b in rows:
        e = r + b.G.shape[0]
        G_all[r:e], lo[r:e], up[r:e] = b.G, b.lower, b.upper
        r = e
    G_all[k:], lo[k:], up[k:] = G, lower, upper
    return G_all, lo, up


@kernel
def speed_scale(twist: Array, max_linear: float, max_angular: float) -> float:
    """The largest ``scale <= 1`` that keeps the linear and angular norms of ``twist`` (6,) [m/s, rad/s]
    within ``max_linear`` and ``max_angular``; NaN if ``twist`` is not finite."""
    for i in range(6):
        if not np.isfinite(twist[i]):
            return np.nan
    scale = 1.0
    lin = np.sqrt(twist[0] ** 2 + twist[1] ** 2 + twist[2] ** 2)
    ang = np.sqrt(twist[3] ** 2 + twist[4] ** 2 + twist[5] ** 2)
    if lin > 0.0:
        scale = min(scale, max_linear / lin)
    if ang > 0.0:
        scale = min(scale, max_angular / ang)
    return scale


@kernel
def _twist_and_scale(v: Array, J_e: Array, max_linear: float, max_angular: float, v_max: Array, twist: Array) -> float:
    """Writes the twist ``J_e v`` (6,) to ``twist`` and returns the largest ``scale <= 1`` that keeps its
    linear and angular norms within their bounds and every joint velocity within ``v_max``; NaN if ``v`` is
    not finite."""
    for i in range(v.shape[0]):
        if not np.isfinite(v[i]):
            return np.nan
    twist[:] = matvec(J_e, v)
    scale = speed_scale(twist, max_linear, max_angular)
    for i in range(v.shape[0]):
        if abs(v[i]) * scale > v_max[i]:
            scale = v_max[i] / abs(v[i])
    return scale


@kernel
def _robot_bounds(
    q: Array,
    q_min: Array,
    q_max: Array,
    v_max: Array,
    gain: float,
    G_rows: Array,
    lo_rows: Array,
    up_rows: Array,
    J_e: Array,
    neg_box: Array,
    box: Array,
    lower: Array,
    upper: Array,
    G: Array,
    g_lower: Array,
    g_upper: Array,
) -> float:
    """On a robot, in one call: :func:`_joint_bounds` (into ``lower``, ``upper``; returns ``beyond``) and the
    rows ``lo_rows <= G_rows qdot <= up_rows`` (the hard tasks') stacked above the twist box
    ``neg_box <= J_e qdot <= box`` (into ``G``, ``g_lower``, ``g_upper``: k + 6 rows)."""
    beyond = _joint_bounds(q, q_min, q_max, v_max, gain, lower, upper)
    k = G_rows.shape[0]
    G[:k], g_lower[:k], g_upper[:k] = G_rows, lo_rows, up_rows
    G[k:], g_lower[k:], g_upper[k:] = J_e, neg_box, box
    return beyond


@kernel
def _joint_bounds(q: Array, q_min: Array, q_max: Array, v_max: Array, gain: float, lower: Array, upper: Array) -> float:
    """The joint velocity bounds (into ``lower``, ``upper``) and how far [rad or m] the farthest joint is beyond
    its position limits (<= 0 within them): ``max(-v_max, gain (q_min - q)) <= qdot <= min(v_max, gain (q_max - q))``;
    a joint beyond a limit by more than one period at full speed goes back at full speed."""
    beyond = -np.inf
    for i in range(q.shape[0]):
        beyond = max(beyond, q_min[i] - q[i], q[i] - q_max[i])
        lower[i] = max(-v_max[i], gain * (q_min[i] - q[i]))
        upper[i] = min(v_max[i], gain * (q_max[i] - q[i]))
        if lower[i] > upper[i]:
            lower[i] = upper[i] = -v_max[i] if q[i] > q_max[i] else v_max[i]
    return beyond
