"""Clearance: the tool's body (and a robot's) keeps away from the obstacles, as a velocity damper."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Protocol

import numpy as np
import pinocchio as pin

from .._array import Array
from .._validate import positive
from ..errors import InvalidArgumentError
from ..geometry.tool_body import ToolBody
from ..kinematics import Kinematics, chained
from ..obstacles import Obstacle, ToolClearance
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
        return -self._gain * (d - self.d_safety - MARGIN)

    def distances(self, k: Kinematics) -> tuple[Array, Array, Callable[[int], str]]:
        """Distances (m,) [m] closer than ``d_influence``, their rates per unit command (m, n) (over the
        twist without a robot, else over the joint velocities) and what pair ``i`` is, as text."""
        near = self.clearance.near(k.oMe, self.d_influence)
        d, rows = near.distance, near.rows()
        extra: list[tuple[float, Array, int, str]] = []
        if k.J_e is not None:
            rows = chained(rows, k.J_e)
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
        note = ""
        if len(d):
            i = int(np.argmin(d))
            if d[i] < self.d_safety + 0.1 * (self.d_influence - self.d_safety):
                note = f"close to an obstacle ({1e3 * d[i]:.3f} mm, {describe(i)}; safety {1e3 * self.d_safety:g} mm)"
        bounds = Bounds(G, self.lower_bound(d), np.full(len(d), np.inf))
        return TaskRecord(self.name, d, np.zeros((0, G.shape[1])), np.zeros(0), bounds=bounds, space=space, note=note)

    def equality_form(self) -> ClearanceRepulsionTask:
        """The weighted repulsion the projection backend solves instead (no hard guarantee)."""
        from .clearance_repulsion import ClearanceRepulsionTask

        return ClearanceRepulsionTask(self)
