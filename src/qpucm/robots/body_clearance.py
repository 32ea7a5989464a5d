"""The robot's own body against the obstacles: its links' collision geometry, their distances to the
scenario's obstacles and the rates of those distances per unit joint velocity.

Units and frames: SI throughout. ``q`` is the joint configuration (nq,) [m or rad]; the obstacles
are placed in the incision frame R_r, which is ``incision`` in the world; every distance is between
one collision geometry of a link and one obstacle [m] (< 0 in penetration: coal's depth), measured
by :func:`qpucm.obstacles.witness`; every point and normal is in the world. A pair's ``row`` (nv,)
gives ``d_dot = row @ q_dot`` [m/s] for the joint velocities ``q_dot`` [rad/s or m/s]: ``n^T J_p``,
``n`` the unit normal from the obstacle toward the link at the link's witness point ``p`` and
``J_p = J_lin - [p - o_j]x J_ang`` the linear Jacobian of ``p`` moving with its link, from the
LOCAL_WORLD_ALIGNED Jacobian ``[J_lin; J_ang]`` of the link's parent joint (origin ``o_j``).
Exact wherever the witness points are unique (convex shapes apart, the degenerate parallel
contacts aside), as for the tool's own rows.

The geometry is the robot's URDF ``<collision>`` elements (Pinocchio's ``GeometryModel``, built
against the robot's placed model, so a base placement moves it): primitives (box, sphere,
cylinder, capsule) as they are, each mesh replaced once by the convex hull of its vertices
(:class:`qpucm.obstacles.Mesh`; it holds the mesh, so the distances are conservative). Hulls are
cached by mesh file and scale, the meshes by a ``coal.CachedMeshLoader``.

Which links count (``links=None``); every other link with collision geometry does:

- a link fixed to the base (Pinocchio's universe, joint 0): no joint moves it (its row would be
  zero); keeping the base clear is the base placement's business, not the controller's;
- the end effector beyond the tool mount: every link hanging below the link R_e is attached to
  (the flange) in the model's frame tree. The tool is mounted on R_e in its place (the
  example-robot-data arms come with their grippers); its geometry would sit along the tool's
  shaft and reach the tool's own incision as the tool goes in (the Panda's closed fingers run
  9-14 mm beside the shaft up to 112 mm beyond the flange, past a 100 mm tool's tip). On the
  Panda: the hand and both fingers;
- a link moving rigidly with R_e (on its parent joint) whose geometry overlaps the tool's body
  (its capsules) farther than :data:`MOUNT_GAP` from ``O_e``: it stands where the tool is (a
  holder around the shaft) and would reach the tool's incision with it. The wrist the tool is
  bolted to touches the body only at ``O_e`` and is kept (the Panda's link 7).

``links=`` names the links to keep instead (any with collision geometry, except those fixed to the
base); :attr:`RobotClearance.excluded` says why each other link was left out.
"""

from __future__ import annotations

import math
import re
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from typing import TYPE_CHECKING

import coal
import numpy as np
import pinocchio as pin

from .._array import Array
from .._jit import kernel
from ..errors import InvalidArgumentError, UnknownNameError
from ..geometry.tool_body import ToolBody
from ..obstacles import Mesh, Obstacle, witness
from ..obstacles.distance import PairDistance, transform
from .robot import Robot

if TYPE_CHECKING:
    from ..scenario import Scenario

#: Most ``<collision>`` elements a robot may have (counted in its URDF before any mesh is loaded):
#: each kept one is checked against each obstacle every step.
MAX_GEOMETRIES = 128
#: Most mesh vertices over all its collision meshes (counted once Pinocchio has loaded them,
#: before any convex hull is built).
MAX_VERTICES = 200_000
#: Along the tool's body, the length from ``O_e`` [m] a link moving with R_e may overlap (the
#: face the tool is bolted to; the body's first capsule reaches behind ``O_e`` by its radius).
MOUNT_GAP = 5e-3
#: Most hulls kept in the cache (by mesh file and scale).
MAX_CACHED_HULLS = 512

_LOADER = coal.CachedMeshLoader()
_HULLS: dict[tuple[str, tuple[float, ...]], coal.CollisionGeometry] = {}


