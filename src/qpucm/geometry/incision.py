"""Where the incision point sits relative to the tool: the shared RCM/UCM geometry.

Computed once per control step from the end-effector pose and read by the RCM
and UCM tasks (paper eqs 6-39, with DESIGN.md errata 1, 2 and 7).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from . import vec3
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
    rv = vec3.of(r)
    r_norm = vec3.norm(rv)
    notes = []
    if r_norm < COINCIDENT:
        u = (0.0, 0.0, 0.0)
        notes.append("undefined: the incision point coincides with O_e")
    else:
        u = vec3.scaled(rv, 1.0 / r_norm)
    proj = tool.project(r)
    pv = vec3.of(proj.point)
    d = vec3.sub(rv, pv)
    p_norm = vec3.norm(pv)
    # the limit of p(s)/|p(s)| as s -> 0 is the tangent
    up = vec3.of(proj.tangent) if p_norm < COINCIDENT else vec3.scaled(pv, 1.0 / p_norm)
    if proj.s < 0.0:
        notes.append("the incision projects behind O_e on the tool line")
    den = 1.0 - vec3.dot(d, vec3.of(proj.curvature))
    if den < NEAR_SINGULAR:
        notes.append(f"near-singular: incision near the tool's axis of curvature (1 - d_rcm C_t = {den:.3g})")
    den = max(den, MIN_DENOMINATOR)
    status = "; ".join(notes) if notes else "ok"
    angle = math.atan2(vec3.norm(vec3.cross(up, u)), vec3.dot(up, u))
    return IncisionGeometry(
        r, r_norm, np.array(u), proj, np.array(d), vec3.norm(d), np.array(up), p_norm, den, status, angle
    )
