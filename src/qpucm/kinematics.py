"""What every task reads at a control step: the end-effector pose and, on a robot, its joints."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pinocchio as pin

from ._array import Array
from ._jit import kernel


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


#: ``J_e`` for the compiled kernels when there is no robot (they then keep rows over the twist).
NO_ROBOT: Array = np.zeros((0, 0))


@kernel
def chained(J: Array, J_e: Array) -> Array:
    """``J @ J_e``: rows over the twist in R_e as rows over the joint velocities (``J_e``: the LOCAL
    frame Jacobian of R_e, 6 x nv). By loops: a BLAS call costs more at these sizes."""
    out = np.empty((J.shape[0], J_e.shape[1]))
    chained_into(J, J_e, out)
    return out


@kernel
def chained_into(J: Array, J_e: Array, out: Array) -> None:
    """:func:`chained` written to ``out`` (m x nv)."""
    out[:] = 0.0
    for i in range(J.shape[0]):
        for k in range(6):
            a = J[i, k]
            if a != 0.0:
                for j in range(J_e.shape[1]):
                    out[i, j] += a * J_e[k, j]