class MeshNotFoundError(InvalidArgumentError):
    """A collision mesh of the robot's URDF cannot be found or read."""


def collision_count(robot: Robot) -> int:
    """The number of ``<collision>`` elements of the robot's links in its URDF (0 without one)."""
    return element_count(robot, "collision")


def element_count(robot: Robot, tag: str) -> int:
    """The number of ``<tag>`` elements (``collision``, ``visual``) of the robot's links in its URDF (0 without
    one): counted before Pinocchio loads any mesh."""
    if not robot.urdf:
        return 0
    try:
        root = ET.fromstring(robot.urdf)
    except ET.ParseError:
        return 0
    return sum(len(link.findall(tag)) for link in root.findall("link"))


def _hull(obj: pin.GeometryObject) -> coal.CollisionGeometry:
    """``obj``'s shape for the distances: a mesh's convex hull (cached), a primitive as it is."""
    geometry = obj.geometry
    if not isinstance(geometry, coal.BVHModelBase):
        return geometry
    key = (str(obj.meshPath), tuple(float(x) for x in obj.meshScale))
    hull = _HULLS.get(key)
    if hull is None:
        try:  # the vertices Pinocchio loaded, its mesh scale applied
            hull = Mesh(np.asarray(geometry.vertices(), dtype=float), name=obj.name).geometry
        except InvalidArgumentError as err:
            raise InvalidArgumentError(
                "robot", "collision meshes spanning a volume within 10 m", f"{obj.name} ({err.expected})"
            ) from None
        if len(_HULLS) >= MAX_CACHED_HULLS:
            _HULLS.clear()
        _HULLS[key] = hull
    return hull


def _geometry_model(robot: Robot) -> pin.GeometryModel:
    """The robot's collision geometry (Pinocchio's), within the budgets; meshes as loaded."""
    n = collision_count(robot)
    if n > MAX_GEOMETRIES:
        raise InvalidArgumentError("robot", f"at most {MAX_GEOMETRIES} collision geometries", f"{robot.name} ({n})")
    try:
        geom = pin.buildGeomFromUrdfString(
            robot.model, robot.urdf, pin.GeometryType.COLLISION, None, list(robot.package_dirs), _LOADER
        )
    except (ValueError, RuntimeError) as err:  # a mesh not found, a file assimp cannot read
        raise MeshNotFoundError(
            "robot", "a URDF whose collision meshes can be read (from_urdf's package_dirs)", f"{robot.name} ({err})"
        ) from None
    vertices = sum(
        int(g.geometry.num_vertices) for g in geom.geometryObjects if isinstance(g.geometry, coal.BVHModelBase)
    )
    if vertices > MAX_VERTICES:
        raise InvalidArgumentError(
            "robot", f"collision meshes of at most {MAX_VERTICES} vertices in all", f"{robot.name} ({vertices})"
        )
    return geom


def _world_box(obstacle: Obstacle, wMo: pin.SE3) -> tuple[Array, Array]:
    """The corners ``(lo, hi)`` [m] of an axis-aligned box in the world holding ``obstacle`` at ``wMo``."""
    g = obstacle.geometry
    lo, hi = np.asarray(g.aabb_local.min_), np.asarray(g.aabb_local.max_)
    corners = np.array([[(lo, hi)[k >> i & 1][i] for i in range(3)] for k in range(8)])
    world = corners @ wMo.rotation.T + wMo.translation
    return world.min(axis=0), world.max(axis=0)


def _shaft(body: ToolBody, gap: float = MOUNT_GAP) -> list[tuple[coal.Capsule, pin.SE3]]:
    """The capsules of ``body`` (R_e) without its first ``gap`` [m] of chord length from ``O_e``."""
    out, s = [], 0.0
    for seg in body.segments:
        length = float(np.linalg.norm(seg.b - seg.a))
        if s + length > gap:
            a = seg.a if s >= gap else seg.a + (gap - s) / length * (seg.b - seg.a)
            axis = seg.b - a
            size = float(np.linalg.norm(axis))
            R = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), axis / size).matrix()
            out.append((coal.Capsule(seg.radius, size), pin.SE3(R, 0.5 * (a + seg.b))))
        s += length
    return out


