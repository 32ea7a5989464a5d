"""What the incision tasks read at one state, evaluated once per state in one compiled call.

The alignment (:class:`~qpucm.RCMTask`), the UCM level (:class:`~qpucm.UCMTask`) and the UCM wall
(:class:`~qpucm.UCMWallTask`) all start from the incision geometry (the incision in R_e, its
projection on the tool, ``d_rcm``, ...). :class:`IncisionState` computes it with the alignment's two
rows and the wall row for the last state asked for, into one buffer, so that the tasks sharing it
(the controller shares the alignment's) cost one evaluation per control step. On a robot the same
call chains those rows with ``J_e`` (:func:`~qpucm.kinematics.chained`): the tasks' records are then
rows over the joint velocities.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .._array import Array
from .._jit import Vector3, kernel
from ..geometry.curved_tool import arc_projection
from ..geometry.incision import (
    COINCIDENT,
    MIN_DENOMINATOR,
    geometry_status,
    incision_numbers,
)
from ..geometry.straight_tool import line_projection
from ..geometry.tool import Tool
from ..kinematics import NO_ROBOT, Kinematics, chained_into
from .incision_rows import distance_row, reduced_record

# the buffer's slots: incision_numbers' 14 first, then the rest
U_ER, D, U_ET = 0, 3, 6  # u_er, d_rcm, u_et' (3 each)
R_NORM, D_NORM, P_NORM, DENOMINATOR, ANGLE = 9, 10, 11, 12, 13  # ||V_er||, ||d_rcm||, ||V_et'||, 1 - d.kappa, angle
S = 14  # the projection's arc length on the tool [m]
ROWS, ALIGNMENT, ALIGNMENT_E = 15, 16, 28  # row count (0 or 2), B^T L_ercm (2 x 6), B^T e_rcm (2)
WALL = 30  # d ||d_rcm|| / dt per unit twist (6)
SIZE = 36


class _Rows(NamedTuple):
    """Views of the rows the tasks copy: over the twist (of the buffer) or over the joints (chained)."""

    alignment: Array  # the alignment's two rows (2, n)
    wall: Array  # the wall row (1, n)


class IncisionState:
    """The incision's distances and rows at the last state asked for (units: [m], in R_e; the full
    :class:`~qpucm.geometry.incision.IncisionGeometry` of a pose: ``RCMTask.geometry``).

    Args:
        tool: the tool, in R_e.
        incision_world: the incision point ``O_r`` in the world (3,) [m].
    """

    def __init__(self, tool: Tool, incision_world: Array) -> None:
        self.tool = tool
        self.incision_world = np.array(incision_world, dtype=float)
        self._k: Kinematics | None = None
        self._out = out = np.zeros(SIZE)
        self._status = "ok"
        self._e = out[ALIGNMENT_E : ALIGNMENT_E + 2]  # (the same over the twist and the joints)
        self._twist = _Rows(out[ALIGNMENT : ALIGNMENT + 12].reshape(2, 6), out[WALL : WALL + 6].reshape(1, 6))
        self._joint = NO_ROBOT  # the alignment's rows and the wall row chained with J_e (3, nv) on a robot
        self._joint_rows = _Rows(NO_ROBOT, NO_ROBOT)

    def _update(self, k: Kinematics) -> Array:
        if k is not self._k:
            out, radius = self._out, self.tool.compiled_arc
            J_e = NO_ROBOT if k.J_e is None else k.J_e
            if J_e.shape[1] != self._joint.shape[1]:  # the first state on a robot (its nv)
                self._joint = np.zeros((3, J_e.shape[1]))
                self._joint_rows = _Rows(self._joint[:2], self._joint[2:3])
            if radius is None:
                r = k.oMe.actInv(self.incision_world)
                proj = self.tool.project(r)
                _incision_rest(r, proj.s, proj.point, proj.tangent, proj.curvature, out)
                _joint_rows(out, J_e, self._joint)
            else:  # the tool's projection is a line or an arc: all in one compiled call
                _incision_state(k.oMe.homogeneous, self.incision_world, radius, J_e, out, self._joint)
            self._status = geometry_status(out[R_NORM], out[S], out[DENOMINATOR])
            self._k = k
        return self._out

    def distances(self, k: Kinematics) -> tuple[float, float]:
        """``(||d_rcm|| [m], RCM angle [rad])`` at ``k``."""
        out = self._update(k)
        return float(out[D_NORM]), float(out[ANGLE])

    def alignment(self, k: Kinematics) -> tuple[Array, Array, float, str]:
        """``(B^T L_ercm (m, 6), B^T e_rcm (m,), ||d_rcm|| [m], status)`` at ``k``: the alignment's well-posed
        rows (``m = 2``, or 0 when the incision is at ``O_e``; see :func:`~.incision_rows.reduced_record`);
        on a robot (``k.J_e`` given) the rows chained with ``J_e`` (m, nv)."""
        out = self._update(k)
        if out[ROWS] == 0.0:
            return np.zeros((0, k.n)), np.zeros(0), float(out[D_NORM]), self._status
        J = (self._twist if k.J_e is None else self._joint_rows).alignment
        return J.copy(), self._e.copy(), float(out[D_NORM]), self._status

    def wall(self, k: Kinematics) -> tuple[float, Array, str]:
        """``(||d_rcm|| [m], its rate per unit twist (6,) or, on a robot, per unit joint velocity (nv,),
        status)`` at ``k``."""
        d_norm, row, status = self.wall_row(k)
        return d_norm, row[0], status

    def wall_row(self, k: Kinematics) -> tuple[float, Array, str]:
        """:meth:`wall` with the rate as a one-row matrix (1, 6) or (1, nv): the wall task's inequality row."""
        out = self._update(k)
        row = (self._twist if k.J_e is None else self._joint_rows).wall.copy()
        return float(out[D_NORM]), row, self._status

    def wall_rate(self, k: Kinematics, x: Array) -> float:
        """``d/dt ||d_rcm||`` [m/s] under the command ``x`` at ``k``: the twist (6,), or the joint
        velocities (nv,) on a robot (the row of :meth:`wall_row`, not copied)."""
        self._update(k)
        row = (self._twist if k.J_e is None else self._joint_rows).wall
        return float(row.dot(x)[0])  # (.dot: half of @)


