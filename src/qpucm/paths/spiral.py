"""A planar Archimedean spiral."""

from __future__ import annotations

from numpy.typing import ArrayLike

from .._validate import choice, finite_float, positive, vector
from .helix import AXIS_FRAMES, check_radius, check_turns, helix_points
from .path import Path


class Spiral(Path):
    """Archimedean spiral in R_r, in the plane normal to ``axis`` through ``start`` [m].

    Its centre is ``start``; the radius grows linearly with the angle from ``radius_start`` to
    ``radius`` [m] over ``turns`` turns, so with ``radius_start=0`` it starts exactly at
    ``start``. The angle starts at ``phase`` [rad] and grows about +axis, with the same radial
    frame as :class:`Helix`. Consecutive vertices are at most ``ds`` [m] apart; the bounds are
    those of :class:`Helix`.
    """

    def __init__(
        self,
        radius: float,
        turns: float,
        start: ArrayLike = (0.0, 0.0, 0.0),
        axis: str = "y",
        radius_start: float = 0.0,
        phase: float = 0.0,
        ds: float = 5e-5,
    ) -> None:
        self.radius = check_radius("radius", radius, zero=False)
        self.radius_start = check_radius("radius_start", radius_start)
        self.turns = check_turns(turns)
        self.axis = choice("axis", axis, tuple(AXIS_FRAMES))
        self.phase = finite_float("phase", phase)
        pts, tan = helix_points(
            self.radius_start,
            self.radius,
            0.0,
            self.turns,
            vector("start", start, 3),
            self.axis,
            self.phase,
            positive("ds", ds),
        )
        super().__init__(pts, tan)
