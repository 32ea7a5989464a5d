"""Approach task: bring the tool tip to the incision point (outside phase, paper eq 45)."""

from __future__ import annotations

import pinocchio as pin
from numpy.typing import ArrayLike

from .._array import Array
from .._validate import positive
from ..geometry.tool import Tool
from ..kinematics import Kinematics
from .incision_point import as_incision_frame
from .task import Space, Task, TaskRecord
from .tip import TipKinematics


class ApproachTask(Task):
    """Drive ``e_app = O_t - O_r`` (in R_r [m]) to zero at rate ``gamma``.

    ``d e_app/dt = rRe (I, -[V_et]x) v_e`` (eq 45 with erratum 5: the tip lever
    ``V_et``, as in eq 5), target ``-gamma e_app``. The rows are expressed in R_r;
    the least-squares solutions are those of the paper's R_e rows.

    Args:
        tool: the tool, in R_e.
        incision_point: the incision ``O_r`` in the world: a point (3,) [m] or a pose.
        gamma: gain ``gamma`` [1/s], > 0.
    """

    name = "approach"

    def __init__(self, tool: Tool, incision_point: ArrayLike | pin.SE3, gamma: float = 1.0) -> None:
        self.tool = tool
        self.incision = as_incision_frame("incision_point", incision_point)
        self.gamma = positive("gamma", gamma)
        self._tip = TipKinematics(tool, self.incision)

    def error(self, oMe: pin.SE3) -> Array:
        """``e_app = O_t - O_r`` in R_r [m]."""
        return self._tip.position(oMe)

    def jacobian(self, oMe: pin.SE3) -> Array:
        """``rRe (I, -[V_et]x)`` (3x6): ``d e_app / dt`` per unit twist ``v_e``."""
        return self._tip.jacobian(oMe)

    def evaluate(self, k: Kinematics) -> TaskRecord:
        e, J = self._tip.rows(k.oMe, k.J_e)
        space: Space = "twist" if k.J_e is None else "joint"
        return TaskRecord(self.name, e, J, -self.gamma * e, 0.0, 1.0, None, "ok", space)  # (positional: faster)
