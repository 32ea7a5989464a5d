"""Obstacles: rigid shapes placed in the incision frame R_r, as coal geometry [m].

Each obstacle is a coal shape with its pose ``placement`` in R_r (the pose of the shape's own
frame: coal's shapes are centred on it, a capsule's or cylinder's axis along its z). The
constructors take the natural description (a centre, two axis end points, a size) and check it
before any geometry is built.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import ClassVar

import coal
import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike
from scipy.spatial import ConvexHull, QhullError

from .._array import Array
from .._validate import positive, vector
from ..errors import InvalidArgumentError
from .distance import transform, witness

#: Largest obstacle dimension [m]: anatomy (and a patient table) is well within 10 m.
MAX_SIZE = 10.0
#: Most vertices of a mesh obstacle (its convex hull is built from them).
MAX_VERTICES = 10**6

_POINT = coal.Sphere(0.0)


def _size(name: str, value: object) -> float:
    x = positive(name, value)
    if x > MAX_SIZE:
        raise InvalidArgumentError(name, f"a size in (0, {MAX_SIZE:g}] m", value)
    return x


def _point(name: str, value: ArrayLike) -> Array:
    p = vector(name, value, 3)
    if np.max(np.abs(p)) > MAX_SIZE:
        raise InvalidArgumentError(name, f"a point within {MAX_SIZE:g} m of O_r, in R_r [m]", value)
    return p


def _axis_pose(name: str, a: Array, b: Array) -> tuple[pin.SE3, float]:
    """The pose whose z axis runs from ``a`` to ``b`` (centred between them), and the length."""
    length = float(np.linalg.norm(b - a))
    if length <= 1e-9:
        raise InvalidArgumentError(name, "two distinct axis end points a, b [m]", (a.tolist(), b.tolist()))
    R = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), (b - a) / length).matrix()
    return pin.SE3(R, 0.5 * (a + b)), length


def _rpy_pose(center: ArrayLike, rpy: ArrayLike) -> pin.SE3:
    angles = vector("rpy", rpy, 3)
    return pin.SE3(pin.rpy.rpyToMatrix(*angles), _point("center", center))


class Obstacle(ABC):
    """A rigid obstacle in R_r.

    Attributes:
        name: how tables and plots call it.
        geometry: the coal shape, in its own frame.
        placement: the pose of that frame in R_r.
    """

    kind: ClassVar[str] = "obstacle"

    def __init__(self, name: str, geometry: coal.CollisionGeometry, placement: pin.SE3) -> None:
        if not isinstance(name, str) or not name:
            raise InvalidArgumentError("name", "a non-empty string", name)
        self.name = name
        self.geometry = geometry
        geometry.computeLocalAABB()
        self.placement = placement
        self._rMo = transform(placement)

    def signed_distance(self, point: ArrayLike) -> float:
        """The distance [m] from a point given in R_r to the obstacle; < 0 inside it."""
        p = coal.Transform3s(np.eye(3), np.asarray(point, dtype=float))
        return witness(_POINT, p, self.geometry, self._rMo).distance

    def contains(self, point: ArrayLike) -> bool:
        """Whether a point given in R_r [m] is inside the obstacle (or on its surface)."""
        return self.signed_distance(point) <= 0.0

    @property
    def bounding_radius(self) -> float:
        """The radius [m] of a sphere about ``placement.translation`` that holds the obstacle."""
        return float(self.geometry.aabb_radius + np.linalg.norm(self.geometry.aabb_center))

    def surface(self, resolution: int = 24) -> tuple[Array, np.ndarray]:
        """Triangles of the obstacle's surface, for plots: vertices (n, 3) in R_r [m], faces (m, 3)."""
        local = self._local_points(resolution)
        hull = ConvexHull(local)
        M = self.placement
        return local @ M.rotation.T + M.translation, hull.simplices

    @abstractmethod
    def _local_points(self, resolution: int) -> Array:
        """Points whose convex hull is the shape (or approximates it), in its own frame [m]."""

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r})"


def _ring(radius: float, z: float, n: int) -> Array:
    a = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
    return np.column_stack((radius * np.cos(a), radius * np.sin(a), np.full(n, z)))


