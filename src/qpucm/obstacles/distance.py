"""The distance between two placed coal shapes, with witness points: the one call every clearance
computation goes through (coal does the geometry; this module only sets its tolerances).

GJK's default tolerance (1e-6, relative) leaves the distance a few nanometres off, too coarse for a
rate that is differentiated; the request here asks coal for the duality gap below 1e-15 m
(absolute), which its exact pairs (sphere, capsule) meet at once and GJK meets on polytopes (boxes,
meshes) within its iteration cap. A smooth, edged shape (a cylinder) converges slower: see
docs/design.md, "Clearance". That tight request can end GJK at a false contact on a large hull, so a
contact it claims is checked with coal's default request.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import coal
import numpy as np
import pinocchio as pin

from .._array import Array
from .._jit import Triple, kernel


class Witness(NamedTuple):
    """The distance between shapes ``a`` and ``b`` and where it is measured (world frame).

    Attributes:
        distance: [m]; < 0 in penetration (the penetration depth, by coal's EPA).
        point_a, point_b: the closest points of ``a`` and ``b`` [m] (the deepest ones in penetration).
        normal: unit vector from ``b`` toward ``a``: moving ``a`` along it increases the distance.
    """

    distance: float
    point_a: Array
    point_b: Array
    normal: Array


def _request() -> coal.DistanceRequest:
    req = coal.DistanceRequest()
    req.gjk_convergence_criterion = coal.GJKConvergenceCriterion.DualityGap
    req.gjk_convergence_criterion_type = coal.GJKConvergenceCriterionType.Absolute
    req.gjk_tolerance = 1e-15
    req.gjk_max_iterations = 1000
    return req


_REQUEST = _request()
#: coal's default request, which checks a contact the tight one claims: on a convex hull of a few hundred
#: points the tight request can stop GJK at a false contact (distance 0 with two equal points for a
#: pair 129 mm apart: a Kinova finger's hull and a 1.5 mm sphere, tests/test_clearance.py).
_CHECK = coal.DistanceRequest()
#: A distance [m] coal's default request must find for a claimed contact to be overruled: well beyond its
#: tolerance (1e-6, relative) at the sizes of anatomy.
CONTACT_CHECK = 1e-6
#: A penetration deeper than this [m] is coal's failure value, not a depth.
MAX_DEPTH = 1e3


def transform(M: pin.SE3) -> coal.Transform3s:
    """A pose as coal's transform."""
    return coal.Transform3s(M.rotation, M.translation)


def witness(
    a: coal.CollisionGeometry, Ma: coal.Transform3s, b: coal.CollisionGeometry, Mb: coal.Transform3s
) -> Witness:
    """coal's distance between ``a`` placed at ``Ma`` and ``b`` at ``Mb`` (both in the same frame)."""
    res = coal.DistanceResult()
    d = float(coal.distance(a, Ma, b, Mb, _REQUEST, res))
    if not d > 0.0:  # contact claimed: the tight request can stop GJK early on a large hull; ask again
        again = coal.DistanceResult()
        d_again = float(coal.distance(a, Ma, b, Mb, _CHECK, again))
        if d_again > CONTACT_CHECK:
            d, res = d_again, again
    return read(d, res, Ma, Mb)


class PairDistance:
    """:func:`witness` for one fixed pair of shapes, called every step: coal's functor for the pair
    and one result, made once (a third of the cost of :func:`witness`)."""

    def __init__(self, a: coal.CollisionGeometry, b: coal.CollisionGeometry) -> None:
        self._compute = coal.ComputeDistance(a, b)
        self._res = coal.DistanceResult()
        self._first = self._res
        self._again = coal.DistanceResult()

    def distance(self, Ma: coal.Transform3s, Mb: coal.Transform3s) -> float:
        """The distance alone [m] (:meth:`witness` then reads the rest of this query)."""
        self._res = self._first
        self._res.clear()  # else coal answers a penetration with the first depth it found, at every pose
        d = float(self._compute(Ma, Mb, _REQUEST, self._res))
        if not d > 0.0:  # contact claimed: check it with coal's own settings (see :func:`witness`)
            self._again.clear()
            d_again = float(self._compute(Ma, Mb, _CHECK, self._again))
            if d_again > CONTACT_CHECK:
                self._res, d = self._again, d_again
        return d

    def witness(self, d: float, Ma: coal.Transform3s, Mb: coal.Transform3s) -> Witness:
        """The witness of the last :meth:`distance` call (``d`` its value, at ``Ma``, ``Mb``)."""
        return read(d, self._res, Ma, Mb)

    def first_side(self, d: float, Ma: coal.Transform3s, Mb: coal.Transform3s) -> tuple[float, Array, Array]:
        """``(distance, point_a, normal)`` of the last :meth:`distance` call: the part of :meth:`witness`
        a rate needs, read at two thirds of its cost."""
        d, point_a, toward_b = self.raw_side(d, Ma, Mb)
        return d, point_a, np.array(toward_a(*toward_b.tolist()))

    def raw_side(self, d: float, Ma: coal.Transform3s, Mb: coal.Transform3s) -> tuple[float, Array, Array]:
        """:meth:`first_side` with coal's own normal (from shape a toward b, not unit): :func:`toward_a`
        makes it the witness's normal, in a caller's compiled loop over many pairs."""
        if not -MAX_DEPTH <= d:
            w = read(d, self._res, Ma, Mb)
            return w.distance, w.point_a, -w.normal
        return d, self._res.getNearestPoint1(), self._res.normal


def read(d: float, res: coal.DistanceResult, Ma: coal.Transform3s, Mb: coal.Transform3s) -> Witness:
    """The :class:`Witness` of coal's result ``res`` of distance ``d`` between shapes placed at ``Ma``, ``Mb``."""
    if not -MAX_DEPTH <= d:  # EPA failed (coal returns -DBL_MAX on a contact at a vertex): say contact
        pa = pb = np.array(Ma.getTranslation())
        towards = pa - np.array(Mb.getTranslation())
        size = float(np.linalg.norm(towards))
        return Witness(0.0, pa, pb, towards / size if size > 0.0 else np.array([0.0, 0.0, 1.0]))
    return Witness(d, res.getNearestPoint1(), res.getNearestPoint2(), _normal(res))


def _normal(res: coal.DistanceResult) -> Array:
    """The unit normal from shape b toward shape a of coal's result (:func:`toward_a`)."""
    return np.array(toward_a(*res.normal.tolist()))


@kernel
def toward_a(x: float, y: float, z: float) -> Triple:
    """The unit normal from shape b toward shape a, from coal's normal ``(x, y, z)`` (it points from a to b,
    apart or in penetration; apart, it is the closest points' difference normalised to 1e-15); ``(0, 0, 1)``
    for a zero one."""
    size = math.sqrt(x * x + y * y + z * z)
    return (-x / size, -y / size, -z / size) if size > 0.0 else (0.0, 0.0, 1.0)
