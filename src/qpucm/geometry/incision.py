"""Where the incision point sits relative to the tool: the shared RCM/UCM geometry.

Computed once per control step from the end-effector pose and read by the RCM
and UCM tasks (paper eqs 6-39, with docs/design.md errata 1, 2 and 7).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from .._jit import kernel
from ..kinematics import Kinematics
from .curved_tool import arc_projection
from .straight_tool import line_projection
from .tool import Tool, ToolPoint, Vec3

#: below this distance [m] a point is taken to coincide with O_e.
COINCIDENT = 1e-9
#: ``1 - d . kappa`` below this is reported as near the curvature singularity (eq 34).
NEAR_SINGULAR = 0.05
#: ``1 - d . kappa`` is never used below this in a denominator.
MIN_DENOMINATOR = 1e-6


class IncisionGeometry(NamedTuple):
    """Incision point and its projection on the tool, all in R_e.

    Attributes:
        r: incision point ``V_er`` [m].
        r_norm: ``||V_er||`` [m].
        u_er: unit vector toward the incision (undefined, zero, if ``r_norm`` is 0).
        proj: ``p_t'``, the closest point of the tool centre line to the incision.
        d: ``d_rcm = O_r - p_t'`` [m], normal to the tool tangent (erratum 2).
        d_norm: ``||d_rcm||`` [m], the lateral error.
        u_et: unit vector ``u_et'`` from ``O_e`` toward ``p_t'``.
        p_norm: ``||V_et'||`` [m].
        denominator: ``1 - d_rcm . kappa = 1 - d_rcm C_t`` of eqs 34/38, clamped.
        status: "ok" or a description of a degenerate configuration.
        angle: angle between ``u_et'`` and ``u_er`` [rad] (0 when the tool passes through O_r).
    """

    r: Vec3
    r_norm: float
    u_er: Vec3
    proj: ToolPoint
    d: Vec3
    d_norm: float
    u_et: Vec3
    p_norm: float
    denominator: float
    status: str
    angle: float

    @property
    def A(self) -> NDArray[np.float64]:
        """``-(I, -[V_er]x)`` (3x6): ``d/dt V_er = A v_e`` (erratum 1, eqs 8-9)."""
        return np.hstack((-np.eye(3), pin.skew(self.r)))


def incision_geometry(tool: Tool, oMe: pin.SE3, incision_world: Vec3) -> IncisionGeometry:
    """Evaluate the incision geometry for the pose ``oMe`` (incision point in the world [m])."""
    out = np.empty(14)
    radius = tool.compiled_arc
    if radius is None:
        r = oMe.actInv(incision_world)
        proj = tool.project(r)
        _incision_numbers(r, proj.point, proj.tangent, proj.curvature, out)
    else:  # the tool's projection is a line or an arc: all in one compiled call
        r, s, point, tangent, curvature = _on_arc(oMe.rotation, oMe.translation, incision_world, radius, out)
        proj = ToolPoint(s, point, tangent, curvature, 0.0 <= s <= tool.length)
    r_norm, d_norm, p_norm, den, angle = out[9:14].tolist()
    status = geometry_status(r_norm, proj.s, den)
    return IncisionGeometry(
        r, r_norm, out[0:3], proj, out[3:6], d_norm, out[6:9], p_norm, max(den, MIN_DENOMINATOR), status, angle
    )


class GeometryCache:
    """The incision geometry of the last state asked for: computed once per control step and
    read by every task of the incision (alignment, UCM level, UCM wall) that shares this cache.

    Args:
        tool: the tool, in R_e.
        incision_world: the incision point ``O_r`` in the world (3,) [m].
    """

    def __init__(self, tool: Tool, incision_world: Vec3) -> None:
        self.tool = tool
        self.incision_world = np.array(incision_world, dtype=float)
        self._k: Kinematics | None = None
        self._g: IncisionGeometry | None = None

    def at(self, k: Kinematics) -> IncisionGeometry:
        """The geometry at ``k`` (the same object for the same ``k``)."""
        if k is not self._k or self._g is None:
            self._g = incision_geometry(self.tool, k.oMe, self.incision_world)
            self._k = k
        return self._g


def geometry_status(r_norm: float, s: float, denominator: float) -> str:
    """ "ok", or what is degenerate: ``||V_er||`` [m], the projection's arc length ``s`` [m] and
    ``1 - d_rcm C_t`` (not clamped)."""
    if r_norm >= COINCIDENT and s >= 0.0 and denominator >= NEAR_SINGULAR:
        return "ok"
    notes = []
    if r_norm < COINCIDENT:
        notes.append("undefined: the incision point coincides with O_e")
    if s < 0.0:
        notes.append("the incision projects behind O_e on the tool line")
    if denominator < NEAR_SINGULAR:
        notes.append(f"near-singular: incision near the tool's axis of curvature (1 - d_rcm C_t = {denominator:.3g})")
    return "; ".join(notes)


@kernel
def _on_arc(
    R: NDArray[np.float64], p: NDArray[np.float64], incision: Vec3, radius: float, out: NDArray[np.float64]
) -> tuple[Vec3, float, Vec3, Vec3, Vec3]:
    """The incision ``r`` in R_e (pose ``(R, p)`` of R_e), its projection on the line (``radius`` 0)
    or the arc of the tool (:func:`line_projection`, :func:`arc_projection`) and :func:`_incision_numbers`."""
    d = incision - p
    r = np.empty(3)
    for i in range(3):  # R^T d by a loop: a BLAS call costs more at 3 x 3
        r[i] = R[0, i] * d[0] + R[1, i] * d[1] + R[2, i] * d[2]
    if radius > 0.0:
        s, point, tangent, curvature = arc_projection(r, radius)
    else:
        s, point, tangent, curvature = line_projection(r)
    _incision_numbers(r, point, tangent, curvature, out)
    return r, s, point, tangent, curvature


@kernel
def _incision_numbers(r: Vec3, point: Vec3, tangent: Vec3, curvature: Vec3, out: NDArray[np.float64]) -> None:
    """Writes ``u_er`` [0:3] (zero if ``V_er`` is), ``d_rcm`` [3:6], ``u_et'`` [6:9] (the tangent,
    the limit of ``p/|p|``, when ``p_t'`` is at ``O_e``), then ``||V_er||``, ``||d_rcm||``,
    ``||V_et'||``, ``1 - d_rcm . kappa`` (not clamped) and the angle between ``u_et'`` and ``u_er``."""
    r_norm = np.sqrt(np.dot(r, r))
    u = r / r_norm if r_norm >= COINCIDENT else np.zeros(3)
    d = r - point
    p_norm = np.sqrt(np.dot(point, point))
    up = tangent.copy() if p_norm < COINCIDENT else point / p_norm
    c = np.array([up[1] * u[2] - up[2] * u[1], up[2] * u[0] - up[0] * u[2], up[0] * u[1] - up[1] * u[0]])
    out[0:3], out[3:6], out[6:9] = u, d, up
    out[9], out[10], out[11] = r_norm, np.sqrt(np.dot(d, d)), p_norm
    out[12] = 1.0 - np.dot(d, curvature)
    out[13] = np.arctan2(np.sqrt(np.dot(c, c)), np.dot(up, u))