def _sphere_points(radius: float, n: int, z0: float = 0.0, z1: float = 0.0) -> Array:
    """A UV sphere of ``radius`` whose upper half is lifted by ``z1`` and lower by ``z0`` (a capsule)."""
    rows = [np.array([[0.0, 0.0, radius + z1], [0.0, 0.0, -radius + z0]])]
    for lat in np.linspace(-math.pi / 2, math.pi / 2, n // 2 + 1)[1:-1]:
        shift = z1 if lat >= 0 else z0
        rows.append(_ring(radius * math.cos(lat), radius * math.sin(lat) + shift, n))
    if z1 != z0:
        rows.append(_ring(radius, z0, n))
        rows.append(_ring(radius, z1, n))
    return np.vstack(rows)


class Sphere(Obstacle):
    """A ball of ``radius`` [m] centred at ``center`` (in R_r, [m])."""

    kind = "sphere"

    def __init__(self, radius: float, center: ArrayLike = (0.0, 0.0, 0.0), name: str = "sphere") -> None:
        self.radius = _size("radius", radius)
        super().__init__(name, coal.Sphere(self.radius), pin.SE3(np.eye(3), _point("center", center)))

    def _local_points(self, resolution: int) -> Array:
        return _sphere_points(self.radius, resolution)


class Capsule(Obstacle):
    """The points within ``radius`` [m] of the segment from ``a`` to ``b`` (in R_r, [m]): a vessel."""

    kind = "capsule"

    def __init__(self, radius: float, a: ArrayLike, b: ArrayLike, name: str = "capsule") -> None:
        self.radius = _size("radius", radius)
        self.a, self.b = _point("a", a), _point("b", b)
        placement, self.length = _axis_pose("a, b", self.a, self.b)
        super().__init__(name, coal.Capsule(self.radius, self.length), placement)

    def _local_points(self, resolution: int) -> Array:
        return _sphere_points(self.radius, resolution, -self.length / 2, self.length / 2)


class Cylinder(Obstacle):
    """A flat-ended cylinder of ``radius`` [m] whose axis runs from ``a`` to ``b`` (in R_r, [m])."""

    kind = "cylinder"

    def __init__(self, radius: float, a: ArrayLike, b: ArrayLike, name: str = "cylinder") -> None:
        self.radius = _size("radius", radius)
        self.a, self.b = _point("a", a), _point("b", b)
        placement, self.length = _axis_pose("a, b", self.a, self.b)
        super().__init__(name, coal.Cylinder(self.radius, self.length), placement)

    def _local_points(self, resolution: int) -> Array:
        h = self.length / 2
        return np.vstack((_ring(self.radius, -h, resolution), _ring(self.radius, h, resolution)))


class Box(Obstacle):
    """A box of side lengths ``size`` (3,) [m] centred at ``center`` (R_r, [m]), turned by ``rpy`` [rad]
    (``pin.rpy.rpyToMatrix(roll, pitch, yaw)``, as a pose's)."""

    kind = "box"

    def __init__(
        self, size: ArrayLike, center: ArrayLike = (0.0, 0.0, 0.0), rpy: ArrayLike = (0.0, 0.0, 0.0), name: str = "box"
    ) -> None:
        sides = vector("size", size, 3)
        self.size = np.array([_size(f"size[{i}]", x) for i, x in enumerate(sides)])
        super().__init__(name, coal.Box(*self.size), _rpy_pose(center, rpy))

    def _local_points(self, resolution: int) -> Array:
        corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)
        return 0.5 * corners * self.size


class Mesh(Obstacle):
    """The convex hull of ``vertices`` (n, 3) [m], given in the mesh's frame, placed at ``center`` (R_r,
    [m]) and turned by ``rpy`` [rad]. A non-convex mesh is replaced by its hull (conservative)."""

    kind = "mesh"

    def __init__(
        self,
        vertices: ArrayLike,
        center: ArrayLike = (0.0, 0.0, 0.0),
        rpy: ArrayLike = (0.0, 0.0, 0.0),
        name: str = "mesh",
    ) -> None:
        v = np.asarray(vertices, dtype=float)
        if v.ndim != 2 or v.shape[1] != 3 or not 4 <= len(v) <= MAX_VERTICES:
            raise InvalidArgumentError(
                "vertices", f"an (n, 3) array of points [m], 4 <= n <= {MAX_VERTICES}", f"shape {v.shape}"
            )
        if not np.all(np.isfinite(v)) or np.max(np.abs(v)) > MAX_SIZE:
            raise InvalidArgumentError("vertices", f"finite points within {MAX_SIZE:g} m of the mesh's origin [m]", v)
        try:
            hull = ConvexHull(v)
        except QhullError:
            raise InvalidArgumentError("vertices", "points spanning a volume (not all on a plane)", v) from None
        self.vertices = v[hull.vertices]
        index = {int(old): new for new, old in enumerate(hull.vertices)}
        points = coal.StdVec_Vec3s()
        for p in self.vertices:
            points.append(p)
        faces = coal.StdVec_Triangle()
        for a, b, c in hull.simplices:
            faces.append(coal.Triangle(index[int(a)], index[int(b)], index[int(c)]))
        geometry = coal.Convex(points, faces)
        super().__init__(name, geometry, _rpy_pose(center, rpy))

    def _local_points(self, resolution: int) -> Array:
        return self.vertices
