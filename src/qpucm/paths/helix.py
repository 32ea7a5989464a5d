"""A cylindrical or conical helix."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import choice, finite_float, non_negative, positive, vector
from ..errors import InvalidArgumentError
from .path import Path

# (radial u, radial v, axis): right-handed, the angle turns from u toward v about the axis
AXIS_FRAMES = {"x": (1, 2, 0), "y": (2, 0, 1), "z": (0, 1, 2)}


def helix_points(
    r0: float,
    r1: float,
    pitch: float,
    turns: float,
    start: NDArray[np.float64],
    axis: str,
    phase: float,
    ds: float,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Vertices and unit tangents of a helix, at most ``ds`` [m] apart (see :class:`Helix`)."""
    theta_max = 2.0 * math.pi * turns
    dr = (r1 - r0) / theta_max  # [m/rad]
    c = pitch / (2.0 * math.pi)  # [m/rad]
    speed = math.sqrt(max(r0, r1) ** 2 + dr**2 + c**2)  # bound on |dp/dtheta| [m/rad]
    n = max(math.ceil(theta_max * speed / ds), 1)
    th = np.linspace(0.0, theta_max, n + 1)
    r = r0 + dr * th
    cos, sin = np.cos(th + phase), np.sin(th + phase)
    iu, iv, ia = AXIS_FRAMES[axis]
    pts = np.tile(start, (n + 1, 1))
    pts[:, iu] += r * cos
    pts[:, iv] += r * sin
    pts[:, ia] += c * th
    tan = np.zeros_like(pts)
    tan[:, iu] = dr * cos - r * sin
    tan[:, iv] = dr * sin + r * cos
    tan[:, ia] = c
    return pts, tan


class Helix(Path):
    """Helix in R_r whose axis, parallel to ``axis``, passes through ``start`` [m].

    The first point is ``start + radius * (cos(phase) u + sin(phase) v)`` with ``(u, v, axis)``
    right-handed (axis "y": u = z, v = x); the angle grows about +axis and the helix advances
    along +axis by ``pitch`` [m] per turn. With ``radius_end`` [m] it is conical: the radius varies
    linearly with the angle from ``radius`` to ``radius_end``. Consecutive vertices are at most
    ``ds`` [m] apart.
    """

    def __init__(
        self,
        radius: float,
        pitch: float,
        turns: float,
        start: ArrayLike = (0.0, 0.0, 0.0),
        radius_end: float | None = None,
        axis: str = "y",
        phase: float = 0.0,
        ds: float = 5e-5,
    ) -> None:
        self.radius = non_negative("radius", radius)
        self.radius_end = self.radius if radius_end is None else non_negative("radius_end", radius_end)
        if self.radius == 0.0 and self.radius_end == 0.0:
            raise InvalidArgumentError("radius", "radius and radius_end not both 0", radius)
        self.pitch = non_negative("pitch", pitch)
        self.turns = positive("turns", turns)
        self.axis = choice("axis", axis, tuple(AXIS_FRAMES))
        self.phase = finite_float("phase", phase)
        pts, tan = helix_points(
            self.radius,
            self.radius_end,
            self.pitch,
            self.turns,
            vector("start", start, 3),
            self.axis,
            self.phase,
            positive("ds", ds),
        )
        super().__init__(pts, tan)
