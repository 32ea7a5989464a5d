"""3-vectors as tuples of Python floats, for the per-step geometry.

At this size a numpy call costs about a microsecond whatever it computes (and
``np.cross`` tens of them), so the geometry evaluated at every control step is
written with these plain-float helpers; the matrices a hierarchy solves are
built from them once, as numpy arrays.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

Vec = tuple[float, float, float]


def of(a: NDArray[np.float64]) -> Vec:
    """A numpy 3-vector as a tuple of floats."""
    x, y, z = a.tolist()
    return (x, y, z)


def dot(a: Vec, b: Vec) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross(a: Vec, b: Vec) -> Vec:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def norm(a: Vec) -> float:
    return math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


def sub(a: Vec, b: Vec) -> Vec:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def scaled(a: Vec, s: float) -> Vec:
    return (a[0] * s, a[1] * s, a[2] * s)


def axpy(s: float, a: Vec, b: Vec) -> Vec:
    """``s a + b``."""
    return (s * a[0] + b[0], s * a[1] + b[1], s * a[2] + b[2])


def cross_array(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """``np.cross`` of two numpy 3-vectors, without its overhead."""
    return np.array(cross(of(a), of(b)))


def complement(u: Vec) -> tuple[Vec, Vec]:
    """Two orthonormal vectors ``(b1, b2 = u x b1)`` spanning the plane normal to unit ``u``.

    ``b1`` is the coordinate axis least aligned with ``u``, made normal to it.
    """
    au = (abs(u[0]), abs(u[1]), abs(u[2]))
    i = au.index(min(au))
    a = (1.0 if i == 0 else 0.0, 1.0 if i == 1 else 0.0, 1.0 if i == 2 else 0.0)
    b1 = axpy(-u[i], u, a)
    b1 = scaled(b1, 1.0 / norm(b1))
    return b1, cross(u, b1)
