"""The UCM wall: the tool stays inside the hole, ``||d_rcm|| <= d_cri`` (paper sec. 5.2)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .._array import Array
from .._validate import non_negative, positive
from ..geometry.tool import Tool
from ..kinematics import Kinematics
from .incision_point import as_incision_frame
from .incision_state import IncisionState
from .task import Bounds, Space, Task, TaskRecord


class UCMWallTask(Task):
    """One inequality row: ``d/dt ||d_rcm|| <= bound_gain (d_cri - margin - ||d_rcm||)``.

    ``d/dt ||d_rcm|| = n^T A v_e`` with ``n = d_rcm / ||d_rcm||`` and ``A = -(I, -[V_er]x)``
    (the tangential part of the projected point's motion is normal to ``n``). In UCM mode the
    controller makes it a hard constraint of the ``hqp`` backend, and its look-ahead (a safe-region
    command that would cross ``d_cri`` within one period is solved alignment-first) reads it on
    both backends. The record has no equality rows.

    Args:
        tool: the tool, in R_e.
        incision_point: the incision ``O_r`` in the world: a point (3,) [m] or a pose.
        d_cri: the hole's radius [m], > 0.
        bound_gain: rate [1/s] at which the bound lets ``||d_rcm||`` approach ``d_cri``; ``1/dt``
            allows reaching the wall in one control period.
        margin: [m] kept from the wall, for the second-order error of a step (the bound is first
            order): a tool sliding along the wall stays within ``d_cri``.
    """

    name = "ucm_wall"
    has_equality_rows = False
    has_inequality_rows = True

    def __init__(
        self,
        tool: Tool,
        incision_point: ArrayLike | pin.SE3,
        d_cri: float = 1.5e-3,
        bound_gain: float = 100.0,
        margin: float = 1e-6,
    ) -> None:
        self.tool = tool
        self.incision = as_incision_frame("incision_point", incision_point)
        self.d_cri = positive("d_cri", d_cri)
        self.bound_gain = non_negative("bound_gain", bound_gain)
        self.margin = non_negative("margin", margin)
        #: the incision's rows at the current state (the controller shares the alignment's)
        self.state = IncisionState(tool, self.incision.translation)
        self._lower = np.array([-np.inf])
        self._no_rows = np.zeros((0, 6))
        self._nothing = np.zeros(0)

    def distance(self, oMe: pin.SE3) -> float:
        """``||d_rcm||`` [m] at ``oMe``."""
        return self.state.wall(Kinematics(oMe))[0]

    def distance_jacobian(self, oMe: pin.SE3) -> Array:
        """``d ||d_rcm|| / dt = distance_jacobian @ v_e`` (6,)."""
        return self.state.wall(Kinematics(oMe))[1]

    def rate(self, k: Kinematics, x: Array) -> float:
        """``d/dt ||d_rcm||`` [m/s] at ``k`` under the command ``x`` (the twist in R_e, or the joint
        velocities on a robot): the record's row times ``x``, without building the record."""
        return self.state.wall_rate(k, x)

    def evaluate(self, k: Kinematics) -> TaskRecord:
        d_norm, G, status = self.state.wall_row(k)
        upper = np.array([self.bound_gain * (self.d_cri - self.margin - d_norm)])
        bounds = Bounds(G, self._lower, upper)
        space: Space = "twist" if k.J_e is None else "joint"
        n = 6 if k.J_e is None else k.J_e.shape[1]
        if self._no_rows.shape[1] != n:  # (a robot's first state: its nv)
            self._no_rows = np.zeros((0, n))
        rows = self._no_rows
        return TaskRecord(self.name, np.array([d_norm]), rows, self._nothing, 0.0, 1.0, bounds, status, space)
