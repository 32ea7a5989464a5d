"""The rows of the incision tasks, compiled: the alignment (eq 13 with errata 1 and 2, and its two
well-posed rows) and the rate of ``||d_rcm||`` (the UCM wall). Read by :mod:`.incision_state`,
:class:`~qpucm.RCMTask`, :class:`~qpucm.UCMTask` and :class:`~qpucm.UCMWallTask`."""

from __future__ import annotations

import numpy as np

from .._array import Array
from .._jit import dot3, kernel
from ..geometry.incision import COINCIDENT


@kernel
def _cross(a: Array, b: Array) -> Array:
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


@kernel
def _alignment_rows(
    u: Array, up: Array, r: Array, k: Array, kappa: Array, r_norm: float, p_norm: float, den: float, basis: Array
) -> Array:
    """Rows ``b^T L_ercm`` in closed form.

    With ``A = -(I, -[V_er]x)`` and ``V_er = ||V_er|| u_er``, ``L_uer = (-(I - u_er u_er^T) / ||V_er||, [u_er]x)``
    and ``k_t^T A = (-k_t, k_t x V_er)``; writing ``L_uet' = w (k_t^T A) / (1 - d . kappa)`` (``w`` times the
    projection's rate, :func:`projection_rate_row`)
    (``w = (k_t - (u_et'.k_t) u_et') / ||V_et'||``, or ``kappa / 2`` at ``O_e``), row ``b`` of
    ``[u_et']x L_uer - [u_er]x L_uet'`` is, with ``c = b x u_et'`` and ``g = b . (u_er x w) / (1 - d . kappa)``::

        ( -(c - (c . u_er) u_er) / ||V_er|| + g k_t ,   c x u_er - g k_t x V_er )
    """
    if p_norm < COINCIDENT:
        w = 0.5 * kappa
    else:
        w = (k - dot3(up, k) * up) / p_norm
    uw = _cross(u, w)
    s_rate = projection_rate_row(k, r, den)  # g k_t and -g k_t x V_er are -(b . u_er x w) s_rate
    rows = np.zeros((basis.shape[0], 6))
    for i in range(basis.shape[0]):
        b = basis[i]
        c = _cross(b, up)
        gb = dot3(b, uw)
        rows[i, :3] = -(c - dot3(c, u) * u) / r_norm - gb * s_rate[:3]
        rows[i, 3:] = _cross(c, u) - gb * s_rate[3:]
    return rows


@kernel
def projection_rate_row(k: Array, r: Array, den: float) -> Array:
    """``ds/dt`` per unit twist in R_e (6,): the rate of the arc length ``s`` of the incision's projection on the
    tool's centre line, ``(-k_t, k_t x V_er) / (1 - d_rcm . kappa)`` (``k_t`` the tangent there, ``r`` = ``V_er``,
    ``den`` the clamped ``1 - d_rcm . kappa``). The projection keeps ``(V_er - p(s)) . k_t(s) = 0``; its
    derivative with ``d V_er/dt = A v_e`` (``A = -(I, -[V_er]x)``, erratum 1) and ``dk_t/ds = kappa`` gives
    ``s_dot = k_t^T A v_e / (1 - d_rcm . kappa)`` (eqs 17/39, errata 1, 2 and 7)."""
    kr = _cross(k, r)
    out = np.empty(6)
    out[0], out[1], out[2] = -k[0] / den, -k[1] / den, -k[2] / den
    out[3], out[4], out[5] = kr[0] / den, kr[1] / den, kr[2] / den
    return out


@kernel
def _reduced_record(
    u: Array, up: Array, r: Array, k: Array, kappa: Array, r_norm: float, p_norm: float, den: float
) -> tuple[Array, Array]:
    """The two meaningful rows of the alignment (docs/design.md, numerical pitfalls):
    ``(B^T L_ercm, B^T e_rcm)`` with ``B = (b1, b2 = u x b1)`` normal to ``u_er``; ``b1`` is the
    coordinate axis least aligned with ``u_er``, made normal to it (as :func:`orthonormal_complement`).

    ``e_rcm`` is normal to ``u_er`` by construction, and its rate along ``u_er`` is
    ``-e_rcm . d u_er/dt``: second order, the tiny third singular value. Rows in ``B`` keep all of
    ``e_rcm`` and drop it."""
    i = int(np.argmin(np.abs(u)))
    b1 = -u[i] * u
    b1[i] += 1.0
    b1 /= np.sqrt(dot3(b1, b1))
    basis = np.empty((2, 3))
    basis[0] = b1
    basis[1] = _cross(u, b1)
    e = _cross(up, u)
    return _alignment_rows(u, up, r, k, kappa, r_norm, p_norm, den, basis), np.array([dot3(b1, e), dot3(basis[1], e)])


@kernel
def _distance_row(d: Array, d_norm: float, r: Array, out: Array) -> None:
    """Writes ``n^T A`` (6,) to ``out``: the rate of ``||d_rcm||`` per unit twist in R_e, with
    ``n = d_rcm / ||d_rcm||`` and ``A = -(I, -[V_er]x)`` (zero on the centre line, where the norm
    is not differentiable)."""
    if d_norm < COINCIDENT:
        out[:] = 0.0
        return
    n = d / d_norm
    out[0], out[1], out[2] = -n[0], -n[1], -n[2]
    out[3], out[4], out[5] = n[1] * r[2] - n[2] * r[1], n[2] * r[0] - n[0] * r[2], n[0] * r[1] - n[1] * r[0]
