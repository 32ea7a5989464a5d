"""Rank-revealing, selectively damped pseudo-inverse."""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .._array import Array
from .._jit import kernel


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


class Inverse(NamedTuple):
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
    A = np.ascontiguousarray(A, dtype=float)
    inv, sigma_min, rank, mu, adaptive = damped_pinv_kernel(
        A, fixed, damping.rcond, damping.atol, damping.threshold, damping.max_damping
    )
    return Inverse(inv, sigma_min, rank, mu, adaptive)


@kernel
def jacobi_svd(A: Array) -> tuple[Array, Array, Array]:
    """``(B, U, s)`` with ``A = U diag(s) W^T``, ``B = A^T U = W diag(s)`` (n x m), ``U`` (m x m) orthogonal.

    One-sided (Hestenes) Jacobi on ``A^T``: plane rotations ``B <- B R`` until the columns of
    ``B`` are orthogonal; ``s`` are their norms (not sorted). As accurate as LAPACK's SVD
    (relative accuracy of the small singular values) and, at a task level's sizes, much
    cheaper to call.
    """
    m, n = A.shape
    B = A.T.copy()
    U = np.eye(m)
    for _sweep in range(60):
        rotated = False
        for p in range(m - 1):
            for q in range(p + 1, m):
                alpha = beta = gamma = 0.0
                for i in range(n):
                    alpha += B[i, p] * B[i, p]
                    beta += B[i, q] * B[i, q]
                    gamma += B[i, p] * B[i, q]
                if gamma == 0.0 or abs(gamma) <= 1e-15 * np.sqrt(alpha * beta):
                    continue
                rotated = True
                zeta = (beta - alpha) / (2.0 * gamma)
                t = (1.0 if zeta >= 0.0 else -1.0) / (abs(zeta) + np.sqrt(1.0 + zeta * zeta))
                c = 1.0 / np.sqrt(1.0 + t * t)
                sn = c * t
                for i in range(n):
                    bp, bq = B[i, p], B[i, q]
                    B[i, p], B[i, q] = c * bp - sn * bq, sn * bp + c * bq
                for i in range(m):
                    up, uq = U[i, p], U[i, q]
                    U[i, p], U[i, q] = c * up - sn * uq, sn * up + c * uq
        if not rotated:
            break
    s = np.zeros(m)
    for j in range(m):
        acc = 0.0
        for i in range(n):
            acc += B[i, j] * B[i, j]
        s[j] = np.sqrt(acc)
    return B, U, s


@kernel
def damped_pinv_kernel(
    A: Array, fixed: float, rcond: float, atol: float, threshold: float, max_damping: float
) -> tuple[Array, float, int, float, bool]:
    """:func:`damped_pinv` compiled: ``(A^#, sigma_min, rank, mu, adaptive)``."""
    inv, _, sigma_min, rank, mu, adaptive, _ = damped_pinv_pair(A, fixed, rcond, atol, threshold, max_damping, False)
    return inv, sigma_min, rank, mu, adaptive


@kernel
def damped_pinv_pair(
    A: Array, fixed: float, rcond: float, atol: float, threshold: float, max_damping: float, strict: bool
) -> tuple[Array, Array, float, int, float, bool, float]:
    """``(A^#, A^#_keep, sigma_min, rank, mu, adaptive, dropped)``: :func:`damped_pinv_kernel` and, from the
    same SVD, the inverse that gives the null space left below (``A^#_keep A`` is taken out of it): with
    the fixed damping alone, or undamped if ``strict`` (the same array as ``A^#`` where that is the same);
    and the largest singular value left out of the rank (0 if none).

    With :func:`jacobi_svd` (``A = U S W^T``, ``B = W S``):
    ``A^# = W diag(s / (s^2 + mu^2)) U^T = B diag(1 / (s^2 + mu^2)) U^T`` over the kept ``s``.
    """
    m, n = A.shape
    if m == 0:
        none = np.zeros((n, 0))
        return none, none, np.inf, 0, fixed, False, 0.0
    B, U, s = jacobi_svd(A)
    floor = max(rcond * s.max(), atol)
    k = 0
    sigma_min = np.inf
    dropped = 0.0
    for j in range(m):
        if s[j] > floor:
            k += 1
            sigma_min = min(sigma_min, s[j])
        else:
            dropped = max(dropped, s[j])
    if k == 0:
        zero = np.zeros((n, m))
        return zero, zero, 0.0, 0, fixed, False, dropped
    mu2 = fixed * fixed
    mu2_keep = 0.0 if strict else mu2
    adaptive = sigma_min < threshold
    if adaptive:
        mu2 += max_damping * max_damping * (1.0 - (sigma_min / threshold) ** 2)
    inv = _svd_inverse(B, U, s, floor, mu2)
    keep = inv if mu2_keep == mu2 else _svd_inverse(B, U, s, floor, mu2_keep)
    return inv, keep, sigma_min, k, np.sqrt(mu2), adaptive, dropped


@kernel
def _svd_inverse(B: Array, U: Array, s: Array, floor: float, mu2: float) -> Array:
    """``B diag(1 / (s^2 + mu2)) U^T`` over the singular values above ``floor``."""
    n, m = B.shape
    inv = np.zeros((n, m))
    for j in range(m):
        if s[j] > floor:
            c = 1.0 / (s[j] * s[j] + mu2)
            for a in range(n):
                ba = B[a, j] * c
                for b in range(m):
                    inv[a, b] += ba * U[b, j]
    return inv


@kernel
def matmul(A: Array, B: Array) -> Array:
    """``A @ B`` by loops: at a task level's sizes cheaper than a BLAS call from compiled code."""
    m, k = A.shape
    n = B.shape[1]
    C = np.zeros((m, n))
    for i in range(m):
        for p in range(k):
            a = A[i, p]
            if a != 0.0:
                for j in range(n):
                    C[i, j] += a * B[p, j]
    return C


@kernel
def matvec(A: Array, x: Array) -> Array:
    """``A @ x`` by loops (see :func:`matmul`)."""
    m, k = A.shape
    y = np.zeros(m)
    for i in range(m):
        acc = 0.0
        for p in range(k):
            acc += A[i, p] * x[p]
        y[i] = acc
    return y


@kernel
def add_correction(v: Array, inv: Array, J: Array, x: Array) -> None:
    """``v += inv (x - J v)`` in place, summed as :func:`matvec` sums (one temporary instead of three)."""
    m, n = J.shape
    r = np.empty(m)
    for i in range(m):
        acc = 0.0
        for p in range(n):
            acc += J[i, p] * v[p]
        r[i] = x[i] - acc
    for a in range(inv.shape[0]):
        acc = 0.0
        for i in range(m):
            acc += inv[a, i] * r[i]
        v[a] += acc


@kernel
def subtract_product(P: Array, A: Array, B: Array) -> None:
    """``P -= A @ B`` in place, each entry of the product summed as :func:`matmul` sums it."""
    m, k = A.shape
    n = B.shape[1]
    row = np.empty(n)
    for i in range(m):
        row[:] = 0.0
        for p in range(k):
            a = A[i, p]
            if a != 0.0:
                for j in range(n):
                    row[j] += a * B[p, j]
        for j in range(n):
            P[i, j] -= row[j]
