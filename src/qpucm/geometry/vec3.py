"""3-vectors as tuples of Python floats, for the few small products outside the compiled kernels.

At this size a numpy call costs about a microsecond whatever it computes, and ``np.cross`` tens
of them.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

Vec = tuple[float, float, float]


def of(a: NDArray[np.float64]) -> Vec:
    """A numpy 3-vector as a tuple of floats."""
    x, y, z = a.tolist()
    return (x, y, z)


def cross(a: Vec, b: Vec) -> Vec:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def scaled(a: Vec, s: float) -> Vec:
    return (a[0] * s, a[1] * s, a[2] * s)


def cross_array(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """``np.cross`` of two numpy 3-vectors, without its overhead."""
    return np.array(cross(of(a), of(b)))
