"""The distances from the tool's body to the obstacles, and their rates per unit twist.

The one computation behind the ``clearance`` task, the trajectory's clearance column and the
scenario checks at load: each capsule of the :class:`~qpucm.geometry.tool_body.ToolBody` against
each obstacle, through coal (:func:`~qpucm.obstacles.witness`). A cheap bounding-sphere test
skips the pairs farther apart than the reach asked for.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from .._array import Array
from ..geometry.tool_body import ToolBody
from .distance import transform, witness
from .shapes import Obstacle


class Pair(NamedTuple):
    """One capsule of the tool and one obstacle, and the distance between them.

    Attributes:
        distance: [m] (< 0: penetration).
        point: the tool's closest point, in R_e [m].
        normal: unit vector in R_e along which moving that point increases the distance.
        obstacle: the obstacle's index in the scenario's list.
        segment: the capsule's index in the tool body.
    """

    distance: float
    point: Array
    normal: Array
    obstacle: int
    segment: int

    def row(self) -> Array:
        """``d distance / dt = row @ v_e`` (6,): the witness point's velocity ``v + omega x p`` along
        the normal, for the twist ``v_e = [v, omega]`` in R_e."""
        n, p = self.normal, self.point
        return np.array(
            [n[0], n[1], n[2], p[1] * n[2] - p[2] * n[1], p[2] * n[0] - p[0] * n[2], p[0] * n[1] - p[1] * n[0]]
        )


class ToolClearance:
    """The tool body's distances to ``obstacles`` (placed in the incision frame ``incision``, in the world)."""

    def __init__(self, body: ToolBody, obstacles: Sequence[Obstacle], incision: pin.SE3) -> None:
        self.body = body
        self.obstacles = tuple(obstacles)
        world = [incision * ob.placement for ob in self.obstacles]
        self._obstacle_M = [transform(M) for M in world]
        self._obstacle_c = np.array([M.translation for M in world]).reshape(-1, 3)
        self._obstacle_r = np.array([ob.bounding_radius for ob in self.obstacles])

    def pairs(self, oMe: pin.SE3, reach: float = math.inf) -> list[Pair]:
        """The pairs whose distance may be below ``reach`` [m] at the pose ``oMe`` (all with ``inf``)."""
        if not self.obstacles:
            return []
        R, t = oMe.rotation, oMe.translation
        centres = self.body.centres @ R.T + t
        gap = np.linalg.norm(centres[:, None, :] - self._obstacle_c[None, :, :], axis=2)
        near = np.argwhere(gap - self.body.radii[:, None] - self._obstacle_r[None, :] < reach)
        out = []
        for i, j in near.tolist():
            M = transform(oMe * self.body.placements[i])
            w = witness(self.body.geometries[i], M, self.obstacles[j].geometry, self._obstacle_M[j])
            if w.distance < reach:
                out.append(Pair(w.distance, R.T @ (w.point_a - t), R.T @ w.normal, j, i))
        return out

    def closest(self, oMe: pin.SE3) -> Pair | None:
        """The closest pair at ``oMe`` (None without obstacles)."""
        pairs = self.pairs(oMe)
        return min(pairs, key=lambda p: p.distance) if pairs else None
