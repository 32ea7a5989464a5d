"""The tool's body for collision checks: a chain of capsules along its centre line, in R_e.

The body is the tube of diameter ``diameter(s)`` about the centre line (a straight tool tapering
linearly from its base at ``O_e`` to its tip, a curved or spline tool of one diameter). It is
split into capsules whose chords stay within ``tolerance`` of the centre line and whose radius
varies by at most ``tolerance`` along each; each capsule's radius is the largest of the tube's
over its span plus its chord error, so the chain holds the tube (conservative by at most
``2 * tolerance``). A straight tool of one diameter is one capsule.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import coal
import numpy as np
import pinocchio as pin

from .._array import Array
from .._validate import positive
from ..errors import InvalidArgumentError
from .straight_tool import StraightTool
from .tool import Tool

#: The paper's tools (sec. 7): the straight one 2.4 mm at its base tapering to 0.5 mm at its tip,
#: the curved one 1 mm [m].
STRAIGHT_DIAMETERS = (2.4e-3, 0.5e-3)
CURVED_DIAMETER = 1e-3
#: Largest chord and radius error of the chain [m].
TOLERANCE = 5e-5
#: Most capsules a tool body may have (a budget: each is checked against each obstacle every step).
MAX_CAPSULES = 256
_SAMPLES = 2000


def paper_diameters(tool: Tool) -> tuple[float, float]:
    """The paper's diameters ``(base, tip)`` [m] for ``tool``: straight 2.4 -> 0.5 mm, else 1 mm."""
    return STRAIGHT_DIAMETERS if isinstance(tool, StraightTool) else (CURVED_DIAMETER, CURVED_DIAMETER)


class Segment(NamedTuple):
    """One capsule of the body: its axis from ``a`` to ``b`` (R_e, [m]) and its ``radius`` [m]."""

    a: Array
    b: Array
    radius: float


_CACHE: dict[tuple[int, tuple[float, float] | None], tuple[Tool, ToolBody]] = {}
#: Most bodies kept by :meth:`ToolBody.of`.
MAX_CACHED = 64


class ToolBody:
    """The capsules of ``tool``'s body (in R_e).

    Args:
        tool: the tool.
        diameters: ``(base, tip)`` [m], the tube's diameter at ``O_e`` and at the tip, linear in
            between; default :func:`paper_diameters`.
        tolerance: the largest chord and radius error [m].

    Attributes:
        segments: the capsules' axes and radii.
        geometries: the coal capsules (each along the z of its own frame).
        placements: each capsule's frame in R_e.
    """

    def __init__(self, tool: Tool, diameters: tuple[float, float] | None = None, tolerance: float = TOLERANCE) -> None:
        if not isinstance(tool, Tool):
            raise InvalidArgumentError("tool", "a qpucm Tool", tool)
        base, tip = paper_diameters(tool) if diameters is None else diameters
        self.diameters = (positive("tool_diameter[0] (base)", base), positive("tool_diameter[1] (tip)", tip))
        if max(self.diameters) > 0.05:
            raise InvalidArgumentError("tool_diameter", "diameters of at most 50 mm [m]", self.diameters)
        self.tool = tool
        self.tolerance = positive("tolerance", tolerance)
        self.segments = tuple(_segments(tool, self.diameters, self.tolerance))
        self.geometries: list[coal.Capsule] = []
        self.placements: list[pin.SE3] = []
        for seg in self.segments:
            length = float(np.linalg.norm(seg.b - seg.a))
            R = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), (seg.b - seg.a) / length).matrix()
            self.placements.append(pin.SE3(R, 0.5 * (seg.a + seg.b)))
            self.geometries.append(coal.Capsule(seg.radius, length))
        #: each capsule's bounding sphere: centres (n, 3) in R_e and radii (n,) [m]
        self.centres = np.array([0.5 * (s.a + s.b) for s in self.segments])
        self.radii = np.array([0.5 * float(np.linalg.norm(s.b - s.a)) + s.radius for s in self.segments])

    @classmethod
    def of(cls, tool: Tool, diameters: tuple[float, float] | None = None) -> ToolBody:
        """The body of ``tool`` at the default tolerance, built once per tool object and diameters (a
        scenario's ``replace`` keeps its tool: its body is not split again)."""
        key = (id(tool), None if diameters is None else (float(diameters[0]), float(diameters[1])))
        hit = _CACHE.get(key)
        if hit is not None and hit[0] is tool:
            return hit[1]
        body = cls(tool, diameters)
        if len(_CACHE) >= MAX_CACHED:
            _CACHE.pop(next(iter(_CACHE)))
        _CACHE[key] = (tool, body)
        return body

    def __len__(self) -> int:
        return len(self.segments)

    def radius_at(self, s: float) -> float:
        """The tube's radius [m] at arc length ``s`` [m] (clipped to the tool)."""
        u = min(max(s / self.tool.length, 0.0), 1.0)
        return 0.5 * ((1.0 - u) * self.diameters[0] + u * self.diameters[1])

    def __repr__(self) -> str:
        d = ", ".join(f"{1e3 * x:g}" for x in self.diameters)
        return f"ToolBody({self.tool!r}, diameters_mm=({d}), capsules={len(self)})"


def _segments(tool: Tool, diameters: tuple[float, float], tol: float) -> list[Segment]:
    """Greedy split of the centre line: each capsule as long as its chord and radius errors allow."""
    s = np.linspace(0.0, tool.length, _SAMPLES + 1)
    p = np.array([tool.point(x) for x in s])
    r = 0.5 * (diameters[0] + (diameters[1] - diameters[0]) * s / tool.length)
    out: list[Segment] = []
    i = 0
    while i < _SAMPLES:
        # the farthest end j that fits: by doubling the span, then halving the interval (every span kept
        # is checked, so a chain is valid whatever the curve; this finds the longest for an arc or a line)
        good, step = i + 1, 1
        while good + step <= _SAMPLES and _fits(p, r, i, good + step, tol):
            good, step = good + step, 2 * step
        bad = min(good + step, _SAMPLES + 1)
        while bad - good > 1:
            mid = (good + bad) // 2
            if _fits(p, r, i, mid, tol):
                good = mid
            else:
                bad = mid
        j = good
        out.append(Segment(p[i], p[j], float(np.max(r[i : j + 1]) + _chord_error(p, i, j))))
        if len(out) > MAX_CAPSULES:
            raise InvalidArgumentError(
                "tool", f"a tool whose body needs at most {MAX_CAPSULES} capsules at {1e3 * tol:g} mm", tool
            )
        i = j
    return out


def _chord_error(p: Array, i: int, j: int) -> float:
    a, b = p[i], p[j]
    u = (b - a) / max(float(np.linalg.norm(b - a)), 1e-300)
    d = p[i : j + 1] - a
    return float(np.max(np.linalg.norm(d - np.outer(d @ u, u), axis=1)))


def _fits(p: Array, r: Array, i: int, j: int, tol: float) -> bool:
    return bool(np.ptp(r[i : j + 1]) <= tol and _chord_error(p, i, j) <= tol and math.isfinite(r[j]))
