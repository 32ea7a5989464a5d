"""RCM alignment task: the tool centre line passes through the incision point."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .._array import Array
from .._jit import kernel
from .._validate import positive
from ..geometry import vec3
from ..geometry.incision import COINCIDENT, GeometryCache, IncisionGeometry, incision_geometry
from ..geometry.tool import Tool
from ..kinematics import Kinematics
from .incision_point import as_incision_frame
from .task import Task, TaskRecord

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
    return _alignment_rows(*_inputs(g), _AXES)


def _inputs(g: IncisionGeometry) -> tuple[Array, Array, Array, Array, Array, float, float, float]:
    return g.u_er, g.u_et, g.r, g.proj.tangent, g.proj.curvature, g.r_norm, g.p_norm, g.denominator


@kernel
def _cross(a: Array, b: Array) -> Array:
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


@kernel
def _alignment_rows(
    u: Array, up: Array, r: Array, k: Array, kappa: Array, r_norm: float, p_norm: float, den: float, basis: Array
) -> Array:
    """Rows ``b^T L_ercm`` in closed form.

    With ``A = -(I, -[V_er]x)`` and ``V_er = ||V_er|| u_er``, ``L_uer = (-(I - u_er u_er^T) / ||V_er||, [u_er]x)``
    and ``k_t^T A = (-k_t, k_t x V_er)``; writing ``L_uet' = w (k_t^T A) / (1 - d . kappa)``
    (``w = (k_t - (u_et'.k_t) u_et') / ||V_et'||``, or ``kappa / 2`` at ``O_e``), row ``b`` of
    ``[u_et']x L_uer - [u_er]x L_uet'`` is, with ``c = b x u_et'`` and ``g = b . (u_er x w) / (1 - d . kappa)``::

        ( -(c - (c . u_er) u_er) / ||V_er|| + g k_t ,   c x u_er - g k_t x V_er )
    """
    if p_norm < COINCIDENT:
        w = 0.5 * kappa
    else:
        w = (k - np.dot(up, k) * up) / p_norm
    m = _cross(u, w) / den
    kr = _cross(k, r)
    rows = np.zeros((basis.shape[0], 6))
    for i in range(basis.shape[0]):
        b = basis[i]
        c = _cross(b, up)
        gb = np.dot(b, m)
        rows[i, :3] = gb * k - (c - np.dot(c, u) * u) / r_norm
        rows[i, 3:] = _cross(c, u) - gb * kr
    return rows


@kernel
def _reduced_record(
    u: Array, up: Array, r: Array, k: Array, kappa: Array, r_norm: float, p_norm: float, den: float
) -> tuple[Array, Array]:
    """``(B^T L_ercm, B^T e_rcm)`` with ``B = (b1, b2 = u x b1)`` normal to ``u_er``; ``b1`` is the
    coordinate axis least aligned with ``u_er``, made normal to it (as :func:`orthonormal_complement`)."""
    i = int(np.argmin(np.abs(u)))
    b1 = -u[i] * u
    b1[i] += 1.0
    b1 /= np.sqrt(np.dot(b1, b1))
    basis = np.empty((2, 3))
    basis[0] = b1
    basis[1] = _cross(u, b1)
    e = _cross(up, u)
    return _alignment_rows(u, up, r, k, kappa, r_norm, p_norm, den, basis), basis @ e


def reduced_alignment_record(g: IncisionGeometry) -> tuple[Array, Array]:
    """The two meaningful rows of the alignment task (docs/design.md, numerical pitfalls): ``(B^T L_ercm, B^T e_rcm)``.

    ``e_rcm`` is normal to ``u_er`` by construction, and its rate along ``u_er`` is
    ``-e_rcm . d u_er/dt``: second order, the tiny third singular value. Rows in a
    basis ``B`` of the plane normal to ``u_er`` (:func:`_reduced_record`) keep all of
    ``e_rcm`` and drop it.
    """
    if g.r_norm < COINCIDENT:
        return np.zeros((0, 6)), np.zeros(0)
    return _reduced_record(*_inputs(g))


class RCMTask(Task):
    """Alignment of the tool with the incision point (paper eqs 6-17, 40-41).

    The error ``e_rcm = u_et' x u_er`` (eq 11, in R_e, dimensionless; ``||e_rcm||``
    is the sine of the RCM angle) is driven by ``d e_rcm/dt = -lam e_rcm`` (eq 40).
    :meth:`error` and :meth:`jacobian` return eq 11 and eq 13 (three rows);
    :meth:`evaluate` exports the two well-posed rows (:func:`reduced_alignment_record`).
    The incision geometry comes from :attr:`geometry_cache`, which the tasks of one
    incision may share (the controller gives the UCM tasks the alignment's).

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
        #: the incision geometry of the current state (see :class:`~qpucm.geometry.incision.GeometryCache`)
        self.geometry_cache = GeometryCache(tool, self.incision.translation)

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
        g = self.geometry_cache.at(k)
        J, e2 = reduced_alignment_record(g)
        return TaskRecord(self.name, e2, J, -self.lam * e2, status=g.status)
