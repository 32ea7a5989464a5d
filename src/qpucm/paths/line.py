"""A straight segment."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .._validate import positive, vector
from ..errors import InvalidArgumentError
from .path import Path


class Line(Path):
    """Straight segment from ``start`` to ``end`` (3,) [m], in R_r.

    With ``ds`` [m] it is sampled so that vertices are at most ``ds`` apart; by default it has
    just its two end vertices.
    """

    def __init__(self, start: ArrayLike, end: ArrayLike, ds: float | None = None) -> None:
        a = vector("start", start, 3)
        b = vector("end", end, 3)
        if np.linalg.norm(b - a) <= 1e-12:
            raise InvalidArgumentError("end", "a point distinct from start", end)
        pts = np.vstack((a, b))
        if ds is not None:
            pts = Path(pts).resampled(positive("ds", ds)).points
        super().__init__(pts)