class RobotClearance:
    """The robot's links against ``obstacles`` (placed in R_r, ``incision`` in the world).

    Satisfies :class:`qpucm.tasks.clearance.BodyPairs`. See the module docstring for the units,
    the frames and which links count.

    Args:
        robot: the robot (placed: its model carries the base placement), with its URDF text.
        obstacles: the obstacles, placed in R_r.
        incision: R_r in the world.
        links: the links to keep (default: the rule of the module docstring).
        tool_body: the tool's capsules (R_e) for that rule; default ``ToolBody(robot.tool)`` (the
            paper's diameters) when the robot has a tool, else no link is left out for it.

    Attributes:
        links: the links kept, in the model's order.
        excluded: each link with collision geometry left out, and why.
        geometry_names: the name of each kept geometry (Pinocchio's, e.g. "panda_link3_0").

    Raises:
        MeshNotFoundError: a collision mesh cannot be found or read (an InvalidArgumentError).
        InvalidArgumentError: the robot has more than :data:`MAX_GEOMETRIES` collision geometries or
            :data:`MAX_VERTICES` mesh vertices, a mesh is flat; ``links``
            names a link fixed to the base, or is not a sequence of names.
        UnknownNameError: ``links`` names a link without collision geometry (the message lists them).
    """

    def __init__(
        self,
        robot: Robot,
        obstacles: Sequence[Obstacle],
        incision: pin.SE3,
        links: Sequence[str] | None = None,
        tool_body: ToolBody | None = None,
    ) -> None:
        if not isinstance(robot, Robot):
            raise InvalidArgumentError("robot", "a qpucm Robot", robot)
        if links is not None and (isinstance(links, str) or not all(isinstance(x, str) for x in links)):
            raise InvalidArgumentError("links", "a sequence of link names, or None", links)
        if tool_body is None and robot.tool is not None:
            tool_body = ToolBody(robot.tool)
        self.robot = robot
        self.model = robot.model
        self.obstacles = tuple(obstacles)
        full = _geometry_model(robot) if collision_count(robot) else pin.GeometryModel()
        by_link: dict[str, list[pin.GeometryObject]] = {}
        for g in full.geometryObjects:
            by_link.setdefault(self.model.frames[g.parentFrame].name, []).append(g)
        self.excluded: dict[str, str] = {}
        if links is None:
            shaft = [] if tool_body is None else _shaft(tool_body)
            keep = [name for name in by_link if self._default(name, by_link[name], shaft)]
        else:
            for name in links:
                if name not in by_link:
                    raise UnknownNameError("links", name, list(by_link))
                if by_link[name][0].parentJoint == 0:
                    raise InvalidArgumentError("links", "links a joint moves (not fixed to the base)", name)
            keep = [name for name in by_link if name in set(links)]
            self.excluded = {name: "not in links" for name in by_link if name not in set(links)}
        self.links = tuple(keep)
        self._geom = pin.GeometryModel()
        for name in keep:
            for g in by_link[name]:
                shape = _hull(g)
                shape.computeLocalAABB()
                self._geom.addGeometryObject(
                    pin.GeometryObject(g.name, g.parentJoint, g.parentFrame, g.placement, shape)
                )
        objs = list(self._geom.geometryObjects)
        self.geometry_names = tuple(g.name for g in objs)
        self._shapes = [g.geometry for g in objs]
        self._joints = [int(g.parentJoint) for g in objs]
        self._link = [self.model.frames[g.parentFrame].name for g in objs]
        self._centre = np.array([g.geometry.aabb_center for g in objs]).reshape(-1, 3)
        self._radius = np.array([g.geometry.aabb_radius for g in objs])
        self._data = self.model.createData()
        self._geom_data = pin.GeometryData(self._geom)
        self._oMg = self._geom_data.oMg  # (a live view of the placements: reading it per step costs 0.3 us)
        world = [incision * ob.placement for ob in self.obstacles]
        self._obstacle_M = [transform(M) for M in world]
        self._obstacle_c = np.array([M.translation for M in world]).reshape(-1, 3)
        self._obstacle_r = np.array([ob.bounding_radius for ob in self.obstacles])
        boxes = [_world_box(ob, M) for ob, M in zip(self.obstacles, world, strict=True)]
        self._obstacle_lo = np.array([b[0] for b in boxes]).reshape(-1, 3)
        self._obstacle_hi = np.array([b[1] for b in boxes]).reshape(-1, 3)
        self._lever = _levers(self.model, objs)
        self._vector_space = self.model.nq == self.model.nv  # no joint is SO(2), SO(3), SE(2) or SE(3)
        self._queries = [[PairDistance(shape, ob.geometry) for ob in self.obstacles] for shape in self._shapes]
        self._last_q: Array | None = None  # where the last full check ran ...
        self._last_gap = -math.inf  # ... and the least distance of a pair it found (coal's, or a lower bound),
        self._closest, self._closest_H = -1, np.eye(4)  # the geometry of that pair and its pose then,
        self._others_gap = -math.inf  # the least distance of the other geometries' pairs
        # each geometry's farthest point from its frame's origin [m]
        self._extent = np.array([np.linalg.norm(g.geometry.aabb_center) + g.geometry.aabb_radius for g in objs])
        self._gaps = np.empty(len(objs))

    def _default(self, link: str, objs: list[pin.GeometryObject], shaft: list[tuple[coal.Capsule, pin.SE3]]) -> bool:
        """Whether the default rule keeps ``link`` (recording why not in :attr:`excluded`)."""
        model = self.model
        joint = int(objs[0].parentJoint)
        if joint == 0:
            self.excluded[link] = "fixed to the base"
            return False
        mount = model.frames[self.robot.frame_id]
        if self.robot.beyond_mount(objs[0].parentFrame):
            self.excluded[link] = f"beyond the tool mount's link {model.frames[mount.parentFrame].name!r}"
            return False
        if joint != mount.parentJoint:
            return True
        eMj = mount.placement.inverse()  # the link's geometry in R_e
        for g in objs:
            M = transform(eMj * g.placement)
            for shape, placement in shaft:
                if witness(_hull(g), M, shape, transform(placement)).distance <= 0.0:
                    self.excluded[link] = f"on the tool's body beyond {1e3 * MOUNT_GAP:g} mm from O_e"
                    return False
        return True

    def __len__(self) -> int:
        """The number of geometries checked (of the kept links)."""
        return len(self._shapes)

    def placements(self, q: Array) -> list[pin.SE3]:
        """The pose in the world of each kept geometry (:attr:`geometry_names`) at ``q`` (nq,)."""
        pin.forwardKinematics(self.model, self._data, q)
        pin.updateGeometryPlacements(self.model, self._data, self._geom, self._geom_data)
        return [M.copy() for M in self._geom_data.oMg]

    def pairs(self, q: Array, reach: float = math.inf, rows: bool = True) -> list[tuple[float, Array, int, str]]:
        """``(distance [m], row (nv,), obstacle index, link name)`` for each kept geometry and obstacle
        whose distance at ``q`` (nq,) is below ``reach`` [m] (all with ``inf``); ``row @ q_dot`` is
        the distance's rate [m/s] (an empty array with ``rows=False``). One ``updateGeometryPlacements``,
        and ``computeJointJacobians`` if a pair is close; coal only for the pairs whose bounding spheres
        (the geometry's, and the obstacle's sphere and world-aligned box) come closer than ``reach``.

        No kinematics at all while the joints have not moved enough (by :func:`_levers`) to close the least gap
        the last full check found to within ``reach``; and no full check while only that gap's geometry could
        have, and its pose shows it has not."""
        if not self._shapes or not self.obstacles:
            return []
        model, data = self.model, self._data
        moved = math.inf
        if self._last_q is not None and math.isfinite(reach):
            # no point of a kept geometry has moved farther than this since the last check [m]
            if self._vector_space:  # (the difference is q - last_q: no Lie group call)
                moved = _moved(self._lever, q if type(q) is np.ndarray else np.asarray(q, dtype=float), self._last_q)
            else:
                moved = float(self._lever.dot(np.abs(pin.difference(model, self._last_q, q))))
            if moved < self._last_gap - reach:
                return []
        pin.forwardKinematics(model, data, q)
        pin.updateGeometryPlacements(model, data, self._geom, self._geom_data)
        oMg = self._oMg
        if moved < self._others_gap - reach:  # (moved is inf without a last check)
            # only the closest geometry may have come within reach: how far it moved, from its pose
            shift = _shift(oMg[self._closest].homogeneous, self._closest_H, self._extent[self._closest])
            if shift < self._last_gap - reach:
                return []
        centres = np.array([oMg[i].act(c) for i, c in enumerate(self._centre)])
        gaps = self._gaps  # each geometry's least distance: coal's where it was asked below, else the lower bound
        near = _link_gaps(
            centres, self._radius, self._obstacle_c, self._obstacle_r, self._obstacle_lo, self._obstacle_hi, reach, gaps
        )
        out: list[tuple[float, Array, int, str]] = []
        jacobians: dict[int, Array] = {}
        placed: dict[int, coal.Transform3s] = {}
        for i, j in near.tolist():
            Mg = placed.get(i)
            if Mg is None:
                Mg = placed[i] = transform(oMg[i])
            query = self._queries[i][j]
            d = query.distance(Mg, self._obstacle_M[j])
            gaps[i] = min(gaps[i], d)
            if d >= reach:
                continue
            if not rows:
                out.append((d, _NO_ROW, j, self._link[i]))
                continue
            w = query.witness(d, Mg, self._obstacle_M[j])
            if not jacobians:  # the joints' Jacobians only when a pair is close
                pin.computeJointJacobians(model, data, q)
            joint = self._joints[i]
            J = jacobians.get(joint)
            if J is None:
                J = jacobians[joint] = pin.getJointJacobian(model, data, joint, pin.LOCAL_WORLD_ALIGNED)
            r, n = w.point_a - data.oMi[joint].translation, w.normal  # v_p = v_j + omega x r, world axes
            rxn = np.array([r[1] * n[2] - r[2] * n[1], r[2] * n[0] - r[0] * n[2], r[0] * n[1] - r[1] * n[0]])
            row = n @ J[:3] + rxn @ J[3:]  # n . (omega x r) = omega . (r x n)
            out.append((w.distance, row, j, self._link[i]))
        self._last_q = np.array(q, dtype=float)
        self._closest = closest = int(np.argmin(gaps))
        self._last_gap, self._others_gap = float(gaps[closest]), _least_but(gaps, closest)
        self._closest_H = oMg[closest].homogeneous
        return out


