"""Compiled kernels for the per-step numerics (Numba).

A control step evaluates a handful of 3x6 matrices: numpy's per-call overhead (about a
microsecond per operation on this project's reference machine) would then be the whole cost.
The few loops that run at every step (the path's nearest point, the alignment rows, the
projection hierarchy, the HQP's stacked problem) are therefore compiled with Numba: plain
Python over numpy arrays, typed and compiled on first use and cached on disk (``__pycache__``),
so only the very first run of a fresh install pays the compilation (a few seconds).

Numba checks a cached kernel against its own source file only, so a kernel that calls one of another module
would keep running the old callee after an edit there (numba's documented limit). Here every kernel's cache is
checked against the whole package's sources instead (:func:`package_stamp`): an edit anywhere recompiles them all.

Set ``NUMBA_DISABLE_JIT=1`` to run them as ordinary Python (slow, for debugging).
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Callable
from typing import Any, TypeVar

import numba
from numba.core import caching

from ._array import Array

F = TypeVar("F", bound=Callable[..., Any])

PACKAGE_DIR = os.path.dirname(os.path.abspath(__file__))


def package_stamp(root: str = PACKAGE_DIR) -> bytes:
    """The SHA-256 of every Python source under ``root`` (relative path and content; 5 ms for this package)."""
    digest = hashlib.sha256()
    for folder, subfolders, files in os.walk(root):
        subfolders[:] = sorted(d for d in subfolders if d != "__pycache__")
        for name in sorted(f for f in files if f.endswith(".py")):
            path = os.path.join(folder, name)
            digest.update(os.path.relpath(path, root).encode())
            with open(path, "rb") as f:
                digest.update(f.read())
    return digest.digest()


_STAMP = package_stamp()


class _PackageStamped:
    """A numba cache locator for this package's kernels whose source stamp is :data:`_STAMP`."""

    def get_source_stamp(self) -> bytes:
        return _STAMP

    @classmethod
    def from_function(cls, py_func: Callable[..., Any], py_file: str) -> Any:
        if not os.path.abspath(py_file).startswith(PACKAGE_DIR + os.sep):
            return None  # another package's function: numba's own locators
        return super().from_function(py_func, py_file)  # type: ignore[misc]


def _numba_class(name: str) -> Any:
    """A class of ``numba.core.caching`` by its name (numba 0.68), or with the underscore older versions gave it."""
    return getattr(caching, name, None) or getattr(caching, f"_{name}", None)


# numba's locators in its order (a NUMBA_CACHE_DIR, else __pycache__, else the user's cache), package-stamped,
# tried before numba's own (which stay, unstamped, if a numba lacks one of them)
_BASES = [_numba_class(n) for n in ("UserProvidedCacheLocator", "InTreeCacheLocator", "UserWideCacheLocator")]
_CACHE_IMPL = _numba_class("CacheImpl")
if _CACHE_IMPL is not None and all(_BASES):
    _CACHE_IMPL._locator_classes[:0] = [
        type(f"PackageStamped{base.__name__.lstrip('_')}", (_PackageStamped, base), {}) for base in _BASES
    ]


def kernel(function: F) -> F:
    """Compile ``function`` in nopython mode, cached on disk (checked against the package's sources)."""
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
