"""A tool of any planar or spatial shape, given by sample points on its centre line."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike
from scipy.interpolate import CubicSpline

from .._validate import points as _points
from ..errors import InvalidArgumentError
from .tool import Tool, ToolPoint, Vec3

_NEWTON_STEPS = 8
_DENSE_PER_SAMPLE = 16


class SplineTool(Tool):
    """Tool whose centre line is a cubic spline through sample points (in R_e).

    The spline is parameterised by the chord length ``u`` of the samples; the arc
    length ``s`` is integrated on a dense grid. Beyond its ends the centre line is
    extended along the end tangents (zero curvature), as a straight tool's line is.

    Args:
        points: (N, 3) samples [m] in R_e, N >= 3, the first one at ``O_e``.
    """

    def __init__(self, points: ArrayLike) -> None:
        pts = _points("points", points, min_distinct=3)
        if np.linalg.norm(pts[0]) > 1e-9:
            raise InvalidArgumentError("points", "a first sample at O_e = (0, 0, 0)", pts[0].tolist())
        keep = np.r_[True, np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-12]
        pts = pts[keep]
        u = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))]
        self._spline = CubicSpline(u, pts, bc_type="natural")
        self._d1 = self._spline.derivative(1)
        self._d2 = self._spline.derivative(2)
        self._u_end = float(u[-1])
        self._u_dense = np.linspace(0.0, self._u_end, _DENSE_PER_SAMPLE * len(pts))
        self._p_dense = self._spline(self._u_dense)
        speed = np.linalg.norm(self._d1(self._u_dense), axis=1)
        du = np.diff(self._u_dense)
        self._s_dense = np.r_[0.0, np.cumsum(0.5 * (speed[1:] + speed[:-1]) * du)]
        self._length = float(self._s_dense[-1])
        self._samples = pts

    def __repr__(self) -> str:
        return f"SplineTool(<{len(self._samples)} samples>, length={self._length:.6g})"

    @property
    def length(self) -> float:
        return self._length

    def _frame(self, u: float) -> tuple[Vec3, Vec3, Vec3]:
        d1, d2 = self._d1(u), self._d2(u)
        speed2 = float(d1 @ d1)
        k = d1 / np.sqrt(speed2)
        kappa = (d2 - (d2 @ k) * k) / speed2
        return np.asarray(self._spline(u)), k, kappa

    def point(self, s: float) -> Vec3:
        s = float(s)
        if s < 0.0 or s > self._length:
            end = 0.0 if s < 0.0 else self._u_end
            p, k, _ = self._frame(end)
            return p + (s - (0.0 if s < 0.0 else self._length)) * k
        return np.asarray(self._spline(np.interp(s, self._s_dense, self._u_dense)))

    def project(self, p: Vec3) -> ToolPoint:
        i = int(np.argmin(np.sum((self._p_dense - p) ** 2, axis=1)))
        u = float(self._u_dense[i])
        for _ in range(_NEWTON_STEPS):
            pu, d1, d2 = self._spline(u), self._d1(u), self._d2(u)
            g = float((pu - p) @ d1)
            h = float(d1 @ d1 + (pu - p) @ d2)
            if h <= 0.0:
                break
            u_next = min(max(u - g / h, 0.0), self._u_end)
            if abs(u_next - u) < 1e-15:
                u = u_next
                break
            u = u_next
        for end, s_end in ((0.0, 0.0), (self._u_end, self._length)):
            if u == end:  # clamped: continue on the straight extension
                q, k, _ = self._frame(end)
                t = float((p - q) @ k)
                if (t < 0.0) if end == 0.0 else (t > 0.0):
                    return ToolPoint(s_end + t, q + t * k, k, np.zeros(3), False)
        q, k, kappa = self._frame(u)
        s = float(np.interp(u, self._u_dense, self._s_dense))
        return ToolPoint(s, q, k, kappa, True)
