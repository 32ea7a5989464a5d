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

import coal
import numpy as np
import pinocchio as pin

from .._array import Array
from ..geometry.tool_body import ToolBody
from .distance import PairDistance, transform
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
    """The tool body's distances to ``obstacles`` (placed in the incision frame ``incision``, in the world).

    Computed in R_e: the capsules stay where they are and the obstacles move (one transform per obstacle
    and step); each capsule and obstacle pair has its own coal query, made once.
    """

    def __init__(self, body: ToolBody, obstacles: Sequence[Obstacle], incision: pin.SE3) -> None:
        self.body = body
        self.obstacles = tuple(obstacles)
        world = [incision * ob.placement for ob in self.obstacles]
        self._obstacle_R = np.array([M.rotation for M in world]).reshape(-1, 3, 3)
        self._obstacle_t = np.array([M.translation for M in world]).reshape(-1, 3)
        # each obstacle's bounding sphere, its centre in the obstacle's frame
        self._centre = np.array([np.asarray(ob.geometry.aabb_center) for ob in self.obstacles]).reshape(-1, 3)
        self._radius = np.array([ob.geometry.aabb_radius for ob in self.obstacles])
        self._capsule_M = [transform(M) for M in body.placements]
        self._obstacle_M = [coal.Transform3s() for _ in self.obstacles]
        self._queries = [[PairDistance(g, ob.geometry) for ob in self.obstacles] for g in body.geometries]
        segs = body.segments
        self._a = np.array([s.a for s in segs])
        self._ab = np.array([s.b - s.a for s in segs])
        self._ab2 = np.einsum("ij,ij->i", self._ab, self._ab)
        self._r = np.array([s.radius for s in segs])

    def pairs(self, oMe: pin.SE3, reach: float = math.inf) -> list[Pair]:
        """The pairs whose distance may be below ``reach`` [m] at the pose ``oMe`` (all with ``inf``)."""
        if not self.obstacles:
            return []
        R, t = oMe.rotation, oMe.translation
        eRo = np.einsum("ji,kjl->kil", R, self._obstacle_R)  # R^T R_k
        eto = (self._obstacle_t - t) @ R  # R^T (t_k - t)
        c = eto + np.einsum("kij,kj->ki", eRo, self._centre)  # bounding-sphere centres in R_e
        # distance from each capsule's axis to each centre, less both radii: a lower bound of the distance
        w = c[None, :, :] - self._a[:, None, :]
        u = np.clip(np.einsum("nkj,nj->nk", w, self._ab) / self._ab2[:, None], 0.0, 1.0)
        gap = np.linalg.norm(w - u[:, :, None] * self._ab[:, None, :], axis=2)
        near = np.argwhere(gap - self._r[:, None] - self._radius[None, :] < reach).tolist()
        placed: set[int] = set()
        out = []
        for i, j in near:
            Mo = self._obstacle_M[j]
            if j not in placed:
                Mo.setTransform(eRo[j], eto[j])
                placed.add(j)
            query, Mc = self._queries[i][j], self._capsule_M[i]
            d = query.distance(Mc, Mo)
            if d < reach:
                w_ = query.witness(d, Mc, Mo)
                out.append(Pair(w_.distance, w_.point_a, w_.normal, j, i))
        return out

    def closest(self, oMe: pin.SE3) -> Pair | None:
        """The closest pair at ``oMe`` (None without obstacles)."""
        pairs = self.pairs(oMe)
        return min(pairs, key=lambda p: p.distance) if pairs else None
