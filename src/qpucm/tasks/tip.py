"""The tool tip's position and velocity Jacobian, shared by the approach and path tasks."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .._array import Array
from ..geometry.tool import Tool


class TipKinematics:
    """The tip ``O_t`` of ``tool`` seen from the incision frame ``oMr``.

    The constant parts (the lever ``(I, -[V_et]x)`` of eq 5 and ``oRr^T``) are
    computed once.
    """

    def __init__(self, tool: Tool, oMr: pin.SE3) -> None:
        self.tip = np.array(tool.tip, dtype=float)
        self.oMr = oMr
        self.rRo = oMr.rotation.T.copy()
        self._lever = np.hstack((np.eye(3), -pin.skew(self.tip)))

    def position(self, oMe: pin.SE3) -> Array:
        """Tool tip ``O_t`` in R_r [m]."""
        return self.oMr.actInv(oMe.act(self.tip))

    def jacobian(self, oMe: pin.SE3) -> Array:
        """``rRe (I, -[V_et]x)`` (3x6): the tip velocity in R_r per unit twist ``v_e`` (eq 5)."""
        return (self.rRo @ oMe.rotation) @ self._lever
