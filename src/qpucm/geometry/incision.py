"""Where the incision point sits relative to the tool: the shared RCM/UCM geometry.

Computed once per control step from the end-effector pose (by
:class:`~qpucm.tasks.incision_state.IncisionState`) and read by the RCM and UCM tasks
(paper eqs 6-39, with docs/design.md errata 1, 2 and 7).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from .._jit import Vector3, cross3, divided3, dot3, kernel, sub3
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
    r = oMe.actInv(incision_world)
    proj = tool.project(r)
    out = np.empty(14)
    incision_numbers(r, proj.point, proj.tangent, proj.curvature, out)
    r_norm, d_norm, p_norm, den, angle = out[9:14].tolist()
    status = geometry_status(r_norm, proj.s, den)
    return IncisionGeometry(
        r, r_norm, out[0:3], proj, out[3:6], d_norm, out[6:9], p_norm, max(den, MIN_DENOMINATOR), status, angle
    )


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
def incision_numbers(
    r: Vector3, point: Vector3, tangent: Vector3, curvature: Vector3, out: NDArray[np.float64]
) -> None:
    """Writes ``u_er`` [0:3] (zero if ``V_er`` is), ``d_rcm`` [3:6], ``u_et'`` [6:9] (the tangent,
    the limit of ``p/|p|``, when ``p_t'`` is at ``O_e``), then ``||V_er||``, ``||d_rcm||``,
    ``||V_et'||``, ``1 - d_rcm . kappa`` (not clamped) and the angle between ``u_et'`` and ``u_er``."""
    r_norm = np.sqrt(dot3(r, r))
    u = divided3(r, r_norm) if r_norm >= COINCIDENT else (0.0, 0.0, 0.0)
    d = sub3(r, point)
    p_norm = np.sqrt(dot3(point, point))
    up = (tangent[0], tangent[1], tangent[2]) if p_norm < COINCIDENT else divided3(point, p_norm)
    c = cross3(up, u)
    for i in range(3):
        out[i], out[3 + i], out[6 + i] = u[i], d[i], up[i]
    out[9], out[10], out[11] = r_norm, np.sqrt(dot3(d, d)), p_norm
    out[12] = 1.0 - dot3(d, curvature)
    out[13] = np.arctan2(np.sqrt(dot3(c, c)), dot3(up, u))
