"""RCM alignment task: the tool centre line passes through the incision point."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .._validate import positive
from ..geometry import vec3
from ..geometry.incision import COINCIDENT, IncisionGeometry, incision_geometry
from ..geometry.tool import Tool
from ..geometry.vec3 import Vec
from .incision_point import as_incision_frame
from .task import Array, Task, TaskRecord, orthonormal_complement


_AXES: tuple[Vec, ...] = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


def alignment_jacobian(g: IncisionGeometry) -> Array:
    """``L_ercm`` of eq 13 (3x6), with errata 1 and 2.

    ``e_rcm = u_et' x u_er`` (eq 11); its rate is
    ``[u_et']x L_uer - [u_er]x L_uet'`` with
    ``L_uer = (I - u_er u_er^T) A / ||V_er||`` (eq 9, ``A = -(I, -[V_er]x)``),
    ``L_et' = k_t k_t^T A / (1 - d_rcm . kappa)`` (eqs 17/39 with the same ``A``) and
    ``L_uet' = (I - u_et' u_et'^T) L_et' / ||V_et'||`` (eq 14). When ``p_t'`` is at
    ``O_e`` the last one takes its limit ``kappa/2 k_t^T A / (1 - d . kappa)``.
    """
    return alignment_rows(g, _AXES)


def alignment_rows(g: IncisionGeometry, basis: tuple[Vec, ...]) -> Array:
    """``b^T L_ercm`` for each unit row ``b`` of ``basis`` (len(basis) x 6), in closed form.

    With ``A = -(I, -[V_er]x)`` and ``V_er = ||V_er|| u_er``, ``L_uer = (-(I - u_er u_er^T) / ||V_er||, [u_er]x)``
    and ``k_t^T A = (-k_t, k_t x V_er)``; writing ``L_uet' = w (k_t^T A) / (1 - d . kappa)``
    (``w = (k_t - (u_et'.k_t) u_et') / ||V_et'||``, or ``kappa / 2`` at ``O_e``), row ``b`` of
    ``[u_et']x L_uer - [u_er]x L_uet'`` is, with ``c = b x u_et'`` and ``g = b . (u_er x w) / (1 - d . kappa)``::

        ( -(c - (c . u_er) u_er) / ||V_er|| + g k_t ,   c x u_er - g k_t x V_er )
    """
    if g.r_norm < COINCIDENT:
        return np.zeros((len(basis), 6))
    u, up, r = vec3.of(g.u_er), vec3.of(g.u_et), vec3.of(g.r)
    k = vec3.of(g.proj.tangent)
    if g.p_norm < COINCIDENT:
        w = vec3.scaled(vec3.of(g.proj.curvature), 0.5)
    else:
        w = vec3.scaled(vec3.axpy(-vec3.dot(up, k), up, k), 1.0 / g.p_norm)
    m = vec3.scaled(vec3.cross(u, w), 1.0 / g.denominator)
    kr = vec3.cross(k, r)
    inv_r = 1.0 / g.r_norm
    rows = []
    for b in basis:
        c = vec3.cross(b, up)
        gb = vec3.dot(b, m)
        lin = vec3.axpy(gb, k, vec3.scaled(vec3.axpy(-vec3.dot(c, u), u, c), -inv_r))
        ang = vec3.axpy(-gb, kr, vec3.cross(c, u))
        rows.append(lin + ang)
    return np.array(rows)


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


def reduced_alignment_record(g: IncisionGeometry) -> tuple[Array, Array]:
    """``(B^T L_ercm, B^T e_rcm)`` of :func:`reduced_alignment`, computed directly (2 rows)."""
    if g.r_norm < COINCIDENT:
        return np.zeros((0, 6)), np.zeros(0)
    basis = vec3.complement(vec3.of(g.u_er))
    e = vec3.cross(vec3.of(g.u_et), vec3.of(g.u_er))
    return alignment_rows(g, basis), np.array([vec3.dot(b, e) for b in basis])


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
        return vec3.cross_array(g.u_et, g.u_er)

    def jacobian(self, oMe: pin.SE3) -> Array:
        """``L_ercm`` (eq 13 with the errata), 3x6."""
        return alignment_jacobian(self.geometry(oMe))

    def evaluate(self, oMe: pin.SE3, geometry: IncisionGeometry | None = None) -> TaskRecord:
        g = self.geometry(oMe) if geometry is None else geometry
        J, e2 = reduced_alignment_record(g)
        return TaskRecord(self.name, e2, J, -self.lam * e2, status=g.status)
