"""A polyline through given vertices, with optional rounded corners."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import non_negative, positive
from .path import Path, check_vertices


def _fillet(
    a: NDArray[np.float64], b: NDArray[np.float64], c: NDArray[np.float64], radius: float, ds: float
) -> NDArray[np.float64]:
    """Vertices replacing corner ``b`` of ``a -> b -> c``: a circular arc tangent to both sides."""
    l1, l2 = float(np.linalg.norm(b - a)), float(np.linalg.norm(c - b))
    u1, u2 = (b - a) / l1, (c - b) / l2
    angle = math.acos(min(max(float(u1 @ u2), -1.0), 1.0))  # turning angle [rad]
    if angle < 1e-6 or angle > math.pi - 1e-6:  # straight on, or a U-turn: keep the vertex
        return b[None, :]
    half = math.tan(angle / 2.0)
    cut = min(radius * half, l1 / 2.0, l2 / 2.0)
    r = cut / half
    n = u2 - (u1 @ u2) * u1
    n /= np.linalg.norm(n)  # in the corner's plane, toward the inside of the turn
    centre = b - cut * u1 + r * n
    phi = np.linspace(0.0, angle, max(math.ceil(r * angle / ds), 1) + 1)
    return centre + r * (np.outer(np.sin(phi), u1) - np.outer(np.cos(phi), n))


class Polyline(Path):
    """Polyline through ``points`` (N, 3) [m], in R_r.

    With ``corner_radius`` [m] > 0 each interior corner is replaced by a circular fillet tangent
    to both adjacent segments, sampled every ``ds`` [m] or less; the radius is reduced where
    needed so that a fillet uses at most half of each adjacent segment. U-turns stay sharp.
    At most 10^6 vertices.
    """

    def __init__(self, points: ArrayLike, corner_radius: float = 0.0, ds: float = 5e-5) -> None:
        pts = Path(points).points  # validated, consecutive duplicates removed
        self.corner_radius = non_negative("corner_radius", corner_radius)
        ds = positive("ds", ds)
        if self.corner_radius > 0.0 and len(pts) > 2:
            # a fillet's arc is shorter than the two cuts it replaces: the path's length bounds them all
            length = Path(pts).length + 2 * len(pts) * ds
            check_vertices("corner_radius", self.corner_radius, length, ds, "a polyline with rounded corners")
            parts = [pts[:1]]
            parts += [_fillet(pts[i - 1], pts[i], pts[i + 1], self.corner_radius, ds) for i in range(1, len(pts) - 1)]
            parts.append(pts[-1:])
            pts = np.vstack(parts)
        super().__init__(pts)
