"""RCM alignment task: the tool centre line passes through the incision point."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .._validate import positive
from ..geometry.incision import COINCIDENT, IncisionGeometry, incision_geometry
from ..geometry.tool import Tool
from .incision_point import as_incision_frame
from .task import Array, Task, TaskRecord, orthonormal_complement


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
    u, up = g.u_er, g.u_et
    L_uer = (g.A - np.outer(u, u @ g.A)) / g.r_norm
    kA = g.proj.tangent @ g.A / g.denominator  # s_t rate per unit twist (eq 38)
    if g.p_norm < COINCIDENT:
        L_uet = np.outer(0.5 * g.proj.curvature, kA)
    else:
        dk = g.proj.tangent - (up @ g.proj.tangent) * up
        L_uet = np.outer(dk / g.p_norm, kA)
    return pin.skew(up) @ L_uer - pin.skew(u) @ L_uet


def reduced_alignment(g: IncisionGeometry, L: Array, e: Array) -> tuple[Array, Array]:
    """The two meaningful rows of the alignment task (DESIGN.md, numerical pitfalls).

    ``e_rcm`` is normal to ``u_er`` by construction, and its rate along ``u_er`` is
    ``-e_rcm . d u_er/dt``: second order, the tiny third singular value. Rows in a
    basis ``B`` of the plane normal to ``u_er`` keep all of ``e_rcm`` and drop it.
    Returns ``(B^T L, B^T e)``.
    """
    if g.r_norm < COINCIDENT:
        return np.zeros((0, 6)), np.zeros(0)
    B = orthonormal_complement(g.u_er)
    return B.T @ L, B.T @ e


class RCMTask(Task):
    """Alignment of the tool with the incision point (paper eqs 6-17, 40-41).

    The error ``e_rcm = u_et' x u_er`` (eq 11, in R_e, dimensionless; ``||e_rcm||``
    is the sine of the RCM angle) is driven by ``d e_rcm/dt = -lam e_rcm`` (eq 40).
    :meth:`error` and :meth:`jacobian` return eq 11 and eq 13 (three rows);
    :meth:`evaluate` exports the two well-posed rows (:func:`reduced_alignment`).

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

    def geometry(self, oMe: pin.SE3) -> IncisionGeometry:
        """Incision geometry at ``oMe`` (see :func:`incision_geometry`)."""
        return incision_geometry(self.tool, oMe, self.incision.translation)

    def error(self, oMe: pin.SE3) -> Array:
        """``e_rcm = u_et' x u_er`` (eq 11), in R_e."""
        g = self.geometry(oMe)
        return np.cross(g.u_et, g.u_er)

    def jacobian(self, oMe: pin.SE3) -> Array:
        """``L_ercm`` (eq 13 with the errata), 3x6."""
        return alignment_jacobian(self.geometry(oMe))

    def evaluate(self, oMe: pin.SE3, geometry: IncisionGeometry | None = None) -> TaskRecord:
        g = self.geometry(oMe) if geometry is None else geometry
        e = np.cross(g.u_et, g.u_er)
        J, e2 = reduced_alignment(g, alignment_jacobian(g), e)
        return TaskRecord(self.name, e2, J, -self.lam * e2, status=g.status)
