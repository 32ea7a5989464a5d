"""Input validation at the library boundary.

Each helper normalises its input (``np.asarray``, float conversion) and raises
:class:`~qpucm.errors.InvalidArgumentError` naming the argument and the
expected range before any computation is done.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from ._jit import kernel
from .errors import InvalidArgumentError

#: A native float64 array's dtype is this very object (``is`` is cheaper than ``==``; any other dtype takes
#: the converting path).
_FLOAT64 = np.dtype(np.float64)

#: Most vertices a path may have (a budget on memory and on the tracker's work).
MAX_POINTS = 10**6
#: Largest coordinate of a path vertex [m]: a surgical path stays within 1 km of its frame's origin.
MAX_COORDINATE = 1e3
# the metric prefix "milli" of a unit, for the hint of a value that reads as one (1.5 m/s: meant mm/s?)
_MILLI = {"m/s": "mm/s", "m": "mm", "s": "ms"}


def finite_float(name: str, value: object) -> float:
    """Return ``value`` as a finite float."""
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError, OverflowError):  # OverflowError: an int of hundreds of digits
        raise InvalidArgumentError(name, "a finite real number", value) from None
    if not math.isfinite(x):
        raise InvalidArgumentError(name, "a finite real number", value)
    return x


def positive(name: str, value: object) -> float:
    """Return ``value`` as a float > 0."""
    x = finite_float(name, value)
    if x <= 0.0:
        raise InvalidArgumentError(name, "a finite number > 0", value)
    return x


def non_negative(name: str, value: object) -> float:
    """Return ``value`` as a float >= 0."""
    x = finite_float(name, value)
    if x < 0.0:
        raise InvalidArgumentError(name, "a finite number >= 0", value)
    return x


def negative(name: str, value: object) -> float:
    """Return ``value`` as a float < 0."""
    x = finite_float(name, value)
    if x >= 0.0:
        raise InvalidArgumentError(name, "a finite number < 0", value)
    return x


def within(name: str, value: float, low: float | None, high: float | None, unit: str, what: str) -> float:
    """Return ``value`` (a float, already checked finite and signed) if ``low <= value <= high``.

    Otherwise the error states the range in ``unit`` and, when the value reads as one in the
    milli-unit (1.5 m/s meant as mm/s) or in degrees (a value in rad), says so.
    """
    if (low is None or value >= low) and (high is None or value <= high):
        return value
    bounds = range_text(low, high, unit)
    hint = ""
    milli = _MILLI.get(unit)
    fits = [(low is None or x >= low) and (high is None or x <= high) for x in (value * 1e-3, math.radians(value))]
    if milli is not None and fits[0]:
        hint = f" (is {value:g} in {milli}? that is {value * 1e-3:g} {unit})"
    elif unit.startswith("rad") and fits[1]:
        deg = unit.replace("rad", "deg")
        hint = f" (is {value:g} in {deg}? that is {math.radians(value):.4g} {unit})"
    raise InvalidArgumentError(name, f"{what} {bounds}{hint}", value)


def range_text(low: float | None, high: float | None, unit: str, scale: float = 1.0) -> str:
    """``in [low, high] unit``, ``>= low unit`` or ``<= high unit``, the bounds divided by ``scale``."""
    if low is not None and high is not None:
        text = f"in [{low / scale:g}, {high / scale:g}]"
    elif low is not None:
        text = f">= {low / scale:g}"
    else:
        text = f"<= {high / scale:g}" if high is not None else "any value"
    return f"{text} {unit}" if unit else text


def power_text(n: int) -> str:
    """``10^6`` for a power of ten, else the number."""
    k = round(math.log10(n)) if n > 0 else 0
    return f"10^{k}" if 10**k == n else str(n)


def vector(name: str, value: ArrayLike, size: int) -> NDArray[np.float64]:
    """Return ``value`` as a finite float array of shape ``(size,)`` (a copy)."""
    if type(value) is np.ndarray and value.dtype is _FLOAT64 and value.shape == (size,) and all_finite(value):
        return value.copy()  # the common case (a joint configuration at every step), without a conversion
    try:
        a = np.array(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise InvalidArgumentError(name, f"a finite array of shape ({size},)", value) from None
    if a.shape != (size,) or not all_finite(a):
        raise InvalidArgumentError(name, f"a finite array of shape ({size},)", value)
    return a


def all_finite(a: NDArray[np.float64]) -> bool:
    """True if no entry of ``a`` is NaN or infinite (the sum of finite entries is finite, or the
    entries are checked one by one: a sum can overflow)."""
    if a.size > 64:
        total = float(a.sum())
    else:  # small: cheaper in plain floats
        total = sum(a.tolist() if a.ndim == 1 else a.ravel().tolist())
    return math.isfinite(total) or bool(np.isfinite(a).all())


def points(name: str, value: ArrayLike, min_distinct: int = 2) -> NDArray[np.float64]:
    """Return ``value`` as a finite ``(N, 3)`` array with >= ``min_distinct`` distinct points."""
    if isinstance(value, np.ndarray | list | tuple) and len(value) > MAX_POINTS:
        raise InvalidArgumentError(name, f"at most {power_text(MAX_POINTS)} points", f"{len(value)} points")
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise InvalidArgumentError(name, "a finite (N, 3) array of points", value) from None
    if a.ndim != 2 or a.shape[1] != 3 or not np.all(np.isfinite(a)):
        raise InvalidArgumentError(name, "a finite (N, 3) array of points", value)
    if len(a) > MAX_POINTS:
        raise InvalidArgumentError(name, f"at most {power_text(MAX_POINTS)} points", f"{len(a)} points")
    if a.size and np.abs(a).max() > MAX_COORDINATE:
        raise InvalidArgumentError(name, f"points within {MAX_COORDINATE:g} m of the origin", value)
    if len(np.unique(a.round(12), axis=0)) < min_distinct:
        raise InvalidArgumentError(name, f"at least {min_distinct} distinct points", value)
    return a


def pose(name: str, value: object) -> pin.SE3:
    """Return ``value`` as a ``pinocchio.SE3`` with a finite, proper rotation (a copy)."""
    if isinstance(value, pin.SE3):
        M = value
    else:
        try:
            H = np.array(value, dtype=float)
        except (TypeError, ValueError):
            raise InvalidArgumentError(name, "a pinocchio.SE3 or a 4x4 homogeneous matrix", value) from None
        if H.shape != (4, 4):
            raise InvalidArgumentError(name, "a pinocchio.SE3 or a 4x4 homogeneous matrix", value)
        M = pin.SE3(H)
    if not _proper_pose(M.homogeneous):
        if not all_finite(M.homogeneous):
            raise InvalidArgumentError(name, "a pose with finite entries (no NaN or inf)", value)
        raise InvalidArgumentError(name, "a pose whose rotation is orthonormal with det +1", value)
    return M.copy()


@kernel
def _proper_pose(H: NDArray[np.float64]) -> bool:
    """For a homogeneous matrix ``H`` (4 x 4): finite entries, ``R^T R = I`` within 1e-6 entry by entry,
    and ``det R > 0`` (compiled: it runs at every control step)."""
    for i in range(3):
        for j in range(4):
            if not np.isfinite(H[i, j]):
                return False
    R = H[:3, :3]
    for i in range(3):
        for j in range(i, 3):
            dot = R[0, i] * R[0, j] + R[1, i] * R[1, j] + R[2, i] * R[2, j]
            if abs(dot - (1.0 if i == j else 0.0)) > 1e-6:
                return False
    det = (
        R[0, 0] * (R[1, 1] * R[2, 2] - R[1, 2] * R[2, 1])
        - R[0, 1] * (R[1, 0] * R[2, 2] - R[1, 2] * R[2, 0])
        + R[0, 2] * (R[1, 0] * R[2, 1] - R[1, 1] * R[2, 0])
    )
    return det > 0.0


def choice(name: str, value: object, valid: tuple[str, ...]) -> str:
    """Return ``value`` if it is one of ``valid``."""
    from .errors import UnknownNameError

    if not isinstance(value, str) or value not in valid:
        raise UnknownNameError(name, value, list(valid))
    return value
