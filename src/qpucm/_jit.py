"""Compiled kernels for the per-step numerics (Numba).

A control step evaluates a handful of 3x6 matrices: numpy's per-call overhead (about a
microsecond per operation on this project's reference machine) would then be the whole cost.
The few loops that run at every step (the path's nearest point, the alignment rows, the
projection hierarchy, the HQP's stacked problem) are therefore compiled with Numba: plain
Python over numpy arrays, typed and compiled on first use and cached on disk (``__pycache__``),
so only the very first run of a fresh install pays the compilation (a few seconds).

Set ``NUMBA_DISABLE_JIT=1`` to run them as ordinary Python (slow, for debugging).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

import numba

from ._array import Array

F = TypeVar("F", bound=Callable[..., Any])


def kernel(function: F) -> F:
    """Compile ``function`` in nopython mode, cached on disk."""
    return numba.njit(cache=True, nogil=True)(function)  # type: ignore[return-value]


@kernel
def dot3(a: Any, b: Any) -> float:
    """``a . b`` of two 3-vectors in compiled code, where ``np.dot`` is a BLAS call (tens of ns at this
    size, a hundred times the product's cost)."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


#: A 3-vector as a tuple, inside compiled code: no allocation (a small array costs tens of ns to make).
#: The helpers below take arrays or tuples alike.
Triple = tuple[float, float, float]
#: What those helpers take: a numpy 3-vector or a :data:`Triple`.
Vector3 = Array | Triple


@kernel
def cross3(a: Any, b: Any) -> Triple:
    """``a x b`` as a tuple."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@kernel
def sub3(a: Any, b: Any) -> Triple:
    """``a - b`` as a tuple."""
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@kernel
def scaled3(a: Any, s: float) -> Triple:
    """``s a`` as a tuple."""
    return (s * a[0], s * a[1], s * a[2])


@kernel
def divided3(a: Any, s: float) -> Triple:
    """``a / s`` as a tuple."""
    return (a[0] / s, a[1] / s, a[2] / s)
