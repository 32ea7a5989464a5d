"""A reachability map's target region, in the incision frame R_r: a plane patch or a box, cut into cells.

Each cell is one target point, at the cell's centre. An axis of extent ``E`` at resolution ``h``
has ``ceil(E / h)`` cells (so a cell is at most ``h`` wide); or its number of cells is given.
The cells are counted without building anything, so a resolution that would give 10^12 cells
costs nothing until :meth:`Region.points` is called (the spec refuses more than
:data:`MAX_CELLS` before that). SI units (m).

Grid order: the first axis fastest (``u`` of a plane, ``x`` of a box); the grid's arrays have the
shape ``(n_v, n_u)`` (rows along ``v``, as an image) or ``(n_z, n_y, n_x)``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from .._array import Array
from .._validate import vector
from ..errors import InvalidArgumentError

__all__ = ["MAX_CELLS", "BoxRegion", "PlaneRegion", "Region", "cells_for"]

#: Most cells a map may have unless told otherwise (``max_cases``, ``qpucm reach --max-cases``).
MAX_CELLS = 10**6
#: Cosine above which two plane axes count as not orthogonal.
_ORTHOGONAL = 1e-6


def cells_for(
    extents: Sequence[float], resolution: float | Sequence[float], argument: str = "resolution"
) -> tuple[int, ...]:
    """Cells per axis of ``extents`` [m] at ``resolution`` (a cell size [m], one or one per axis):
    ``ceil(extent / size)``, at least 1 (exact integers, however many)."""
    sizes = [resolution] * len(extents) if isinstance(resolution, int | float) else list(resolution)
    if len(sizes) != len(extents):
        raise InvalidArgumentError(argument, f"one cell size or {len(extents)}", resolution)
    out = []
    for extent, h in zip(extents, sizes, strict=True):
        if isinstance(h, bool) or not isinstance(h, int | float) or not math.isfinite(h) or h <= 0:
            raise InvalidArgumentError(argument, "cell sizes > 0", resolution)
        ratio = extent / h
        if not math.isfinite(ratio):
            raise InvalidArgumentError(argument, f"a cell size not vanishingly small beside the extent {extent:g}", h)
        out.append(max(1, math.ceil(ratio * (1.0 - 1e-12))))  # 1e-12: 10 / 0.1 is 100 cells, not 101
    return tuple(out)


def _range(name: str, value: Sequence[float]) -> tuple[float, float]:
    r = vector(name, value, 2)
    if not r[0] < r[1]:
        raise InvalidArgumentError(name, "a range [low, high] with low < high (an empty range has no cell)", value)
    return float(r[0]), float(r[1])


def _cells(value: object, n: int) -> tuple[int, ...]:
    if not (isinstance(value, tuple | list) and len(value) == n):
        raise InvalidArgumentError("cells", f"{n} integers >= 1 (cells per axis)", value)
    if not all(isinstance(c, int | np.integer) and not isinstance(c, bool) and c >= 1 for c in value):
        raise InvalidArgumentError("cells", f"{n} integers >= 1 (cells per axis)", value)
    return tuple(int(c) for c in value)


@dataclass(frozen=True, eq=False)
class Region:
    """Cells on ``len(ranges)`` axes: the points ``origin + sum_i c_i directions[i]``, ``c_i`` at the
    centres of ``cells[i]`` equal cells of ``ranges[i]`` [m]. Build a :class:`PlaneRegion` or a :class:`BoxRegion`."""

    kind: ClassVar[str] = ""
    #: The axes' names, first (fastest) first.
    names: ClassVar[tuple[str, ...]] = ()
    origin: Array = field(init=False)
    directions: Array = field(init=False)  # (k, 3) unit vectors in R_r
    ranges: tuple[tuple[float, float], ...] = field(init=False)
    cells: tuple[int, ...] = field(init=False)

    def _set(self, origin: Array, directions: Array, ranges: Sequence[tuple[float, float]], cells: object,
             resolution: object) -> None:  # fmt: skip
        object.__setattr__(self, "origin", origin)
        object.__setattr__(self, "directions", directions)
        object.__setattr__(self, "ranges", tuple(ranges))
        if (cells is None) == (resolution is None):
            raise InvalidArgumentError("resolution", "either a resolution (a cell size) or cells, not both", resolution)
        if cells is None:
            counts = cells_for(self.extents, resolution)  # type: ignore[arg-type]
        else:
            counts = _cells(cells, len(ranges))
        object.__setattr__(self, "cells", counts)

    @property
    def extents(self) -> tuple[float, ...]:
        """Each axis's extent [m]."""
        return tuple(hi - lo for lo, hi in self.ranges)

    @property
    def count(self) -> int:
        """Number of cells (exact)."""
        return math.prod(self.cells)

    @property
    def shape(self) -> tuple[int, ...]:
        """The grid's array shape: the last axis first (``(n_v, n_u)``, ``(n_z, n_y, n_x)``)."""
        return self.cells[::-1]

    @property
    def cell_size(self) -> tuple[float, ...]:
        """Each axis's cell size [m]."""
        return tuple(e / n for e, n in zip(self.extents, self.cells, strict=True))

    @property
    def cell_area(self) -> float:
        """The area of a cell of the first two axes [m^2] (a plane's cell; a box slice's)."""
        return self.cell_size[0] * self.cell_size[1]

    def centres(self) -> tuple[Array, ...]:
        """The cell centres along each axis [m] (coordinates along its direction)."""
        return tuple(
            lo + (np.arange(n) + 0.5) * (hi - lo) / n for (lo, hi), n in zip(self.ranges, self.cells, strict=True)
        )

    def edges(self) -> tuple[Array, ...]:
        """The cell edges along each axis [m] (``n + 1`` each)."""
        return tuple(np.linspace(lo, hi, n + 1) for (lo, hi), n in zip(self.ranges, self.cells, strict=True))

    def indices(self) -> Array:
        """Each cell's index per axis, (count, k), in grid order (the first axis fastest)."""
        grids = np.meshgrid(*[np.arange(n) for n in self.cells[::-1]], indexing="ij")
        return np.column_stack([g.ravel() for g in grids[::-1]])

    def points(self) -> Array:
        """The cells' centres in R_r, (count, 3) [m], in grid order."""
        centres = self.centres()
        idx = self.indices()
        coords = np.column_stack([centres[i][idx[:, i]] for i in range(len(centres))])
        return self.origin + coords @ self.directions

    def coordinates(self, points: Array) -> Array:
        """Points of R_r (n, 3) [m] as coordinates along the region's axes (n, k) (a plane: their
        projection on it)."""
        return (np.asarray(points, dtype=float) - self.origin) @ self.directions.T

    def describe(self) -> dict[str, Any]:
        """The region in mm, as JSON."""
        return {
            "kind": self.kind,
            "origin_mm": (1e3 * self.origin).tolist(),
            "axes": {n: d.tolist() for n, d in zip(self.names, self.directions, strict=True)},
            "ranges_mm": [[1e3 * lo, 1e3 * hi] for lo, hi in self.ranges],
            "cells": list(self.cells),
        }


