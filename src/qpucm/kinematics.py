"""What every task reads at a control step: the end-effector pose and, on a robot, its joints."""

from __future__ import annotations

from typing import NamedTuple

import pinocchio as pin

from ._array import Array


class Kinematics(NamedTuple):
    """The state of one control step.

    Attributes:
        oMe: the pose of R_e (the tool mount) in the world.
        q: the joint configuration (nq,) [m or rad], None without a robot.
        J_e: the robot's LOCAL frame Jacobian of R_e (6, nv): ``J_e @ q_dot`` is the twist
            ``[v, w]`` of R_e in R_e [m/s, rad/s]; None without a robot.
    """

    oMe: pin.SE3
    q: Array | None = None
    J_e: Array | None = None

    @property
    def n(self) -> int:
        """The number of command variables: 6 (a twist) without a robot, else nv."""
        return 6 if self.J_e is None else int(self.J_e.shape[1])
