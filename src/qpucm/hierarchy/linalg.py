"""Rank-revealing, selectively damped pseudo-inverse."""

from __future__ import annotations

import math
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
    """A level's regularised inverse ``A^#`` (n x m) and what was done to get it.

    ``sigma``: the smallest kept singular value, or the Gram matrix ``A A^T`` it is
    computed from on first use of :attr:`sigma_min` (the fast path needs no SVD).
    """

    matrix: Array
    sigma: float | Array
    rank: int
    damping: float
    adaptive: bool

    @property
    def sigma_min(self) -> float:
        """The smallest kept singular value of ``A``."""
        return smallest_singular_value(self.sigma)


def smallest_singular_value(sigma: float | Array) -> float:
    """``sigma`` itself, or the smallest singular value of ``A`` from its Gram matrix ``A A^T``."""
    if isinstance(sigma, float):
        return sigma
    return math.sqrt(max(float(np.linalg.eigvalsh(sigma)[0]), 0.0))


def damped_pinv(A: Array, damping: Damping, fixed: float = 0.0) -> Inverse:
    """``A^# = V diag(s / (s^2 + mu^2)) U^T`` over the kept singular values of ``A``.

    ``mu^2 = fixed^2 + mu_adaptive^2``; ``mu_adaptive`` is as described in :class:`Damping`.
    A zero or empty ``A`` gives a zero inverse.
    """
    m, n = A.shape
    if m == 0:
        return Inverse(np.zeros((n, 0)), math.inf, 0, fixed, False)
    if m <= 3:
        fast = _well_conditioned_pinv(A, damping, fixed)
        if fast is not None:
            return fast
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


#: The fast path of :func:`damped_pinv` is taken only when ``cond(A A^T) <= 1 / GRAM_RCOND``:
#: solving with the Gram matrix then loses at most ``eps / GRAM_RCOND`` (about 2e-10) relative.
GRAM_RCOND = 1e-6


def _well_conditioned_pinv(A: Array, damping: Damping, fixed: float) -> Inverse | None:
    """:func:`damped_pinv` of a short ``A`` (m <= 3 rows) far from singular, without an SVD.

    When ``A A^T - tau I`` is positive definite (a Cholesky factorisation succeeds) with
    ``tau = max(threshold^2, GRAM_RCOND trace(A A^T))``, every singular value is above the
    adaptive threshold and within ``1 / rcond`` of the largest: nothing is dropped or damped
    adaptively, and ``A^# = A^T (A A^T + fixed^2 I)^-1``. Otherwise returns None (the caller
    takes the SVD). The Gram matrix (at most 3x3) is factorised in plain floats, unrolled:
    cheaper than any LAPACK call at this size.
    """
    G = A @ A.T
    g = G.tolist()
    m = len(g)
    trace = sum(g[i][i] for i in range(m))
    tau = max(damping.threshold * damping.threshold, GRAM_RCOND * trace, damping.rcond**2 * trace)
    if _cholesky_inverse(g, -tau) is None:
        return None
    inverse = _cholesky_inverse(g, fixed * fixed)
    if inverse is None:  # cannot happen once the shifted one succeeded; stay on the safe side
        return None
    return Inverse(A.T @ np.array(inverse), G, m, fixed, False)


def _cholesky_inverse(g: list[list[float]], shift: float) -> list[list[float]] | None:
    """``(g + shift I)^-1`` for a symmetric ``g`` of size 1 to 3, None unless positive definite.

    Through the Cholesky factor ``L`` (``g + shift I = L L^T``): ``L^-T L^-1``.
    """
    m = len(g)
    a00 = g[0][0] + shift
    if not a00 > 0.0:
        return None
    if m == 1:
        return [[1.0 / a00]]
    l00 = math.sqrt(a00)
    l10 = g[1][0] / l00
    d1 = g[1][1] + shift - l10 * l10
    if not d1 > 0.0:
        return None
    l11 = math.sqrt(d1)
    i00, i11 = 1.0 / l00, 1.0 / l11
    i10 = -l10 * i00 * i11
    if m == 2:
        m01 = i10 * i11
        return [[i00 * i00 + i10 * i10, m01], [m01, i11 * i11]]
    l20 = g[2][0] / l00
    l21 = (g[2][1] - l20 * l10) / l11
    d2 = g[2][2] + shift - l20 * l20 - l21 * l21
    if not d2 > 0.0:
        return None
    i22 = 1.0 / math.sqrt(d2)
    i21 = -l21 * i11 * i22
    i20 = -(l20 * i00 + l21 * i10) * i22
    m01 = i10 * i11 + i20 * i21
    m02 = i20 * i22
    m12 = i21 * i22
    return [
        [i00 * i00 + i10 * i10 + i20 * i20, m01, m02],
        [m01, i11 * i11 + i21 * i21, m12],
        [m02, m12, i22 * i22],
    ]
