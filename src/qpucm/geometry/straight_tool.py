"""A straight tool along +y of the end-effector frame."""

from __future__ import annotations

import numpy as np

from .._jit import Triple, kernel
from .._validate import positive
from .tool import Tool, ToolPoint, Vec3

_Y = np.array([0.0, 1.0, 0.0])
_ZERO = np.zeros(3)


class StraightTool(Tool):
    """Straight tool ``p(s) = (0, s, 0)`` in R_e, the paper's ``e_y`` (eq 6).

    Args:
        length: tool length from ``O_e`` to the tip [m], > 0.
    """

    def __init__(self, length: float) -> None:
        self._length = positive("length", length)
        self.compiled_arc = 0.0

    def __repr__(self) -> str:
        return f"StraightTool(length={self._length!r})"

    @property
    def length(self) -> float:
        return self._length

    def point(self, s: float) -> Vec3:
        return np.array([0.0, float(s), 0.0])

    def project(self, p: Vec3) -> ToolPoint:
        s = float(p[1])  # line_projection, in plain Python: cheaper here than a compiled call
        return ToolPoint(s, np.array([0.0, s, 0.0]), _Y, _ZERO, 0.0 <= s <= self._length)


@kernel
def line_projection(p: Vec3) -> tuple[float, Triple, Triple, Triple]:
    """:meth:`StraightTool.project` compiled: ``(s, point, tangent, curvature)`` on the ``y`` axis (tuples)."""
    return p[1], (0.0, p[1], 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 0.0)
