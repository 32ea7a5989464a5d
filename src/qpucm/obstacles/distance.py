"""The distance between two placed coal shapes, with witness points: the one call every clearance
computation goes through (coal does the geometry; this module only sets its tolerances).

GJK's default tolerance (1e-6, relative) leaves the distance a few nanometres off, too coarse for a
rate that is differentiated; the request here asks coal for the duality gap below 1e-15 m
(absolute), which its exact pairs (sphere, capsule) meet at once and GJK meets on polytopes (boxes,
meshes) within its iteration cap. A smooth, edged shape (a cylinder) converges slower: see
docs/design.md, "Clearance".
"""

from __future__ import annotations

from typing import NamedTuple

import coal
import numpy as np
import pinocchio as pin

from .._array import Array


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
#: A penetration deeper than this [m] is coal's failure value, not a depth.
MAX_DEPTH = 1e3


def transform(M: pin.SE3) -> coal.Transform3s:
    """A pose as coal's transform."""
    return coal.Transform3s(M.rotation, M.translation)


def witness(
    a: coal.CollisionGeometry, Ma: coal.Transform3s, b: coal.CollisionGeometry, Mb: coal.Transform3s
) -> Witness:
    """coal's distance between ``a`` placed at ``Ma`` and ``b`` at ``Mb`` (both in the world)."""
    res = coal.DistanceResult()
    d = float(coal.distance(a, Ma, b, Mb, _REQUEST, res))
    if not -MAX_DEPTH <= d:  # EPA failed (coal returns -DBL_MAX on a contact at a vertex): say contact
        pa = pb = np.array(Ma.getTranslation())
        towards = pa - np.array(Mb.getTranslation())
        size = float(np.linalg.norm(towards))
        return Witness(0.0, pa, pb, towards / size if size > 0.0 else np.array([0.0, 0.0, 1.0]))
    pa, pb = np.array(res.getNearestPoint1()), np.array(res.getNearestPoint2())
    gap = pa - pb
    size = float(np.linalg.norm(gap))
    if d > 0.0 and size > 1e-12:
        normal = gap / size
    else:  # in contact or penetration: coal's normal points from a to b
        normal = -np.array(res.normal)
        size = float(np.linalg.norm(normal))
        normal = normal / size if size > 0.0 else np.array([0.0, 0.0, 1.0])
    return Witness(d, pa, pb, normal)