@dataclass(frozen=True, eq=False, init=False)
class PlaneRegion(Region):
    """A rectangle of the plane through ``origin`` spanned by ``u`` and ``v`` (directions in R_r,
    orthogonal; normalised here): the points ``origin + a u + b v``, ``a`` in ``u_range`` and ``b``
    in ``v_range`` [m]. ``resolution``: a cell size [m] (or ``(du, dv)``); or ``cells = (n_u, n_v)``.
    """

    kind: ClassVar[str] = "plane"
    names: ClassVar[tuple[str, ...]] = ("u", "v")

    def __init__(
        self,
        origin: Sequence[float] | Array,
        u: Sequence[float] | Array,
        v: Sequence[float] | Array,
        u_range: Sequence[float],
        v_range: Sequence[float],
        resolution: float | Sequence[float] | None = None,
        cells: Sequence[int] | None = None,
    ) -> None:
        axes = []
        for name, d in (("u", u), ("v", v)):
            a = vector(name, d, 3)
            norm = float(np.linalg.norm(a))
            if norm <= 1e-12:
                raise InvalidArgumentError(name, "a direction (a non-zero vector)", d)
            axes.append(a / norm)
        if abs(float(axes[0] @ axes[1])) > _ORTHOGONAL:
            raise InvalidArgumentError("v", "a direction orthogonal to u", v)
        ranges = (_range("u_range", u_range), _range("v_range", v_range))
        self._set(vector("origin", origin, 3), np.array(axes), ranges, cells, resolution)

    @property
    def normal(self) -> Array:
        """The plane's unit normal ``u x v``."""
        return np.cross(self.directions[0], self.directions[1])


@dataclass(frozen=True, eq=False, init=False)
class BoxRegion(Region):
    """The box ``[low, high]`` of R_r (axis-aligned in R_r) [m]. ``resolution``: a cell size [m]
    (or one per axis); or ``cells = (n_x, n_y, n_z)``."""

    kind: ClassVar[str] = "box"
    names: ClassVar[tuple[str, ...]] = ("x", "y", "z")

    def __init__(
        self,
        low: Sequence[float] | Array,
        high: Sequence[float] | Array,
        resolution: float | Sequence[float] | None = None,
        cells: Sequence[int] | None = None,
    ) -> None:
        lo, hi = vector("low", low, 3), vector("high", high, 3)
        for i, axis in enumerate("xyz"):
            if not lo[i] < hi[i]:
                raise InvalidArgumentError("high", f"a corner with high.{axis} > low.{axis} = {lo[i]:g} m", high)
        ranges = [(float(a), float(b)) for a, b in zip(lo, hi, strict=True)]
        self._set(np.zeros(3), np.eye(3), ranges, cells, resolution)

    @property
    def cell_volume(self) -> float:
        """A cell's volume [m^3]."""
        return math.prod(self.cell_size)