_NO_ROW = np.zeros(0)


@kernel
def _link_gaps(
    centres: Array,
    radius: Array,
    obstacle_c: Array,
    obstacle_r: Array,
    lo: Array,
    hi: Array,
    reach: float,
    gaps: Array,
) -> np.ndarray:
    """The (geometry, obstacle) pairs whose distance may be below ``reach`` [m]; to ``gaps``, each geometry's least
    lower bound of the others' distances (inf if none): the larger of the distances from a geometry's
    bounding-sphere centre (world) to the obstacle's bounding sphere and to its world-aligned box, less the
    geometry's radius."""
    g, k = centres.shape[0], obstacle_c.shape[0]
    near = np.empty((g * k, 2), dtype=np.int64)
    m = 0
    for i in range(g):
        gaps[i] = np.inf
        for j in range(k):
            sphere = box = 0.0
            for p in range(3):
                sphere += (centres[i, p] - obstacle_c[j, p]) ** 2
                box += max(lo[j, p] - centres[i, p], centres[i, p] - hi[j, p], 0.0) ** 2
            gap = max(math.sqrt(sphere) - obstacle_r[j], math.sqrt(box)) - radius[i]
            if gap < reach:
                near[m, 0], near[m, 1] = i, j
                m += 1
            else:
                gaps[i] = min(gaps[i], gap)
    return near[:m]


