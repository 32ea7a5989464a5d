"""A path as a dense polyline in the incision frame R_r, parameterised by arc length."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from .._jit import kernel
from .._validate import MAX_POINTS, finite_float, pose, positive, power_text, vector
from .._validate import points as _points
from ..errors import InvalidArgumentError

_DUPLICATE_TOL = 1e-12  # [m] consecutive vertices closer than this are merged
_END_TOL = 1e-9  # [m] progress this close to the length counts as the end


def check_vertices(name: str, value: object, length: float, ds: float, what: str) -> float:
    """``length / ds`` (chords of a path ``length`` [m] long, at most ``ds`` [m] each) if that makes at
    most :data:`~qpucm._validate.MAX_POINTS` vertices; else an error naming the argument ``name``."""
    chords = length / ds if math.isfinite(length) else math.inf
    if not chords <= MAX_POINTS - 1:
        most = power_text(MAX_POINTS)
        expected = f"{what} of at most {most} vertices: a length <= {(MAX_POINTS - 1) * ds:g} m at ds = {ds:g} m"
        raise InvalidArgumentError(name, f"{expected} (this one: {length:.3g} m)", value)
    return chords


def _readonly(a: NDArray[np.float64]) -> NDArray[np.float64]:
    a.setflags(write=False)
    return a


class Path:
    """A polyline through ``points`` [m], in R_r, parameterised by arc length ``s`` [m].

    Consecutive duplicate vertices are removed. Between vertices the path is the straight
    chord, so ``tangent(s)`` is the direction of the chord that holds ``s``. ``tangents``
    (optional, one per vertex) are analytic unit tangents kept as ``vertex_tangents`` for
    callers that want them; the chords define the geometry. At most 10^6 vertices, each
    within 1 km of the origin.
    """

    def __init__(self, points: ArrayLike, tangents: ArrayLike | None = None) -> None:
        pts = _points("points", points)
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        keep = np.concatenate(([True], seg > _DUPLICATE_TOL))
        pts = pts[keep]
        if len(pts) < 2:
            raise InvalidArgumentError("points", "at least 2 distinct points", points)
        tan = None
        if tangents is not None:
            tan = np.array(tangents, dtype=float)
            if tan.shape != keep.shape + (3,) or not np.all(np.isfinite(tan)):
                raise InvalidArgumentError("tangents", "None or a finite (N, 3) array like points", tangents)
            norms = np.linalg.norm(tan, axis=1)
            if np.any(norms < 1e-12):
                raise InvalidArgumentError("tangents", "non-zero vectors", tangents)
            tan = _readonly((tan / norms[:, None])[keep])
        d = np.diff(pts, axis=0)
        self._lens = _readonly(np.linalg.norm(d, axis=1))
        self._dirs = _readonly(d / self._lens[:, None])
        self._arc = _readonly(np.concatenate(([0.0], np.cumsum(self._lens))))
        self._points = _readonly(pts)
        self._tangents = tan

    @property
    def points(self) -> NDArray[np.float64]:
        """Vertices (N, 3) [m], in R_r (read-only)."""
        return self._points

    @property
    def arc(self) -> NDArray[np.float64]:
        """Cumulative arc length (N,) at each vertex [m], starting at 0."""
        return self._arc

    @property
    def length(self) -> float:
        """Total arc length [m]."""
        return float(self._arc[-1])

    @property
    def start(self) -> NDArray[np.float64]:
        """First vertex (3,) [m], in R_r."""
        return self._points[0]

    @property
    def end(self) -> NDArray[np.float64]:
        """Last vertex (3,) [m], in R_r."""
        return self._points[-1]

    @property
    def vertex_tangents(self) -> NDArray[np.float64] | None:
        """Analytic unit tangents (N, 3) at the vertices if the constructor gave them, else None."""
        return self._tangents

    def _segment(self, s: float) -> int:
        i = int(np.searchsorted(self._arc, s, side="right")) - 1
        return min(max(i, 0), len(self._lens) - 1)

    def point(self, s: float) -> NDArray[np.float64]:
        """Point (3,) [m] in R_r at arc length ``s`` [m], clamped to [0, length]."""
        s = min(max(finite_float("s", s), 0.0), self.length)
        i = self._segment(s)
        return self._points[i] + (s - self._arc[i]) * self._dirs[i]

    def tangent(self, s: float) -> NDArray[np.float64]:
        """Unit tangent (3,) in R_r at arc length ``s`` [m]: the direction of its chord."""
        s = min(max(finite_float("s", s), 0.0), self.length)
        return self._dirs[self._segment(s)].copy()

    def transformed(self, M: pin.SE3) -> Path:
        """The path moved by ``M`` (each point ``p -> M.act(p)``), as a new Path."""
        M = pose("M", M)
        R, t = M.rotation, M.translation
        tan = None if self._tangents is None else self._tangents @ R.T
        return Path(self._points @ R.T + t, tan)

    def resampled(self, ds: float) -> Path:
        """The same polyline with extra vertices on each chord, at most ``ds`` [m] apart."""
        ds = positive("ds", ds)
        check_vertices("ds", ds, self.length + len(self._lens) * ds, ds, "a resampled path")
        n = np.maximum(np.ceil(self._lens / ds).astype(int), 1)
        seg = np.repeat(np.arange(len(n)), n)
        frac = (np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)) / np.repeat(n, n)
        pts = self._points[seg] + (frac * self._lens[seg])[:, None] * self._dirs[seg]
        return Path(np.vstack((pts, self._points[-1:])))

    def tracker(self, window: float = 2e-3) -> PathTracker:
        """A :class:`PathTracker` on this path, looking ``window`` [m] ahead of its progress."""
        return PathTracker(self, window)

    def __repr__(self) -> str:
        return f"{type(self).__name__}(vertices={len(self._points)}, length={self.length:.6g} m)"


class PathPoint(NamedTuple):
    """Projection of a point onto a path.

    Attributes:
        s: arc length of the projection [m].
        point: projected point (3,) [m], in R_r.
        tangent: unit tangent (3,) of the segment that holds it, in R_r.
        segment: index of that segment (vertex ``segment`` to ``segment + 1``).
        at_end: True when the projection reached the end of the path.
    """

    s: float
    point: NDArray[np.float64]
    tangent: NDArray[np.float64]
    segment: int
    at_end: bool


class PathTracker:
    """Projects a moving point (e.g. the tool tip, in R_r) onto a path, with monotone progress.

    Only the part of the path between the progress ``s`` and ``s + window`` [m] is searched;
    the nearest point wins, ties go to the furthest-along one, and progress never decreases.
    When the projection clamps at the end of a segment it is handed to the next segment (same
    point, the next segment's tangent), so a tip does not stall at a sharp corner.
    """

    def __init__(self, path: Path, window: float = 2e-3) -> None:
        if not isinstance(path, Path):
            raise InvalidArgumentError("path", "a qpucm.paths.Path", path)
        self.path = path
        self.window = positive("window", window)
        self._progress = np.zeros(1)  # s, in an array the compiled step updates in place
        self._cursor = np.zeros(2, dtype=np.int64)  # segments holding s and s + window (only move forward)

    def __copy__(self) -> PathTracker:
        other = PathTracker.__new__(PathTracker)
        other.path, other.window = self.path, self.window
        other._progress, other._cursor = self._progress.copy(), self._cursor.copy()
        return other

    @property
    def s(self) -> float:
        """Current progress along the path [m]."""
        return float(self._progress[0])

    def reset(self) -> None:
        """Put the progress back to the start of the path."""
        self._progress[0] = 0.0
        self._cursor[:] = 0

    def project(self, p: ArrayLike) -> PathPoint:
        """Project ``p`` (3,) [m], in R_r, onto the window ahead; advance and return the progress."""
        return self._project(vector("p", p, 3))

    def _project(self, q: NDArray[np.float64]) -> PathPoint:
        """:meth:`project` of a validated point."""
        path = self.path
        out = np.empty(8)
        track(q, path._points, path._dirs, path._lens, path._arc, self.window, self._progress, self._cursor, out)
        s, seg, at_end = out[0], int(out[1]), out[2] > 0.0
        return PathPoint(s=s, point=out[3:6], tangent=path._dirs[seg].copy(), segment=seg, at_end=at_end)


@kernel
def track(
    q: NDArray[np.float64],
    pts: NDArray[np.float64],
    dirs: NDArray[np.float64],
    lens: NDArray[np.float64],
    arc: NDArray[np.float64],
    window: float,
    progress: NDArray[np.float64],
    cursor: NDArray[np.int64],
    out: NDArray[np.float64],
) -> None:
    """:meth:`PathTracker.project` compiled. Updates ``progress[0]`` (s) and ``cursor`` (the
    segments holding s and s + window) in place; writes ``(s, segment, at_end, point)`` to ``out``.

    The nearest point of the window ``[s, s + window]`` wins (:func:`_nearest_in_window`); a
    projection clamped at a segment's end vertex is handed to the next segment (same point, the
    next tangent), so a tip does not stall at a sharp corner; progress never decreases.
    """
    nseg = lens.shape[0]
    length = arc[nseg]
    s0 = progress[0]
    s1 = min(s0 + window, length)
    i0 = cursor[0]
    while i0 < nseg - 1 and arc[i0 + 1] <= s0:
        i0 += 1
    i1 = max(cursor[1], i0)
    while i1 < nseg - 1 and arc[i1 + 1] <= s1:
        i1 += 1
    cursor[0], cursor[1] = i0, i1
    seg, u = _nearest_in_window(q, pts, dirs, lens, i0, i1 + 1, s0 - arc[i0], s1 - arc[i1])
    if u >= lens[seg] - _DUPLICATE_TOL:  # clamped at the segment's end vertex
        s = arc[seg + 1]
        point = pts[seg + 1].copy()
        if seg + 1 < nseg:
            seg += 1
    else:
        s = arc[seg] + u
        point = pts[seg] + u * dirs[seg]
    s = max(s, s0)
    progress[0] = s
    out[0], out[1], out[2] = s, seg, 1.0 if s >= length - _END_TOL else 0.0
    out[3:6] = point


@kernel
def _nearest_in_window(
    q: NDArray[np.float64],
    pts: NDArray[np.float64],
    dirs: NDArray[np.float64],
    lens: NDArray[np.float64],
    i0: int,
    i1: int,
    first_from: float,
    last_to: float,
) -> tuple[int, float]:
    """The segment of ``i0 .. i1 - 1`` nearest to ``q`` and the distance ``u`` along it of the
    nearest point; the first segment is searched from ``first_from`` on, the last one up to
    ``last_to`` (the window). Ties go to the furthest-along segment."""
    best, seg, u_best = np.inf, i0, 0.0
    for i in range(i0, i1):
        wx, wy, wz = q[0] - pts[i, 0], q[1] - pts[i, 1], q[2] - pts[i, 2]
        u = wx * dirs[i, 0] + wy * dirs[i, 1] + wz * dirs[i, 2]
        u = min(max(u, 0.0), lens[i])
        if i == i0:
            u = max(u, first_from)
        if i == i1 - 1:
            u = min(u, last_to)
        ex, ey, ez = wx - u * dirs[i, 0], wy - u * dirs[i, 1], wz - u * dirs[i, 2]
        dist = ex * ex + ey * ey + ez * ez
        if dist <= best:
            best, seg, u_best = dist, i, u
    return seg, u_best


__all__ = ["Path", "PathPoint", "PathTracker"]
