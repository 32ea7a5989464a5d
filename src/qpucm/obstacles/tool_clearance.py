"""The distances from the tool's body to the obstacles, and their rates per unit twist.

The one computation behind the ``clearance`` task, the trajectory's clearance column and the
scenario checks at load: each capsule of the :class:`~qpucm.geometry.tool_body.ToolBody` against
each obstacle, through coal (:func:`~qpucm.obstacles.witness`). A cheap lower bound of each pair's
distance skips the pairs farther apart than the reach asked for: the larger of a bounding-sphere test
and the pair's last coal distance less how far the tool has moved since (each point of a capsule moves
by at most ``||t - t0|| + ||R - R0|| |p|``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import coal
import numpy as np
import pinocchio as pin

from .._array import Array
from .._jit import dot3, kernel
from ..geometry.tool_body import ToolBody
from .distance import PairDistance, toward_a, transform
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
        """``d distance / dt = row @ v_e`` (6,) for the twist ``v_e = [v, omega]`` in R_e (see :func:`twist_rows`)."""
        return twist_rows(self.point[None, :], self.normal[None, :])[0]


class Near(NamedTuple):
    """The pairs closer than a reach, as arrays (m pairs): what the clearance task reads every step.

    Attributes:
        distance: (m,) [m]; points, normals: (m, 3), the tool's closest points and the unit normals, in R_e;
        obstacle, segment: (m,) the obstacle's and the capsule's indices.
    """

    distance: Array
    points: Array
    normals: Array
    obstacle: np.ndarray
    segment: np.ndarray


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
        # what near() calls per pair, looked up once: (distance, raw_side, capsule's pose, obstacle's pose)
        self._calls = [
            [(q.distance, q.raw_side, self._capsule_M[i], self._obstacle_M[j]) for j, q in enumerate(row)]
            for i, row in enumerate(self._queries)
        ]
        segs = body.segments
        self._a = np.array([s.a for s in segs])
        self._ab = np.array([s.b - s.a for s in segs])
        self._ab2 = np.einsum("ij,ij->i", self._ab, self._ab)
        self._r = np.array([s.radius for s in segs])
        # the farthest point of each capsule from O_e [m], and each pair's last coal distance [m] with the
        # pose of R_e it was measured at (-inf: none yet)
        self._extent = np.array([max(np.linalg.norm(s.a), np.linalg.norm(s.b)) + s.radius for s in segs])
        count = (len(segs), len(self.obstacles))
        self._last_d = np.full(count, -math.inf)
        self._last_R = np.zeros((*count, 3, 3))
        self._last_t = np.zeros((*count, 3))
        # what candidates() writes, made once: the obstacles in R_e, the pairs and their lower bounds
        self._eRo, self._eto = np.empty((len(self.obstacles), 3, 3)), np.empty((len(self.obstacles), 3))
        # each obstacle's coal pose from its rows of those buffers (views made once: half the cost of a setTransform)
        self._place = [(M.setTransform, self._eRo[j], self._eto[j]) for j, M in enumerate(self._obstacle_M)]
        self._pairs, self._lower = np.empty((count[0] * count[1], 2), dtype=np.int64), np.empty(count[0] * count[1])
        self._H = np.eye(4)  # the pose of R_e candidates() last read

    def near(self, oMe: pin.SE3, reach: float = math.inf) -> Near:
        """The pairs closer than ``reach`` [m] at the pose ``oMe`` (all with ``inf``)."""
        if not self.obstacles:
            return _NO_PAIR
        candidate, _ = self._candidates(oMe, reach)
        measured = np.empty(len(candidate))
        d, points, towards = [], [], []
        calls = self._calls
        for m, (i, j) in enumerate(candidate.tolist()):
            distance, raw_side, Mc, Mo = calls[i][j]
            measured[m] = dm = distance(Mc, Mo)
            if dm < reach:
                dm, point, toward_b = raw_side(dm, Mc, Mo)
                d.append(dm)
                points.append(point)
                towards.append(toward_b)
        if not d:
            remember(self._last_d, self._last_R, self._last_t, candidate, measured, self._H)
            return _NO_PAIR
        normals, segment, obstacle = np.array(towards), np.empty(len(d), np.int64), np.empty(len(d), np.int64)
        _settled(
            self._last_d, self._last_R, self._last_t, candidate, measured, self._H, reach, normals, segment, obstacle
        )
        return Near(np.array(d), np.array(points), normals, obstacle, segment)

    def _candidates(self, oMe: pin.SE3, reach: float) -> tuple[np.ndarray, Array]:
        """The (capsule, obstacle) pairs whose distance may be below ``reach`` and those lower bounds [m],
        with each obstacle placed in R_e for coal (views of buffers the next call overwrites)."""
        eRo, eto = self._eRo, self._eto
        self._H = H = oMe.homogeneous
        m = candidates(
            H, self._obstacle_R, self._obstacle_t, self._centre, self._radius, self._a, self._ab, self._ab2,
            self._r, self._extent, self._last_d, self._last_R, self._last_t, reach, eRo, eto, self._pairs, self._lower,
        )  # fmt: skip
        candidate = self._pairs[:m]
        place = self._place
        for j in set(candidate[:, 1].tolist()):
            set_transform, R, t = place[j]
            set_transform(R, t)
        return candidate, self._lower[:m]

    def pairs(self, oMe: pin.SE3, reach: float = math.inf) -> list[Pair]:
        """:meth:`near` as one :class:`Pair` per pair."""
        n = self.near(oMe, reach)
        return [
            Pair(float(d), p, u, int(j), int(i))
            for d, p, u, j, i in zip(n.distance, n.points, n.normals, n.obstacle, n.segment, strict=True)
        ]

    def closest(self, oMe: pin.SE3) -> Pair | None:
        """The closest pair at ``oMe`` (None without obstacles): the pairs in the order of their lower bounds,
        until the next bound is no less than the least distance found (so the minimum is exact)."""
        if not self.obstacles:
            return None
        candidate, lower = self._candidates(oMe, math.inf)
        order = np.argsort(lower, kind="stable")
        best, at = math.inf, -1
        measured = np.full(len(candidate), math.nan)
        for m in order.tolist():
            if lower[m] >= best:
                break
            i, j = candidate[m].tolist()
            measured[m] = d = self._queries[i][j].distance(self._capsule_M[i], self._obstacle_M[j])
            if d < best or at < 0:
                best, at = d, m
        done = ~np.isnan(measured)
        remember(self._last_d, self._last_R, self._last_t, candidate[done], measured[done], self._H)
        i, j = candidate[at].tolist()  # its query still holds the result of that distance
        d, point, normal = self._queries[i][j].first_side(best, self._capsule_M[i], self._obstacle_M[j])
        return Pair(d, point, normal, j, i)


_NO_PAIR = Near(np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, int), np.zeros(0, int))


@kernel
def candidates(
    H: Array,
    obstacle_R: Array,
    obstacle_t: Array,
    centre: Array,
    radius: Array,
    a: Array,
    ab: Array,
    ab2: Array,
    r: Array,
    extent: Array,
    last_d: Array,
    last_R: Array,
    last_t: Array,
    reach: float,
    eRo: Array,
    eto: Array,
    near: np.ndarray,
    lower: Array,
) -> int:
    """Writes the obstacles' poses in R_e (``R^T R_k`` to ``eRo``, ``R^T (t_k - t)`` to ``eto``, for the end
    effector at ``H = (R, t)``, 4 x 4 homogeneous), the (capsule, obstacle) pairs that may be closer than ``reach``
    [m] (to ``near[:m]``) and those lower bounds of their distances (to ``lower[:m]``); returns ``m``.

    Two lower bounds, the larger counts: the distance from a capsule's axis (``a + u ab``, ``u`` in [0, 1]) to
    an obstacle's bounding-sphere centre less both radii; and the pair's last coal distance ``last_d`` less how
    far a point of the capsule (at most ``extent`` from O_e) has moved since, with R_e then at
    ``(last_R, last_t)``: ``||t - last_t|| + ||R - last_R||_F extent``."""
    k, n = obstacle_t.shape[0], a.shape[0]
    m = 0
    for j in range(k):
        for p in range(3):
            eto[j, p] = (
                (obstacle_t[j, 0] - H[0, 3]) * H[0, p]
                + (obstacle_t[j, 1] - H[1, 3]) * H[1, p]
                + (obstacle_t[j, 2] - H[2, 3]) * H[2, p]
            )
            for q in range(3):
                eRo[j, p, q] = (
                    H[0, p] * obstacle_R[j, 0, q] + H[1, p] * obstacle_R[j, 1, q] + H[2, p] * obstacle_R[j, 2, q]
                )
        # the sphere's centre in R_e
        c0 = eto[j, 0] + dot3(eRo[j, 0], centre[j])
        c1 = eto[j, 1] + dot3(eRo[j, 1], centre[j])
        c2 = eto[j, 2] + dot3(eRo[j, 2], centre[j])
        for i in range(n):
            w0, w1, w2 = c0 - a[i, 0], c1 - a[i, 1], c2 - a[i, 2]
            u = min(max((w0 * ab[i, 0] + w1 * ab[i, 1] + w2 * ab[i, 2]) / ab2[i], 0.0), 1.0)
            g0, g1, g2 = w0 - u * ab[i, 0], w1 - u * ab[i, 1], w2 - u * ab[i, 2]
            bound = math.sqrt(g0 * g0 + g1 * g1 + g2 * g2) - r[i] - radius[j]
            if last_d[i, j] > bound:
                t0, t1, t2 = H[0, 3] - last_t[i, j, 0], H[1, 3] - last_t[i, j, 1], H[2, 3] - last_t[i, j, 2]
                dt = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
                dR = 0.0
                for p in range(3):
                    for q in range(3):
                        dR += (H[p, q] - last_R[i, j, p, q]) ** 2
                bound = max(bound, last_d[i, j] - dt - math.sqrt(dR) * extent[i])
            if bound < reach:
                near[m, 0], near[m, 1] = i, j
                lower[m] = bound
                m += 1
    return m


@kernel
def remember(last_d: Array, last_R: Array, last_t: Array, pairs: np.ndarray, d: Array, H: Array) -> None:
    """Each pair's coal distance ``d`` [m] with the pose ``H`` (4 x 4 homogeneous) of R_e it was measured at,
    for the lower bounds of :func:`candidates`."""
    for m in range(pairs.shape[0]):
        i, j = pairs[m, 0], pairs[m, 1]
        last_d[i, j] = d[m]
        for p in range(3):
            last_t[i, j, p] = H[p, 3]
            for q in range(3):
                last_R[i, j, p, q] = H[p, q]


@kernel
def _settled(
    last_d: Array,
    last_R: Array,
    last_t: Array,
    candidate: np.ndarray,
    measured: Array,
    H: Array,
    reach: float,
    normals: Array,
    segment: np.ndarray,
    obstacle: np.ndarray,
) -> None:
    """After a step's coal queries (one call): :func:`remember` the ``measured`` candidates; the indices of those
    kept (closer than ``reach``) to ``segment`` and ``obstacle``; their normals, from coal's (shape b toward shape
    a, not unit) to unit ones from b toward a, in place (:func:`toward_a`)."""
    remember(last_d, last_R, last_t, candidate, measured, H)
    k = 0
    for m in range(candidate.shape[0]):
        if measured[m] < reach:
            segment[k], obstacle[k] = candidate[m, 0], candidate[m, 1]
            normals[k, 0], normals[k, 1], normals[k, 2] = toward_a(normals[k, 0], normals[k, 1], normals[k, 2])
            k += 1


@kernel
def twist_rows(points: Array, normals: Array) -> Array:
    """The rates of distances per unit twist ``v_e = [v, omega]`` (R_e): row ``i`` is ``[n_i, p_i x n_i]``,
    the velocity ``v + omega x p_i`` of the tool's closest point ``p_i`` along the unit normal ``n_i``
    (the derivative of the distance between two convex shapes under a rigid motion of one)."""
    out = np.empty((points.shape[0], 6))
    for i in range(points.shape[0]):
        p, n = points[i], normals[i]
        out[i, 0], out[i, 1], out[i, 2] = n[0], n[1], n[2]
        out[i, 3] = p[1] * n[2] - p[2] * n[1]
        out[i, 4] = p[2] * n[0] - p[0] * n[2]
        out[i, 5] = p[0] * n[1] - p[1] * n[0]
    return out
