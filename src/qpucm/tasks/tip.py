"""The tool tip's position and velocity Jacobian, shared by the approach and path tasks."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .._array import Array
from .._jit import kernel
from ..geometry.tool import Tool
from ..hierarchy.linalg import matmul, matvec
from ..kinematics import NO_ROBOT, chained_into


class TipKinematics:
    """The tip ``O_t`` of ``tool`` seen from the incision frame ``oMr`` (:func:`tip_rows`, with the
    constant parts: the tip in R_e, ``oRr^T`` and ``O_r``)."""

    def __init__(self, tool: Tool, oMr: pin.SE3) -> None:
        self.tip = np.array(tool.tip, dtype=float)
        self.rRo = oMr.rotation.T.copy()
        self.r_p = np.array(oMr.translation, dtype=float)

    def rows(self, oMe: pin.SE3, J_e: Array | None = None) -> tuple[Array, Array]:
        """``(O_t in R_r (3,) [m], its rate per unit twist (3 x 6))`` at ``oMe``; with the robot's
        ``J_e``, the rate per unit joint velocity (3 x nv)."""
        e, J = np.empty(3), np.empty((3, 6 if J_e is None else J_e.shape[1]))
        tip_rows(oMe.homogeneous, self.rRo, self.r_p, self.tip, NO_ROBOT if J_e is None else J_e, e, J)
        return e, J

    def position(self, oMe: pin.SE3) -> Array:
        """Tool tip ``O_t`` in R_r [m]."""
        return self.rows(oMe)[0]

    def jacobian(self, oMe: pin.SE3) -> Array:
        """``rRe (I, -[V_et]x)`` (3x6): the tip velocity in R_r per unit twist ``v_e`` (eq 5)."""
        return self.rows(oMe)[1]


@kernel
def tip_rows(M: Array, rRo: Array, r_p: Array, tip: Array, J_e: Array, e: Array, J: Array) -> None:
    """Writes to ``e`` the tip ``O_t = rRo (R V_et + p - r_p)`` in R_r for the pose ``M`` (4 x 4, homogeneous)
    of R_e, and to ``J`` its velocity per unit twist ``rRe (I, -[V_et]x)`` (eq 5; 3 x 6, or on a robot chained
    with its ``J_e``, 3 x nv, :func:`~qpucm.kinematics.chained`; ``J_e`` :data:`~qpucm.kinematics.NO_ROBOT`
    without one). (Into the caller's arrays: a kernel's returned array costs more than one made outside.)"""
    R = M[:3, :3]
    e[:] = matvec(rRo, matvec(R, tip) + M[:3, 3] - r_p)  # loops: a BLAS call costs more at 3 x 3
    rRe = matmul(rRo, R)
    L = np.empty((3, 6)) if J_e.shape[0] == 6 else J
    for i in range(3):  # row i: (a, -a^T [V_et]x) = (a, V_et x a), a row i of rRe
        a0, a1, a2 = rRe[i, 0], rRe[i, 1], rRe[i, 2]
        L[i, 0], L[i, 1], L[i, 2] = a0, a1, a2
        L[i, 3], L[i, 4], L[i, 5] = tip[1] * a2 - tip[2] * a1, tip[2] * a0 - tip[0] * a2, tip[0] * a1 - tip[1] * a0
    if J_e.shape[0] == 6:
        chained_into(L, J_e, J)
