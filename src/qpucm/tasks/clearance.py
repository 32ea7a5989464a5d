"""Clearance: the tool's body (and a robot's) keeps away from the obstacles, as a velocity damper."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Protocol

import numpy as np
import pinocchio as pin

from .._array import Array
from .._jit import kernel
from .._validate import positive
from ..errors import InvalidArgumentError
from ..geometry.tool_body import ToolBody
from ..kinematics import NO_ROBOT, Kinematics, chained_into
from ..obstacles import Obstacle, ToolClearance
from ..obstacles.tool_clearance import twist_rows
from .task import Bounds, Space, Task, TaskRecord

if TYPE_CHECKING:
    from .clearance_repulsion import ClearanceRepulsionTask

#: [m] the damper keeps beyond ``d_safety``: its bound is first order, this absorbs a step's
#: second-order approach (a tool turning as it slides along an obstacle).
MARGIN = 1e-6


class BodyPairs(Protocol):
    """A robot's own body against the obstacles (see :class:`qpucm.robots.RobotClearance`)."""

    def pairs(self, q: Array, reach: float, rows: bool = True) -> list[tuple[float, Array, int, str]]:
        """``(distance [m], row over the joint velocities (nv,), obstacle index, link name)`` per
        link and obstacle closer than ``reach`` [m] at the configuration ``q`` (``rows=False``: the
        distances alone, the rows empty)."""
        ...


class ClearanceTask(Task):
    """For each tool capsule and obstacle closer than ``d_influence``, one inequality row:
    ``d_dot >= -speed (d - d_safety) / (d_influence - d_safety)``.

    ``d_dot = n^T (v + omega x p)`` is the rate of coal's distance ``d`` for the twist
    ``v_e = [v, omega]`` (R_e): ``p`` the tool's closest point, ``n`` the unit normal there (exact
    where the witness points are unique, as for any ``d > 0`` between convex shapes but the
    degenerate parallel contacts). The bound lets ``d`` fall toward ``d_safety`` at most
    exponentially: from ``d_influence`` at ``speed``, never past ``d_safety`` (a step covers at
    most ``speed * dt / (d_influence - d_safety)`` of the gap left, < 1). With a robot's
    ``body``, its links' rows (over the joint velocities) join the tool's (then chained with
    ``J_e``). The record has no equality rows; its ``error`` is the distances [m].

    Args:
        body: the tool's capsules.
        obstacles: the obstacles, placed in R_r.
        incision: R_r in the world.
        d_influence: pairs farther than this get no row [m].
        d_safety: the distance the bound keeps [m], ``< d_influence``.
        speed: ``xi`` [m/s], the fastest approach allowed (at ``d_influence``).
        robot: a robot body's pairs, or None.
    """

    name = "clearance"
    has_equality_rows = False
    has_inequality_rows = True

    def __init__(
        self,
        body: ToolBody,
        obstacles: Sequence[Obstacle],
        incision: pin.SE3,
        d_influence: float = 5e-3,
        d_safety: float = 0.5e-3,
        speed: float = 50e-3,
        robot: BodyPairs | None = None,
    ) -> None:
        self.clearance = ToolClearance(body, obstacles, incision)
        self.d_influence = positive("d_influence", d_influence)
        self.d_safety = positive("d_safety", d_safety)
        if self.d_safety >= self.d_influence:
            raise InvalidArgumentError("d_safety", f"a distance < d_influence = {self.d_influence:g} m", d_safety)
        self.speed = positive("speed", speed)
        self.robot = robot
        self._gain = self.speed / (self.d_influence - self.d_safety)

    @property
    def obstacles(self) -> tuple[Obstacle, ...]:
        return self.clearance.obstacles

    def lower_bound(self, d: Array) -> Array:
        """The damper's least rate [m/s] for distances ``d`` [m]."""
        lower = np.empty(len(d))
        _damper_bounds(np.asarray(d, dtype=float), self._gain, self.d_safety, lower, np.empty(len(d)))
        return lower

    def distances(self, k: Kinematics) -> tuple[Array, Array, Callable[[int], str]]:
        """Distances (m,) [m] closer than ``d_influence``, their rates per unit command (m, n) (over the
        twist without a robot, else over the joint velocities) and what pair ``i`` is, as text."""
        near = self.clearance.near(k.oMe, self.d_influence)
        d, rows = near.distance, np.empty((len(near.distance), k.n))
        _rows_into(near.points, near.normals, NO_ROBOT if k.J_e is None else k.J_e, rows)
        extra: list[tuple[float, Array, int, str]] = []
        if k.J_e is not None:
            if self.robot is not None and k.q is not None:
                extra = self.robot.pairs(k.q, self.d_influence)
                if extra:
                    d = np.concatenate((d, [e[0] for e in extra]))
                    rows = np.vstack((rows, np.array([e[1] for e in extra])))
        obstacles, tool = self.obstacles, len(near.distance)

        def describe(i: int) -> str:
            if i < tool:
                return f"tool capsule {near.segment[i]} to {obstacles[near.obstacle[i]].name!r}"
            e = extra[i - tool]
            return f"link {e[3]!r} to {obstacles[e[2]].name!r}"

        return d, rows, describe

    def evaluate(self, k: Kinematics) -> TaskRecord:
        d, G, describe = self.distances(k)
        space: Space = "twist" if k.J_e is None else "joint"
        if not len(d):  # no pair within reach: no rows (the backends then skip the level)
            return TaskRecord(self.name, d, G, _NOTHING, space=space)
        note = ""
        lower, upper = np.empty(len(d)), np.empty(len(d))
        i = _damper_bounds(d, self._gain, self.d_safety, lower, upper)
        if i >= 0 and d[i] < self.d_safety + 0.1 * (self.d_influence - self.d_safety):
            note = f"close to an obstacle ({1e3 * d[i]:.3f} mm, {describe(i)}; safety {1e3 * self.d_safety:g} mm)"
        return TaskRecord(self.name, d, G[:0], _NOTHING, 0.0, 1.0, Bounds(G, lower, upper), "ok", space, note)

    def equality_form(self) -> ClearanceRepulsionTask:
        """The weighted repulsion the projection backend solves instead (no hard guarantee)."""
        from .clearance_repulsion import ClearanceRepulsionTask

        return ClearanceRepulsionTask(self)


_NOTHING = np.zeros(0)


@kernel
def _rows_into(points: Array, normals: Array, J_e: Array, rows: Array) -> None:
    """The distances' rates (:func:`~qpucm.obstacles.tool_clearance.twist_rows`) to ``rows``: per unit twist
    (m, 6) without a robot (``J_e`` :data:`~qpucm.kinematics.NO_ROBOT`), else chained with ``J_e`` (m, nv)."""
    if J_e.shape[0] == 6:
        chained_into(twist_rows(points, normals), J_e, rows)
    else:
        rows[:] = twist_rows(points, normals)


@kernel
def _damper_bounds(d: Array, gain: float, d_safety: float, lower: Array, upper: Array) -> int:
    """The damper's bounds for the distances ``d`` [m]: ``lower = -gain (d - d_safety - MARGIN)`` [m/s] and
    ``upper`` infinite; returns the index of the least distance (-1 if none)."""
    best = -1
    for i in range(d.shape[0]):
        lower[i] = -gain * (d[i] - d_safety - MARGIN)
        upper[i] = np.inf
        if best < 0 or d[i] < d[best]:
            best = i
    return best
