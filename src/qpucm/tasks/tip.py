"""The tool tip's position and velocity Jacobian, shared by the approach and path tasks."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..geometry.tool import Tool
from .task import Array


def tip_in_frame(tool: Tool, oMe: pin.SE3, oMr: pin.SE3) -> Array:
    """Tool tip ``O_t`` in R_r [m]."""
    return oMr.actInv(oMe.act(tool.tip))


def tip_jacobian(tool: Tool, oMe: pin.SE3, oMr: pin.SE3) -> Array:
    """``rRe (I, -[V_et]x)`` (3x6): the tip velocity in R_r per unit twist ``v_e`` (eq 5)."""
    L = np.hstack((np.eye(3), -pin.skew(tool.tip)))
    return (oMr.rotation.T @ oMe.rotation) @ L
