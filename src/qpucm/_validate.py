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

from .errors import InvalidArgumentError


def finite_float(name: str, value: object) -> float:
    """Return ``value`` as a finite float."""
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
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


def vector(name: str, value: ArrayLike, size: int) -> NDArray[np.float64]:
    """Return ``value`` as a finite float array of shape ``(size,)``."""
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
    return math.isfinite(float(a.sum())) or bool(np.isfinite(a).all())


def points(name: str, value: ArrayLike, min_distinct: int = 2) -> NDArray[np.float64]:
    """Return ``value`` as a finite ``(N, 3)`` array with >= ``min_distinct`` distinct points."""
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidArgumentError(name, "a finite (N, 3) array of points", value) from None
    if a.ndim != 2 or a.shape[1] != 3 or not np.all(np.isfinite(a)):
        raise InvalidArgumentError(name, "a finite (N, 3) array of points", value)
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
    # in plain floats: this check runs at every control step
    (a, b, c), (d, e, f), (g, h, i) = M.rotation.tolist()
    x, y, z = M.translation.tolist()
    if not math.isfinite(a + b + c + d + e + f + g + h + i + x + y + z):
        raise InvalidArgumentError(name, "a pose with finite entries (no NaN or inf)", value)
    gram = (  # R^T R - I, entry by entry (columns (a d g), (b e h), (c f i))
        a * a + d * d + g * g - 1.0,
        b * b + e * e + h * h - 1.0,
        c * c + f * f + i * i - 1.0,
        a * b + d * e + g * h,
        a * c + d * f + g * i,
        b * c + e * f + h * i,
    )
    det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    if max(abs(v) for v in gram) > 1e-6 or det < 0.0:
        raise InvalidArgumentError(name, "a pose whose rotation is orthonormal with det +1", value)
    return M.copy()


def choice(name: str, value: object, valid: tuple[str, ...]) -> str:
    """Return ``value`` if it is one of ``valid``."""
    from .errors import UnknownNameError

    if not isinstance(value, str) or value not in valid:
        raise UnknownNameError(name, value, list(valid))
    return value
