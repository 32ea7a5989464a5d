"""The rows of the incision tasks, compiled: the alignment (eq 13 with errata 1 and 2, and its two
well-posed rows) and the rate of ``||d_rcm||`` (the UCM wall). Read by :mod:`.incision_state`,
:class:`~qpucm.RCMTask`, :class:`~qpucm.UCMTask` and :class:`~qpucm.UCMWallTask`."""

from __future__ import annotations

import numpy as np

from .._array import Array
from .._jit import Triple, Vector3, cross3, divided3, dot3, kernel, scaled3, sub3
from ..geometry.incision import COINCIDENT


@kernel
def alignment_rows(
    u: Array, up: Array, r: Array, k: Array, kappa: Array, r_norm: float, p_norm: float, den: float, basis: Array
) -> Array:
    """Rows ``b^T L_ercm`` in closed form, one per row ``b`` of ``basis`` (:func:`_alignment_rows_into`)."""
    rows = np.empty((len(basis), 6))
    _alignment_rows_into(u, up, r, k, kappa, r_norm, p_norm, den, basis, rows)
    return rows


@kernel
def _alignment_rows_into(
    u: Vector3,
    up: Vector3,
    r: Vector3,
    k: Vector3,
    kappa: Vector3,
    r_norm: float,
    p_norm: float,
    den: float,
    basis: Array | tuple[Triple, ...],
    rows: Array,
) -> None:
    """Rows ``b^T L_ercm`` in closed form, written to ``rows`` (one per row ``b`` of ``basis``; the 3-vectors
    may be arrays or tuples).

    With ``A = -(I, -[V_er]x)`` and ``V_er = ||V_er|| u_er``, ``L_uer = (-(I - u_er u_er^T) / ||V_er||, [u_er]x)``
    and ``k_t^T A = (-k_t, k_t x V_er)``; writing ``L_uet' = w (k_t^T A) / (1 - d . kappa)`` (``w`` times the
    projection's rate, :func:`projection_rate_row`)
    (``w = (k_t - (u_et'.k_t) u_et') / ||V_et'||``, or ``kappa / 2`` at ``O_e``), row ``b`` of
    ``[u_et']x L_uer - [u_er]x L_uet'`` is, with ``c = b x u_et'`` and ``g = b . (u_er x w) / (1 - d . kappa)``::

        ( -(c - (c . u_er) u_er) / ||V_er|| + g k_t ,   c x u_er - g k_t x V_er )
    """
    if p_norm < COINCIDENT:
        w = scaled3(kappa, 0.5)
    else:
        w = divided3(sub3(k, scaled3(up, dot3(up, k))), p_norm)
    uw = cross3(u, w)
    s_rate = _projection_rate(k, r, den)  # g k_t and -g k_t x V_er are -(b . u_er x w) s_rate
    for i in range(len(basis)):
        b = basis[i]
        c = cross3(b, up)
        gb = dot3(b, uw)
        cu = dot3(c, u)
        cxu = cross3(c, u)
        for j in range(3):
            rows[i, j] = -(c[j] - cu * u[j]) / r_norm - gb * s_rate[j]
            rows[i, 3 + j] = cxu[j] - gb * s_rate[3 + j]


@kernel
def projection_rate_row(k: Array, r: Array, den: float) -> Array:
    """``ds/dt`` per unit twist in R_e (6,): the rate of the arc length ``s`` of the incision's projection on the
    tool's centre line, ``(-k_t, k_t x V_er) / (1 - d_rcm . kappa)`` (``k_t`` the tangent there, ``r`` = ``V_er``,
    ``den`` the clamped ``1 - d_rcm . kappa``). The projection keeps ``(V_er - p(s)) . k_t(s) = 0``; its
    derivative with ``d V_er/dt = A v_e`` (``A = -(I, -[V_er]x)``, erratum 1) and ``dk_t/ds = kappa`` gives
    ``s_dot = k_t^T A v_e / (1 - d_rcm . kappa)`` (eqs 17/39, errata 1, 2 and 7)."""
    return np.array(_projection_rate(k, r, den))


@kernel
def _projection_rate(k: Vector3, r: Vector3, den: float) -> tuple[float, float, float, float, float, float]:
    """:func:`projection_rate_row` as a tuple."""
    kr = cross3(k, r)
    return (-k[0] / den, -k[1] / den, -k[2] / den, kr[0] / den, kr[1] / den, kr[2] / den)


@kernel
def reduced_record(
    u: Vector3,
    up: Vector3,
    r: Vector3,
    k: Vector3,
    kappa: Vector3,
    r_norm: float,
    p_norm: float,
    den: float,
    rows: Array,
    e: Array,
) -> None:
    """The two meaningful rows of the alignment (docs/design.md, numerical pitfalls), written to
    ``rows`` (2 x 6) and ``e`` (2,): ``(B^T L_ercm, B^T e_rcm)`` with ``B = (b1, b2 = u x b1)`` normal to
    ``u_er``; ``b1`` is the coordinate axis least aligned with ``u_er``, made normal to it (as
    :func:`orthonormal_complement`).

    ``e_rcm`` is normal to ``u_er`` by construction, and its rate along ``u_er`` is
    ``-e_rcm . d u_er/dt``: second order, the tiny third singular value. Rows in ``B`` keep all of
    ``e_rcm`` and drop it."""
    i = 0  # the first least |u_i| (as np.argmin)
    if abs(u[1]) < abs(u[0]):
        i = 1
    if abs(u[2]) < abs(u[i]):
        i = 2
    a0, a1, a2 = scaled3(u, -u[i])
    if i == 0:
        a0 += 1.0
    elif i == 1:
        a1 += 1.0
    else:
        a2 += 1.0
    b1 = divided3((a0, a1, a2), np.sqrt(a0 * a0 + a1 * a1 + a2 * a2))
    b2 = cross3(u, b1)
    _alignment_rows_into(u, up, r, k, kappa, r_norm, p_norm, den, (b1, b2), rows)
    e_rcm = cross3(up, u)
    e[0], e[1] = dot3(b1, e_rcm), dot3(b2, e_rcm)


@kernel
def distance_row(d: Vector3, d_norm: float, r: Vector3, out: Array) -> None:
    """Writes ``n^T A`` (6,) to ``out``: the rate of ``||d_rcm||`` per unit twist in R_e, with
    ``n = d_rcm / ||d_rcm||`` and ``A = -(I, -[V_er]x)`` (zero on the centre line, where the norm
    is not differentiable)."""
    if d_norm < COINCIDENT:
        out[:] = 0.0
        return
    n = divided3(d, d_norm)
    out[0], out[1], out[2] = -n[0], -n[1], -n[2]
    out[3], out[4], out[5] = n[1] * r[2] - n[2] * r[1], n[2] * r[0] - n[0] * r[2], n[0] * r[1] - n[1] * r[0]
