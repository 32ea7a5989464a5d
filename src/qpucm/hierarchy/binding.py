"""The hierarchy's closed form where a level's inequality rows bind: those rows held as equality rows.

The ``hqp`` backend's closed form (:func:`~qpucm.hierarchy.qp_daqp.closed_form_point`) is the QP's answer
where the hierarchy's point meets every inequality row. Where it crosses rows of one inequality-only level
(the tool's clearance, when the path leads into an obstacle), :func:`binding_point` holds those rows at the
bound they cross, as that level's equality rows, and solves the hierarchy again, holding the rows the new
point crosses too (at most :data:`MAX_ROUNDS` times). The point is the QP's answer when it meets every row
and the hard constraints and the next level's multipliers of the held rows are positive: releasing one
would not serve that level (its KKT conditions), so its every optimum lies on the face the rows hold, and
so do the levels below it. Anything else is left to the QP path.

The levels' dampings are then the hierarchy's with the held rows in it: a level that they leave near a
singularity (the tip's motion nearly along an obstacle's normal) is damped, as the projection backend
would damp it. Without them the QP met the last few micrometres per second of path error it could by spinning
the tool at the angular bound (docs/design.md, "The closed form where inequality rows bind").
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .._jit import kernel
from .hqp import ExplicitBounds, violation_kernel
from .linalg import Array
from .projection import hierarchy_kernel
from .qp_daqp import CLOSED_FORM_TOL, closed_form_holds, closed_form_point, row_basis

#: How many times the rows the new point crosses are added to those held.
MAX_ROUNDS = 4
#: The least multiplier of a held row, times the row's norm, relative to the next level's gradient.
MULTIPLIER_TOL = 1e-6
#: How far the next level's gradient may be from the held rows' span (relative): round-off.
STATIONARITY_TOL = 1e-6
#: How far (relative, as the closed form's test) the hierarchy's point may leave a held row and be put back
#: onto it: the levels below act on directions that the levels above leave only by round-off (singular values
#: of 1e-9 under an adaptive damping of 1e-3), which leaks 1e-8 to 3e-7 m/s into a held clearance row.
HELD_TOL = 1e-6


def binding_point(
    Js: tuple[Array, ...],
    ts: tuple[Array, ...],
    fixed: tuple[float, ...],
    Gl: Array,
    lower: Array,
    upper: Array,
    ends: NDArray[np.int64],
    hard: ExplicitBounds,
    damping: tuple[float, float, float, float],
    info: Array,
    x: Array,
) -> tuple[bool, bool]:
    """``(holds, adaptive)`` as :func:`~qpucm.hierarchy.qp_daqp.closed_form_point`, which wrote ``x`` and did
    not hold: the point with the crossed rows held (see the module docstring), written to ``x`` and ``info``
    (level ``l``'s inequality rows are ``Gl[ends[l]:ends[l + 1]]`` between ``lower`` and ``upper``)."""
    if violation_kernel(x, *hard) > CLOSED_FORM_TOL:
        return False, False  # a hard constraint binds: the QP's affair
    sides = np.zeros(Gl.shape[0])  # +1: held at its lower bound, -1: at its upper one
    level = -1
    for _ in range(MAX_ROUNDS):
        level = _crossed(x, Gl, lower, upper, ends, level, sides)
        if level < 0 or not _holdable(Js, fixed, ends, level):
            return False, False
        held = np.flatnonzero(sides)
        Jh = np.ascontiguousarray(Gl[held])
        th = np.where(sides[held] > 0.0, lower[held], upper[held])
        Js_h, ts_h = (*Js[:level], Jh, *Js[level + 1 :]), (*ts[:level], th, *ts[level + 1 :])
        holds, adaptive = closed_form_point(Js_h, ts_h, fixed, Gl, lower, upper, hard, damping, info, x)
        if not holds and _restored(x, Jh, th):  # the levels below leaked into the held rows: back onto them
            holds = closed_form_holds(x, info, Gl, lower, upper, hard)
        if holds:
            return _next_level_keeps_them(Js_h, ts_h, fixed, level, sides[held], damping), adaptive
    return False, False


def _holdable(Js: tuple[Array, ...], fixed: tuple[float, ...], ends: NDArray[np.int64], level: int) -> bool:
    """Whether ``level``'s rows can be held: it has no equality rows and no fixed damping, and the next level
    has equality rows and no inequality rows (the multipliers are read from it)."""
    return (
        Js[level].shape[0] == 0
        and fixed[level] == 0.0
        and level + 1 < len(Js)
        and Js[level + 1].shape[0] > 0
        and ends[level + 2] == ends[level + 1]
    )


def _next_level_keeps_them(
    Js: tuple[Array, ...],
    ts: tuple[Array, ...],
    fixed: tuple[float, ...],
    level: int,
    sides: Array,
    damping: tuple[float, float, float, float],
) -> bool:
    """Whether the level after ``level`` (whose equality rows ``Js[level]`` are the held ones) has positive
    multipliers for every held row, at its own point (the hierarchy down to it)."""
    n = Js[level].shape[1]
    head = level + 2
    v, info = np.zeros(n), np.empty((head, 5))
    hierarchy_kernel(Js[:head], ts[:head], fixed[:head], True, True, True, *damping, v, info)
    above = row_basis(np.zeros((0, n)), Js[:level]) if level else np.zeros((0, n))
    return _multipliers_positive(above, Js[level], sides, Js[level + 1], ts[level + 1], info[level + 1, 2], v)


@kernel
def _crossed(x: Array, Gl: Array, lower: Array, upper: Array, ends: NDArray[np.int64], level: int, sides: Array) -> int:
    """Marks in ``sides`` the rows ``x`` crosses (beyond :data:`CLOSED_FORM_TOL`, as the closed form's test) that
    are not held yet: +1 below ``lower``, -1 above ``upper``. Returns their level, the same as ``level`` if that
    is not -1; -1 if there are none, or they are in more than one level."""
    found = -1
    levels = ends.shape[0] - 1
    for lv in range(levels):
        for i in range(ends[lv], ends[lv + 1]):
            if sides[i] != 0.0:
                continue
            g = 0.0
            for j in range(x.shape[0]):
                g += Gl[i, j] * x[j]
            side = 0.0
            if g < lower[i] and (lower[i] - g) / (1.0 + abs(lower[i])) > CLOSED_FORM_TOL:
                side = 1.0
            elif g > upper[i] and (g - upper[i]) / (1.0 + abs(upper[i])) > CLOSED_FORM_TOL:
                side = -1.0
            if side != 0.0:
                if (found >= 0 and found != lv) or (level >= 0 and lv != level):
                    return -1
                found = lv
                sides[i] = side
    return found


@kernel
def _restored(x: Array, Jh: Array, th: Array) -> bool:
    """Puts ``x`` back onto the held rows ``Jh x = th`` by the least change, where it is off them by at most
    :data:`HELD_TOL` (relative); whether it did."""
    r = th - Jh @ x
    for i in range(r.shape[0]):
        if abs(r[i]) / (1.0 + abs(th[i])) > HELD_TOL:
            return False
    x += np.linalg.lstsq(Jh, r)[0]
    return True


@kernel
def _multipliers_positive(above: Array, held: Array, sides: Array, J: Array, t: Array, mu: float, v: Array) -> bool:
    """The KKT test of the level ``min ||J x - t||^2 + mu^2 ||x||^2`` at its point ``v``, with the ``held`` rows
    (held at their lower bound where ``sides`` is +1, upper where -1) and the orthonormal rows ``above`` of the
    levels above: its gradient, in what ``above`` leaves, is a combination of the held rows with multipliers
    all positive (:data:`MULTIPLIER_TOL`); False where it is not one (:data:`STATIONARITY_TOL`) or is zero."""
    n = v.shape[0]
    r = -t.copy()
    for i in range(J.shape[0]):
        for j in range(n):
            r[i] += J[i, j] * v[j]
    g = mu * mu * v
    for i in range(J.shape[0]):
        for j in range(n):
            g[j] += J[i, j] * r[i]
    rows = np.empty((held.shape[0], n))  # the held rows, signed, as the multipliers' columns
    for k in range(held.shape[0]):
        rows[k] = sides[k] * held[k]
    for k in range(above.shape[0]):  # both in what the levels above leave
        g -= np.dot(above[k], g) * above[k]
        for c in range(rows.shape[0]):
            rows[c] -= np.dot(above[k], rows[c]) * above[k]
    M = np.ascontiguousarray(rows.T)
    size = np.sqrt(np.sum(g * g))
    if not size > 0.0:
        return False
    lam = np.linalg.lstsq(M, g)[0]
    if np.sqrt(np.sum((M @ lam - g) ** 2)) > STATIONARITY_TOL * size:
        return False
    for k in range(lam.shape[0]):
        if lam[k] * np.sqrt(np.sum(M[:, k] ** 2)) <= MULTIPLIER_TOL * size:
            return False
    return True
