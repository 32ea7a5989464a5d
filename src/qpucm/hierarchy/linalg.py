"""Rank-revealing, selectively damped pseudo-inverse."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Damping:
    """How a level's pseudo-inverse is regularised.

    Attributes:
        rcond: singular values below ``rcond * sigma_max`` are dropped (numerical rank), and
            so are those below ``atol`` (a level with nothing left to act on).
        atol: absolute floor of the kept singular values.
        threshold: the adaptive damping switches on when the smallest kept singular
            value ``sigma_min`` falls below this (absolute, in the units of the rows).
        max_damping: adaptive damping ``mu = max_damping sqrt(1 - (sigma_min/threshold)^2)``
            below the threshold (0 above it), so the inverse stays continuous.
    """

    rcond: float = 1e-6
    atol: float = 1e-12
    threshold: float = 1e-3
    max_damping: float = 1e-3


@dataclass(frozen=True)
class Inverse:
    """A level's regularised inverse ``A^#`` (n x m) and what was done to get it."""

    matrix: Array
    sigma_min: float
    rank: int
    damping: float
    adaptive: bool


def damped_pinv(A: Array, damping: Damping, fixed: float = 0.0) -> Inverse:
    """``A^# = V diag(s / (s^2 + mu^2)) U^T`` over the kept singular values of ``A``.

    ``mu^2 = fixed^2 + mu_adaptive^2``; ``mu_adaptive`` is as described in :class:`Damping`.
    A zero or empty ``A`` gives a zero inverse.
    """
    m, n = A.shape
    if m == 0:
        return Inverse(np.zeros((n, 0)), np.inf, 0, fixed, False)
    U, s, Vt = np.linalg.svd(A, full_matrices=False)
    keep = s > max(damping.rcond * (s[0] if s.size else 0.0), damping.atol)
    k = int(np.count_nonzero(keep))
    if k == 0:
        return Inverse(np.zeros((n, m)), 0.0, 0, fixed, False)
    s_k = s[:k]
    sigma_min = float(s_k[-1])
    mu2 = fixed * fixed
    adaptive = sigma_min < damping.threshold
    if adaptive:
        mu2 += damping.max_damping**2 * (1.0 - (sigma_min / damping.threshold) ** 2)
    inv = (Vt[:k].T * (s_k / (s_k * s_k + mu2))) @ U[:, :k].T
    return Inverse(inv, sigma_min, k, float(np.sqrt(mu2)), adaptive)