@kernel
def _least_but(gaps: Array, skip: int) -> float:
    """The least of ``gaps`` but ``gaps[skip]`` (inf if none)."""
    least = np.inf
    for i in range(gaps.shape[0]):
        if i != skip:
            least = min(least, gaps[i])
    return least


@kernel
def _shift(H: Array, H0: Array, extent: float) -> float:
    """How far [m] a point at most ``extent`` from a frame's origin has moved, the frame going from ``H0`` to
    ``H`` (4 x 4 homogeneous): at most ``||t - t0|| + ||R - R0||_F extent``."""
    dt = dR = 0.0
    for p in range(3):
        dt += (H[p, 3] - H0[p, 3]) ** 2
        for q in range(3):
            dR += (H[p, q] - H0[p, q]) ** 2
    return math.sqrt(dt) + math.sqrt(dR) * extent


@kernel
def _moved(lever: Array, q: Array, last_q: Array) -> float:
    """``lever . |q - last_q|`` [m]: how far a kept geometry's point may have moved (a configuration space
    that is a vector space, ``nq == nv``)."""
    total = 0.0
    for i in range(q.shape[0]):
        total += lever[i] * abs(q[i] - last_q[i])
    return total


def _levers(model: pin.Model, objs: Sequence[pin.GeometryObject]) -> Array:
    """Per joint velocity, a bound [m per unit] on how far a point of a kept geometry moves per unit of it,
    whatever the configuration: ``|l| + |w| r`` for the joint's motion column ``(l, w)`` (its local frame) and
    ``r`` the joint's distance to the geometry's bounding sphere along the chain (the links' offsets, their
    lengths, added up) plus the sphere's radius. A revolute joint's lever is then ``r``, a prismatic one's 1.
    A joint whose columns change with the configuration counts ``1 + r`` per column: a bound while their
    linear and angular parts are at most unit, as in the joints a URDF gives."""
    lever = np.zeros(model.nv)
    q0 = pin.neutral(model)
    for g in objs:
        reach = float(np.linalg.norm(g.placement.act(np.asarray(g.geometry.aabb_center)))) + g.geometry.aabb_radius
        joint = int(g.parentJoint)
        while joint > 0:
            j = model.joints[joint]
            span = slice(j.idx_v, j.idx_v + j.nv)
            lever[span] = np.maximum(lever[span], _joint_levers(j, q0[j.idx_q : j.idx_q + j.nq], reach))
            reach += float(np.linalg.norm(model.jointPlacements[joint].translation))
            joint = int(model.parents[joint])
    return lever


