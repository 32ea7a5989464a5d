"""The tool protocol: a rigid curve fixed in the end-effector frame R_e.

Every tool starts at the end-effector origin ``O_e`` (``point(0) = 0``) and is
parameterised by arc length ``s`` [m]. A backend only needs :meth:`Tool.project`:
the closest point of the tool's centre line to a point given in R_e, with the
unit tangent ``k_t`` and the curvature vector ``kappa = dk_t/ds`` there (it points
toward the centre of curvature; its norm is ``C_t = 1 / r_Ct``, paper eqs 19-28).

The projection is taken on the tool's *extended* centre line (a straight tool's
line, a curved tool's full circle), so that the incision point can be projected
before the tip reaches it (outside phase). ``on_tool`` says whether the
projection lies within ``[0, length]``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

Vec3 = NDArray[np.float64]


class ToolPoint(NamedTuple):
    """A point of the tool centre line, in R_e.

    Attributes:
        s: arc length from ``O_e`` [m] (may be < 0 or > length on the extension).
        point: position [m], in R_e.
        tangent: unit tangent ``k_t`` (direction of increasing s), in R_e.
        curvature: curvature vector ``dk_t/ds`` [1/m], toward the centre of curvature.
        on_tool: True if ``0 <= s <= length``.
    """

    s: float
    point: Vec3
    tangent: Vec3
    curvature: Vec3
    on_tool: bool


class Tool(ABC):
    """A rigid tool whose centre line starts at ``O_e``; geometry in R_e [m].

    ``compiled_arc``: the radius [m] of a tool whose :meth:`project` is the compiled
    :func:`~qpucm.geometry.curved_tool.arc_projection` (0 for the straight line of
    :func:`~qpucm.geometry.straight_tool.line_projection`), which the incision geometry then
    calls directly; None (the default) for any other tool.
    """

    compiled_arc: float | None = None

    @property
    @abstractmethod
    def length(self) -> float:
        """Arc length of the tool from ``O_e`` to its tip [m]."""

    @abstractmethod
    def point(self, s: float) -> Vec3:
        """Centre-line point at arc length ``s`` [m], in R_e."""

    @abstractmethod
    def project(self, p: Vec3) -> ToolPoint:
        """Closest point of the (extended) centre line to ``p`` (in R_e)."""

    @property
    def tip(self) -> Vec3:
        """The tool tip ``O_t = point(length)``, in R_e [m]."""
        return self.point(self.length)

    def sample(self, n: int = 50) -> NDArray[np.float64]:
        """``n`` points along the tool from ``O_e`` to the tip, shape (n, 3), in R_e."""
        return np.array([self.point(s) for s in np.linspace(0.0, self.length, n)])
