"""Paths one after another."""

from __future__ import annotations

import numpy as np

from .._validate import MAX_POINTS, power_text
from ..errors import InvalidArgumentError
from .path import Path

_MEET_TOL = 1e-9  # [m] an end and a start closer than this meet


def concat(*paths: Path, join: bool = True) -> Path:
    """One Path [m], in R_r, following ``paths`` in order.

    Where a path does not start at the previous one's end, a straight travel segment joins
    them if ``join``; otherwise InvalidArgumentError is raised. Vertex tangents are kept only
    if every path has them. At most 10^6 vertices in all.
    """
    if not paths or not all(isinstance(p, Path) for p in paths):
        raise InvalidArgumentError("paths", "one or more qpucm.paths.Path", paths)
    total = sum(len(p.points) for p in paths)
    if total > MAX_POINTS:
        raise InvalidArgumentError("paths", f"paths of at most {power_text(MAX_POINTS)} vertices in all", total)
    keep_tangents = all(p.vertex_tangents is not None for p in paths)
    pts, tans = [], []
    for i, p in enumerate(paths):
        first = 0
        if i > 0 and np.linalg.norm(p.start - paths[i - 1].end) <= _MEET_TOL:
            first = 1  # they meet: drop the repeated vertex
        elif i > 0 and not join:
            raise InvalidArgumentError(
                "paths", f"consecutive paths that meet (path {i - 1} ends where path {i} starts)", paths
            )
        pts.append(p.points[first:])
        if keep_tangents:
            tans.append(p.vertex_tangents[first:])  # type: ignore[index]
    return Path(np.vstack(pts), np.vstack(tans) if keep_tangents else None)
