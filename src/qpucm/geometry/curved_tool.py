"""A curved tool: a circular arc leaving O_e along +y and bending toward +x."""

from __future__ import annotations

import math

import numpy as np

from .._jit import Triple, kernel
from .._validate import positive
from ..errors import InvalidArgumentError
from .tool import Tool, ToolPoint, Vec3


class CurvedTool(Tool):
    """Circular-arc tool ``p(s) = (r (1 - cos(s/r)), r sin(s/r), 0)`` in R_e.

    The centre of curvature is ``(r, 0, 0)``; the curvature vector points to it
    with norm ``C_t = 1/r`` (paper eqs 22-28).

    Args:
        radius: radius of curvature ``r_Ct`` [m], > 0.
        arc_length: tool length along the arc [m], in ``(0, 2 pi r)``.
    """

    def __init__(self, radius: float, arc_length: float) -> None:
        self.radius = positive("radius", radius)
        length = positive("arc_length", arc_length)
        if length >= 2.0 * math.pi * self.radius:
            raise InvalidArgumentError(
                "arc_length", f"a length < 2*pi*radius = {2 * math.pi * self.radius}", arc_length
            )
        self._length = length
        self.centre = np.array([self.radius, 0.0, 0.0])
        self.compiled_arc = self.radius

    def __repr__(self) -> str:
        return f"CurvedTool(radius={self.radius!r}, arc_length={self._length!r})"

    @property
    def length(self) -> float:
        return self._length

    def point(self, s: float) -> Vec3:
        r, a = self.radius, float(s) / self.radius
        return np.array([r * (1.0 - math.cos(a)), r * math.sin(a), 0.0])

    def project(self, p: Vec3) -> ToolPoint:
        """Closest point of the full circle to ``p``.

        On the circle the closest point is a true minimum of the distance, so
        ``d . kappa = 1 - |q - c| / r < 1`` always (``q``: ``p`` in the circle's
        plane). It is singular only on the circle's axis (``q = c``), where every
        point is equally close: the angle ``atan2`` then returns 0 (the ``O_e``
        end) and the caller reports the singularity.
        """
        s, point, tangent, curvature = arc_projection(np.asarray(p, dtype=float), self.radius)
        return ToolPoint(s, np.array(point), np.array(tangent), np.array(curvature), 0.0 <= s <= self._length)


@kernel
def arc_projection(p: Vec3, radius: float) -> tuple[float, Triple, Triple, Triple]:
    """:meth:`CurvedTool.project` compiled: ``(s, point, tangent, curvature)`` on the circle of
    ``radius`` through ``O_e`` centred at ``(radius, 0, 0)`` (the vectors as tuples)."""
    a = math.atan2(p[1], -(p[0] - radius))  # angle of the arc from O_e, in (-pi, pi]
    c, sn = math.cos(a), math.sin(a)
    point = (radius * (1.0 - c), radius * sn, 0.0)
    tangent = (sn, c, 0.0)
    curvature = (c / radius, -sn / radius, 0.0)
    return radius * a, point, tangent, curvature