#: Joints whose motion columns in their local frame do not depend on the configuration.
_FIXED_COLUMNS = re.compile(
    r"JointModel(R|RUB|P)[XYZ]$|JointModel(Revolute|RevoluteUnbounded|Prismatic)Unaligned$|"
    r"JointModel(Helical[XYZ]|HelicalUnaligned|Spherical|FreeFlyer|Translation)$"
)


def _joint_levers(joint: pin.JointModel, q: Array, reach: float) -> Array:
    """How far a point at most ``reach`` [m] from ``joint``'s origin moves per unit of each of its velocities."""
    if not _FIXED_COLUMNS.match(joint.shortname()):
        return np.full(joint.nv, 1.0 + reach)
    data = joint.createData()
    joint.calc(data, q)
    S = np.asarray(data.S).reshape(6, joint.nv)
    return np.linalg.norm(S[:3], axis=0) + np.linalg.norm(S[3:], axis=0) * reach


def robot_body(robot: Robot | None, scenario: Scenario) -> RobotClearance | None:
    """:class:`RobotClearance` of ``robot`` against ``scenario``'s obstacles with the default links
    (the tool's body: ``scenario.tool_body``), or None when there is no robot, no obstacle, no
    collision geometry in its URDF or no link left to check.

    What the ``clearance`` task of a run on a robot uses. A robot whose collision meshes cannot
    be read (a URDF arm without its ``package_dirs``, as the command line and scenario files load
    one) is treated as one without collision geometry, with a warning: its links are not kept
    clear. The other errors of :class:`RobotClearance` are raised.
    """
    if robot is None or not scenario.obstacles or not collision_count(robot):
        return None
    try:
        body = RobotClearance(robot, scenario.obstacles, scenario.incision, tool_body=scenario.tool_body)
    except MeshNotFoundError as err:
        warnings.warn(f"{err}: the robot's links are not kept clear of the obstacles", stacklevel=2)
        return None
    return body if len(body) else None
