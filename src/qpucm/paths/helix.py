"""A cylindrical or conical helix."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import MAX_COORDINATE, choice, finite_float, non_negative, positive, vector, within
from ..errors import InvalidArgumentError
from .path import Path, check_vertices

# (radial u, radial v, axis): right-handed, the angle turns from u toward v about the axis
AXIS_FRAMES = {"x": (1, 2, 0), "y": (2, 0, 1), "z": (0, 1, 2)}
#: Most turns of a helix or a spiral.
MAX_TURNS = 1e4


def check_turns(turns: object) -> float:
    """``turns`` as a float in (0, :data:`MAX_TURNS`]."""
    return within("turns", positive("turns", turns), None, MAX_TURNS, "", "a number of turns")


def check_radius(name: str, value: object, zero: bool = True) -> float:
    """A radius [m] >= 0 (> 0 unless ``zero``), at most :data:`~qpucm._validate.MAX_COORDINATE`."""
    r = non_negative(name, value) if zero else positive(name, value)
    return within(name, r, None, MAX_COORDINATE, "m", "a radius")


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
    """Vertices and tangents of a helix, at most ``ds`` [m] apart (see :class:`Helix`).

    Written in the fraction ``f`` of the angle, not in the angle, so that no quantity divides by
    a tiny number of turns; the vertex count is checked before anything is allocated.
    """
    theta_max = 2.0 * math.pi * turns
    # a bound on the length: theta_max * max |dp/dtheta|
    length = math.hypot(theta_max * max(r0, r1), r1 - r0, pitch * turns)
    n = max(math.ceil(check_vertices("turns", turns, length, ds, "a helix")), 1)
    f = np.linspace(0.0, 1.0, n + 1)
    r = r0 + (r1 - r0) * f
    cos, sin = np.cos(theta_max * f + phase), np.sin(theta_max * f + phase)
    iu, iv, ia = AXIS_FRAMES[axis]
    pts = np.tile(start, (n + 1, 1))
    pts[:, iu] += r * cos
    pts[:, iv] += r * sin
    pts[:, ia] += pitch * turns * f
    tan = np.zeros_like(pts)  # dp/df, not normalised (Path normalises)
    tan[:, iu] = (r1 - r0) * cos - theta_max * r * sin
    tan[:, iv] = (r1 - r0) * sin + theta_max * r * cos
    tan[:, ia] = pitch * turns
    return pts, tan


class Helix(Path):
    """Helix in R_r whose axis, parallel to ``axis``, passes through ``start`` [m].

    The first point is ``start + radius * (cos(phase) u + sin(phase) v)`` with ``(u, v, axis)``
    right-handed (axis "y": u = z, v = x); the angle grows about +axis and the helix advances
    along +axis by ``pitch`` [m] per turn. With ``radius_end`` [m] it is conical: the radius varies
    linearly with the angle from ``radius`` to ``radius_end``. Consecutive vertices are at most
    ``ds`` [m] apart. At most :data:`MAX_TURNS` turns, radii and pitch at most 1 km, and at most
    10^6 vertices.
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
        self.radius = check_radius("radius", radius)
        self.radius_end = self.radius if radius_end is None else check_radius("radius_end", radius_end)
        if self.radius == 0.0 and self.radius_end == 0.0:
            raise InvalidArgumentError("radius", "radius and radius_end not both 0", radius)
        self.pitch = within("pitch", non_negative("pitch", pitch), None, MAX_COORDINATE, "m", "a pitch")
        self.turns = check_turns(turns)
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