@kernel
def _incision_state(M_e: Array, incision: Array, radius: float, J_e: Array, out: Array, joint: Array) -> None:
    """The buffer ``out`` at the pose ``M_e`` (4 x 4, homogeneous) of R_e for a tool whose projection is
    the line (``radius`` 0) or the arc of ``radius`` (:func:`line_projection`, :func:`arc_projection`),
    and :func:`_joint_rows` in ``joint``."""
    d0, d1, d2 = incision[0] - M_e[0, 3], incision[1] - M_e[1, 3], incision[2] - M_e[2, 3]
    r = np.empty(3)
    for i in range(3):  # R^T d by a loop: a BLAS call costs more at 3 x 3
        r[i] = M_e[0, i] * d0 + M_e[1, i] * d1 + M_e[2, i] * d2
    if radius > 0.0:
        s, point, tangent, curvature = arc_projection(r, radius)
    else:
        s, point, tangent, curvature = line_projection(r)
    _incision_rest(r, s, point, tangent, curvature, out)
    _joint_rows(out, J_e, joint)


@kernel
def _joint_rows(out: Array, J_e: Array, joint: Array) -> None:
    """The alignment's two rows and the wall row of the buffer chained with ``J_e``, in ``joint``
    (3, nv); nothing without a robot (``J_e`` :data:`~qpucm.kinematics.NO_ROBOT`)."""
    if J_e.shape[0] != 6:
        return
    rows = np.empty((3, 6))
    rows[0:2] = out[ALIGNMENT : ALIGNMENT + 12].reshape((2, 6))
    rows[2] = out[WALL : WALL + 6]
    chained_into(rows, J_e, joint)


@kernel
def _incision_rest(r: Array, s: float, point: Vector3, tangent: Vector3, curvature: Vector3, out: Array) -> None:
    """The buffer from the incision ``r`` in R_e and its projection on the tool."""
    incision_numbers(r, point, tangent, curvature, out)
    out[S] = s
    r_norm = out[R_NORM]
    out[ROWS] = 0.0
    if r_norm >= COINCIDENT:
        den = max(out[DENOMINATOR], MIN_DENOMINATOR)
        u_er = (out[U_ER], out[U_ER + 1], out[U_ER + 2])
        u_et = (out[U_ET], out[U_ET + 1], out[U_ET + 2])
        rows, e = out[ALIGNMENT : ALIGNMENT + 12].reshape((2, 6)), out[ALIGNMENT_E : ALIGNMENT_E + 2]
        reduced_record(u_er, u_et, r, tangent, curvature, r_norm, out[P_NORM], den, rows, e)
        out[ROWS] = 2.0
    distance_row((out[D], out[D + 1], out[D + 2]), out[D_NORM], r, out[WALL : WALL + 6])
