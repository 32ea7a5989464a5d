"""Robot models: a Pinocchio arm, its tool-mount frame R_e, and its joint limits.

The robots :func:`load` knows (:data:`ROBOTS`):

- ``hexapod``: a serial-equivalent 6-DoF model of the PI SpaceFAB SF-3000 BS (the paper's
  robot), read from ``hexapod.urdf`` shipped with the package: prismatic x, y, z then revolute
  x, y, z about the platform centre. Travel +-25 / +-50 / +-6.35 mm and +-5 deg (data sheet,
  centred). Velocity limits 10 mm/s and 0.1 rad/s are *our choice* (the data sheet we have
  gives none). Its base frame is the platform centre at home (q = 0), where R_e sits.
- ``panda``: the Franka Panda of ``example-robot-data``, fingers locked at 0 (nq = nv = 7),
  R_e on the flange (``panda_link8``) turned so that the tool's +y (R_e) is the flange's +z.
- every other fixed-base arm of ``example-robot-data`` (UR3/5/10, Kinova Gen2, xArm7, Z1, Bravo 7,
  SO-100/101): :mod:`qpucm.robots.catalog` names each one's flange and the axis of it that
  becomes R_e's +y; :func:`qpucm.robots.from_urdf` loads any other arm.

Conventions: SI units; poses are ``pinocchio.SE3`` in the world; the Jacobian is the LOCAL
frame Jacobian of R_e, so ``J @ q_dot`` is the twist ``[v, w]`` of R_e expressed in R_e.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from importlib import resources

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .._array import Array
from .._validate import non_negative, pose, vector
from ..errors import InvalidArgumentError, UnknownNameError
from ..geometry.tool import Tool

#: Every robot :func:`load` knows: the hexapod, then the fixed-base arms of example-robot-data
#: (:data:`qpucm.robots.catalog.ARMS`).
ROBOTS: tuple[str, ...] = (
    "hexapod", "panda", "ur3", "ur3_limited", "ur5", "ur5_limited", "ur10", "ur10_limited",
    "kinova", "xarm7", "z1", "bravo7", "so100", "so101",
)  # fmt: skip
TOOL_MOUNT = "tool_mount"
TOOL_TIP = "tool_tip"


def _frozen(a: ArrayLike) -> Array:
    out = np.array(a, dtype=float)
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class Robot:
    """An arm carrying the tool on its frame R_e (``frame_id``, named "tool_mount").

    Attributes:
        name: "hexapod", "panda", or a user's name.
        model: the Pinocchio model of the arm only, with its base placement applied.
        frame_id: index of the frame R_e in ``model.frames``.
        q_min, q_max: joint position limits, (nq,) [m or rad].
        v_max: joint velocity limits, (nv,) [m/s or rad/s].
        q_nominal: a comfortable configuration, (nq,), in the middle of the workspace.
        base: the base placement in the world (identity unless :meth:`placed`).
        tool: the tool, if one was given to :func:`load`.
        tip_frame_id: index of the frame "tool_tip" (at ``tool.tip`` in R_e), if a tool was given.
        urdf: the URDF text ``model`` was built from (its locked joints made fixed), "" if none:
            where its collision geometry comes from (:class:`~qpucm.robots.RobotClearance`).
        package_dirs: the directories its meshes' ``package://`` and relative paths resolve in.
    """

    name: str
    model: pin.Model
    frame_id: int
    q_min: Array
    q_max: Array
    v_max: Array
    q_nominal: Array
    base: pin.SE3 = field(default_factory=pin.SE3.Identity)
    tool: Tool | None = None
    tip_frame_id: int | None = None
    urdf: str = field(default="", repr=False)
    package_dirs: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        for key in ("q_min", "q_max", "v_max", "q_nominal"):
            object.__setattr__(self, key, _frozen(getattr(self, key)))

    @property
    def nq(self) -> int:
        """Size of a configuration."""
        return int(self.model.nq)

    @property
    def nv(self) -> int:
        """Size of a joint velocity."""
        return int(self.model.nv)

    def data(self) -> pin.Data:
        """A new ``pinocchio.Data`` for this model."""
        return self.model.createData()

    def beyond_mount(self, frame: int) -> bool:
        """Whether the frame ``frame`` (an index in ``model.frames``) is on a link past the one R_e is on:
        a gripper or a flange part the tool takes the place of."""
        mount_link = int(self.model.frames[self.frame_id].parentFrame)
        f = int(frame)
        if f == mount_link:
            return False
        while f != 0 and f != mount_link:
            f = int(self.model.frames[f].parentFrame)
        return f != 0

    def _q(self, q: ArrayLike) -> Array:
        return vector("q", q, self.nq)

    def pose(self, q: ArrayLike, data: pin.Data | None = None) -> pin.SE3:
        """The pose ``oMe`` of R_e in the world at configuration ``q`` (forward kinematics)."""
        data = self.data() if data is None else data
        pin.forwardKinematics(self.model, data, self._q(q))
        return pin.updateFramePlacement(self.model, data, self.frame_id).copy()

    def jacobian(self, q: ArrayLike, data: pin.Data | None = None) -> Array:
        """The LOCAL frame Jacobian of R_e, (6, nv): ``J @ q_dot`` is the twist ``[v, w]`` in R_e."""
        data = self.data() if data is None else data
        J = pin.computeFrameJacobian(self.model, data, self._q(q), self.frame_id, pin.LOCAL)
        return np.array(J)

    def kinematics(self, q: Array, data: pin.Data) -> tuple[pin.SE3, Array]:
        """``(oMe, J)`` of :meth:`pose` and :meth:`jacobian` in one pass, for a checked ``q`` (nq,).

        One forward pass (``computeJointJacobians``) serves both; ``q`` is not validated
        (the control loop validates it once per step).
        """
        pin.computeJointJacobians(self.model, data, q)
        oMe = pin.updateFramePlacement(self.model, data, self.frame_id).copy()
        return oMe, pin.getFrameJacobian(self.model, data, self.frame_id, pin.LOCAL)

    def placed(self, base: pin.SE3) -> Robot:
        """A copy of this robot with its base at ``base`` in the world (this one is unchanged).

        Every joint and frame attached to the universe is moved by ``base * self.base^-1``.
        """
        base = pose("base", base)
        delta = base * self.base.inverse()
        model = pin.Model(self.model)
        for j in range(1, model.njoints):
            if model.parents[j] == 0:
                model.jointPlacements[j] = delta * model.jointPlacements[j]
        for i in range(1, len(model.frames)):  # frame 0 is the universe itself
            if model.frames[i].parentJoint == 0:
                model.frames[i].placement = delta * model.frames[i].placement
        return dataclasses.replace(self, model=model, base=base)

    def limit_violation(self, q: ArrayLike) -> float:
        """The largest amount by which ``q`` exceeds its position limits [m or rad]; 0 if within."""
        q = self._q(q)
        return float(max(0.0, np.max(self.q_min - q), np.max(q - self.q_max)))

    def within_limits(self, q: ArrayLike, tol: float = 0.0) -> bool:
        """True if ``q`` is within its position limits, up to ``tol`` [m or rad]."""
        return self.limit_violation(q) <= non_negative("tol", tol)


def _hexapod() -> tuple[pin.Model, Array, str, tuple[str, ...]]:
    xml = resources.files("qpucm.robots").joinpath("hexapod.urdf").read_text(encoding="utf-8")
    return pin.buildModelFromXML(xml), np.zeros(6), xml, ()


def with_tool(robot: Robot, tool: Tool | None) -> Robot:
    """``robot`` with a frame "tool_tip" at ``tool.tip`` in R_e (``robot`` itself if ``tool`` is None)."""
    if tool is None:
        return robot
    if not isinstance(tool, Tool):
        raise InvalidArgumentError("tool", "a qpucm Tool or None", tool)
    model = pin.Model(robot.model)
    mount = model.frames[robot.frame_id]
    tip = mount.placement * pin.SE3(np.eye(3), np.asarray(tool.tip, dtype=float))
    tip_id = model.addFrame(pin.Frame(TOOL_TIP, mount.parentJoint, robot.frame_id, tip, pin.FrameType.OP_FRAME))
    return dataclasses.replace(robot, model=model, tool=tool, tip_frame_id=tip_id)


def load(name: str, tool: Tool | None = None, base: pin.SE3 | None = None) -> Robot:
    """The robot ``name`` (one of :data:`ROBOTS`), optionally with a tool and a base placement.

    With ``tool``, a frame "tool_tip" is added at ``tool.tip`` in R_e. With ``base``, the robot's
    base is placed there in the world (see :meth:`Robot.placed`).

    Raises:
        UnknownNameError: ``name`` is not in :data:`ROBOTS` (the message lists them).
    """
    if not isinstance(name, str) or name not in ROBOTS:
        raise UnknownNameError("name", name, list(ROBOTS))
    if tool is not None and not isinstance(tool, Tool):
        raise InvalidArgumentError("tool", "a qpucm Tool or None", tool)
    if name == "hexapod":
        model, q_nominal, urdf, package_dirs = _hexapod()
    else:
        from .catalog import arm_model, arm_urdf

        model, q_nominal = arm_model(name)
        urdf, package_dirs = arm_urdf(name)
    robot = Robot(
        name=name,
        model=model,
        frame_id=model.getFrameId(TOOL_MOUNT),
        q_min=model.lowerPositionLimit,
        q_max=model.upperPositionLimit,
        v_max=model.velocityLimit,
        q_nominal=q_nominal,
        urdf=urdf,
        package_dirs=package_dirs,
    )
    robot = with_tool(robot, tool)
    return robot if base is None else robot.placed(base)
