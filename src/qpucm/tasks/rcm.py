"""RCM alignment task: the tool centre line passes through the incision point."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .._array import Array
from .._validate import positive
from ..geometry import vec3
from ..geometry.incision import COINCIDENT, IncisionGeometry, incision_geometry
from ..geometry.tool import Tool
from ..kinematics import Kinematics
from .incision_point import as_incision_frame
from .incision_rows import alignment_rows
from .incision_state import IncisionState
from .task import Space, Task, TaskRecord

_AXES = np.eye(3)


def alignment_jacobian(g: IncisionGeometry) -> Array:
    """``L_ercm`` of eq 13 (3x6), with errata 1 and 2.

    ``e_rcm = u_et' x u_er`` (eq 11); its rate is
    ``[u_et']x L_uer - [u_er]x L_uet'`` with
    ``L_uer = (I - u_er u_er^T) A / ||V_er||`` (eq 9, ``A = -(I, -[V_er]x)``),
    ``L_et' = k_t k_t^T A / (1 - d_rcm . kappa)`` (eqs 17/39 with the same ``A``) and
    ``L_uet' = (I - u_et' u_et'^T) L_et' / ||V_et'||`` (eq 14). When ``p_t'`` is at
    ``O_e`` the last one takes its limit ``kappa/2 k_t^T A / (1 - d . kappa)``.
    """
    if g.r_norm < COINCIDENT:
        return np.zeros((3, 6))
    return alignment_rows(*_inputs(g), _AXES)


def _inputs(g: IncisionGeometry) -> tuple[Array, Array, Array, Array, Array, float, float, float]:
    return g.u_er, g.u_et, g.r, g.proj.tangent, g.proj.curvature, g.r_norm, g.p_norm, g.denominator


class RCMTask(Task):
    """Alignment of the tool with the incision point (paper eqs 6-17, 40-41).

    The error ``e_rcm = u_et' x u_er`` (eq 11, in R_e, dimensionless; ``||e_rcm||``
    is the sine of the RCM angle) is driven by ``d e_rcm/dt = -lam e_rcm`` (eq 40).
    :meth:`error` and :meth:`jacobian` return eq 11 and eq 13 (three rows);
    :meth:`evaluate` exports the two well-posed rows (:func:`~.incision_rows.reduced_record`), read
    from :attr:`state` (one compiled evaluation per state, which the tasks of one incision share:
    the controller gives the UCM tasks the alignment's).

    Args:
        tool: the tool, in R_e.
        incision_point: the incision ``O_r`` in the world: a point (3,) [m] or a pose.
        lam: gain ``lambda`` [1/s], > 0.
    """

    name = "rcm"

    def __init__(self, tool: Tool, incision_point: ArrayLike | pin.SE3, lam: float = 1.0) -> None:
        self.tool = tool
        self.incision = as_incision_frame("incision_point", incision_point)
        self.lam = positive("lam", lam)
        #: the incision's rows at the current state (see :class:`~qpucm.tasks.incision_state.IncisionState`)
        self.state = IncisionState(tool, self.incision.translation)

    def geometry(self, oMe: pin.SE3) -> IncisionGeometry:
        """Incision geometry at ``oMe`` (see :func:`incision_geometry`)."""
        return incision_geometry(self.tool, oMe, self.incision.translation)

    def error(self, oMe: pin.SE3) -> Array:
        """``e_rcm = u_et' x u_er`` (eq 11), in R_e."""
        g = self.geometry(oMe)
        return vec3.cross_array(g.u_et, g.u_er)

    def jacobian(self, oMe: pin.SE3) -> Array:
        """``L_ercm`` (eq 13 with the errata), 3x6."""
        return alignment_jacobian(self.geometry(oMe))

    def evaluate(self, k: Kinematics) -> TaskRecord:
        J, e2, _, status = self.state.alignment(k)
        space: Space = "twist" if k.J_e is None else "joint"
        # every field in order, by tuple.__new__ (the named tuple's own __new__ is a Python call; docs/speed.md)
        return tuple.__new__(TaskRecord, (self.name, e2, J, -self.lam * e2, 0.0, 1.0, None, status, space, ""))
