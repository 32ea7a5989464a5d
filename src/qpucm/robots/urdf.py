"""Any fixed-base arm from a URDF: :func:`from_urdf`.

The arm's frame ``mount_frame`` composed with ``mount`` becomes R_e ("tool_mount"), the frame that
carries the tool. The kinematic tree is read at once, the collision meshes only when a clearance
task asks for them (:class:`~qpucm.robots.RobotClearance`, from the URDF text the robot keeps).
Continuous joints become revolute joints on their URDF range, else on [-2 pi, 2 pi] (two turns),
so that every joint is one coordinate with a position range (nq = nv, as the joint-limit bounds need).

The nominal configuration is the SRDF's reference configuration if one is given, else the middle
of the joint ranges; either is then nudged toward good manipulability (:func:`nominal_configuration`).
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .._array import Array
from .._validate import pose, vector
from ..errors import InvalidArgumentError, UnknownNameError
from ..geometry.tool import Tool
from .robot import TOOL_MOUNT, Robot, with_tool

#: Range given to a continuous joint that has none in its URDF [rad]: two turns, centred on 0.
CONTINUOUS_RANGE = 2 * math.pi
#: Gradient steps of :func:`nominal_configuration`, and the largest joint motion of one [rad or m].
NUDGE_STEPS = 10
NUDGE_STEP = 0.1
#: The nudge keeps every joint this fraction of its range away from each limit.
NUDGE_MARGIN = 0.1
#: Joint types a serial arm may have: one coordinate each (continuous ones are made revolute).
_ONE_DOF = {"revolute", "prismatic", "continuous", "fixed"}


def _urdf_text(path: str | os.PathLike[str]) -> tuple[str, ET.Element]:
    """The text of the URDF at ``path`` and its root element; errors name ``path``."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, TypeError, UnicodeDecodeError) as err:
        raise InvalidArgumentError("path", "a readable URDF file", f"{path} ({err})") from None
    try:
        root = ET.fromstring(text)
    except ET.ParseError as err:
        raise InvalidArgumentError("path", "a URDF file that parses as XML", f"{path} ({err})") from None
    if root.tag != "robot":
        raise InvalidArgumentError("path", "a URDF file (root element <robot>)", f"{path} (root <{root.tag}>)")
    return text, root


def _arm_tree(path: str | os.PathLike[str]) -> tuple[ET.Element, list[str]]:
    """The URDF at ``path`` with its continuous joints made revolute (see the module docstring),
    and the names of those that had no ``<limit>`` (no velocity limit: inf, as Pinocchio's)."""
    _, root = _urdf_text(path)
    unlimited = []
    for joint in root.findall("joint"):  # not the <joint> of a <transmission>
        kind = joint.get("type")
        if kind not in _ONE_DOF:
            raise InvalidArgumentError(
                "path",
                "a fixed-base arm (revolute, prismatic, continuous or fixed joints)",
                f"{path} (joint {joint.get('name')!r} is {kind!r})",
            )
        if kind == "continuous":
            joint.set("type", "revolute")
            limit = joint.find("limit")
            if limit is None:  # urdfdom reads no "inf": 0 here, inf once built
                limit = ET.SubElement(joint, "limit", effort="0", velocity="0")
                unlimited.append(str(joint.get("name")))
            limit.set("lower", limit.get("lower", repr(-CONTINUOUS_RANGE)))
            limit.set("upper", limit.get("upper", repr(CONTINUOUS_RANGE)))
    return root, unlimited


def _floats(text: str | None, default: str) -> Array:
    return np.array([float(x) for x in (text or default).split()], dtype=float)


def _lock(joint: ET.Element, value: float) -> None:
    """Make ``joint`` (revolute or prismatic) fixed at ``value`` [rad or m]: its origin becomes
    ``origin * motion(value)``."""
    origin = joint.find("origin")
    if origin is None:
        origin = ET.SubElement(joint, "origin")
    axis_el = joint.find("axis")
    axis = _floats(None if axis_el is None else axis_el.get("xyz"), "1 0 0")
    axis = axis / np.linalg.norm(axis)
    M = pin.SE3(pin.rpy.rpyToMatrix(_floats(origin.get("rpy"), "0 0 0")), _floats(origin.get("xyz"), "0 0 0"))
    if joint.get("type") == "prismatic":
        M = M * pin.SE3(np.eye(3), value * axis)
    else:
        M = M * pin.SE3(pin.exp3(value * axis), np.zeros(3))
    origin.set("xyz", " ".join(repr(float(x)) for x in M.translation))
    origin.set("rpy", " ".join(repr(float(x)) for x in pin.rpy.matrixToRpy(M.rotation)))
    joint.set("type", "fixed")


def _build(root: ET.Element, unlimited: list[str], path: str | os.PathLike[str]) -> pin.Model:
    try:
        model = pin.buildModelFromXML(ET.tostring(root, encoding="unicode"))
    except Exception as err:  # noqa: BLE001 - Pinocchio raises ValueError or RuntimeError
        raise InvalidArgumentError("path", "a URDF that Pinocchio can parse", f"{path} ({err})") from None
    for name in unlimited:
        if model.existJointName(name):
            v = model.joints[model.getJointId(name)].idx_v
            model.velocityLimit[v] = model.effortLimit[v] = np.inf
    return model


def _frame_id(model: pin.Model, name: str) -> int:
    """The index of the frame ``name`` (its BODY frame when a link and a joint share the name)."""
    matches = [i for i, f in enumerate(model.frames) if f.name == name]
    if not matches:
        bodies = [f.name for f in model.frames if f.type == pin.FrameType.BODY]
        raise UnknownNameError("mount_frame", name, bodies)
    bodies = [i for i in matches if model.frames[i].type == pin.FrameType.BODY]
    return (bodies or matches)[0]


def _reference(model: pin.Model, srdf: str | os.PathLike[str], reference: str | None) -> Array:
    """The SRDF's reference configuration ``reference`` (default: the first) for ``model``."""
    if not Path(srdf).is_file():
        raise InvalidArgumentError("srdf", "an existing SRDF file", str(srdf))
    try:
        pin.loadReferenceConfigurations(model, str(srdf), False)
    except Exception as err:  # noqa: BLE001 - Pinocchio raises RuntimeError or ValueError
        raise InvalidArgumentError("srdf", "an SRDF file Pinocchio can read", f"{srdf} ({err})") from None
    names = [item.key() for item in model.referenceConfigurations]
    if not names:
        raise InvalidArgumentError("srdf", "an SRDF with a <group_state> (a reference configuration)", str(srdf))
    name = names[0] if reference is None else reference
    if name not in names:
        raise UnknownNameError("reference", name, names)
    return np.array(model.referenceConfigurations[name], dtype=float)


def manipulability(model: pin.Model, data: pin.Data, frame_id: int, q: Array) -> float:
    """Yoshikawa's measure of frame ``frame_id`` at ``q``: the product of the singular values of
    its LOCAL Jacobian (SI units; 0 at a singularity), over min(6, nv) of them."""
    J = pin.computeFrameJacobian(model, data, q, frame_id, pin.LOCAL)
    return float(np.prod(np.linalg.svd(J, compute_uv=False)[: min(6, model.nv)]))


def nominal_configuration(model: pin.Model, frame_id: int, q0: ArrayLike) -> Array:
    """``q0`` nudged toward good manipulability of frame ``frame_id``, within the joint limits.

    ``NUDGE_STEPS`` ascent steps on ``log`` of :func:`manipulability` (forward differences, so that
    the step leaves a singularity, where the gradient of a smooth measure vanishes), each moving
    the joints by at most ``NUDGE_STEP``, kept ``NUDGE_MARGIN`` of each range inside the limits,
    and taken only if it raises the measure. Deterministic.
    """
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    margin = NUDGE_MARGIN * (hi - lo)
    lo, hi = lo + margin, hi - margin
    data = model.createData()

    def score(q: Array) -> float:
        return math.log(max(manipulability(model, data, frame_id, q), 1e-300))

    q = np.clip(np.array(q0, dtype=float), lo, hi)
    f = score(q)
    h = 1e-3
    for _ in range(NUDGE_STEPS):
        grad = np.array([(score(q + h * e) - f) / h for e in np.eye(model.nv)])
        if not np.all(np.isfinite(grad)) or not grad.any():
            break
        step = NUDGE_STEP * grad / np.abs(grad).max()
        for _ in range(5):  # halve the step until the measure rises
            trial = np.clip(q + step, lo, hi)
            f_trial = score(trial)
            if f_trial > f:
                q, f = trial, f_trial
                break
            step /= 2
        else:
            break
    return q


def mount_pose(offset_mm: ArrayLike = (0.0, 0.0, 0.0), rpy_deg: ArrayLike = (0.0, 0.0, 0.0)) -> pin.SE3:
    """The pose of R_e in the mount frame from an offset [mm] and roll-pitch-yaw angles [deg]
    (``R = Rz(yaw) Ry(pitch) Rx(roll)``, as URDF's ``rpy``)."""
    t = np.asarray(offset_mm, dtype=float).reshape(3) * 1e-3
    rpy = np.radians(np.asarray(rpy_deg, dtype=float).reshape(3))
    return pin.SE3(pin.rpy.rpyToMatrix(rpy), t)


def from_urdf(
    path: str | os.PathLike[str],
    mount_frame: str,
    mount: pin.SE3 | None = None,
    locked_joints: Sequence[str] = (),
    package_dirs: Sequence[str | os.PathLike[str]] = (),
    *,
    srdf: str | os.PathLike[str] | None = None,
    reference: str | None = None,
    q_nominal: ArrayLike | None = None,
    name: str | None = None,
    tool: Tool | None = None,
    base: pin.SE3 | None = None,
) -> Robot:
    """The fixed-base arm of the URDF at ``path``, carrying the tool on R_e = ``mount_frame * mount``.

    Args:
        path: the URDF file.
        mount_frame: a frame (link or joint) of the URDF; R_e is ``mount`` in it.
        mount: the pose of R_e in ``mount_frame`` [m] (default identity). The tool's +y (R_e)
            is its shaft axis: turn ``mount`` so that it points along the arm's last link.
        locked_joints: joints held fixed (e.g. a gripper's), at their reference value (SRDF) or
            else at 0 clipped into their range.
        package_dirs: directories holding ``package://`` resources (and relative mesh paths; the
            URDF's own directory is searched last): the collision meshes, read only by a
            clearance task (:class:`~qpucm.robots.RobotClearance`).
        srdf: an SRDF whose reference configuration is the nominal one (``reference``, default
            its first ``group_state``); without it, the middle of the joint ranges.
        q_nominal: the nominal configuration as is (no SRDF, no nudge), (nq,) [rad or m].
        name: the robot's name (default the URDF file's stem).
        tool, base: as in :func:`qpucm.robots.load`.

    Raises:
        InvalidArgumentError: naming the argument: ``path`` (unreadable, not XML, not a URDF
            Pinocchio parses, a floating or planar joint, a joint without range), ``mount_frame``
            (no such frame; the message lists the links), ``locked_joints`` (no such joint),
            ``mount``, ``srdf``, ``reference``, ``q_nominal``.
    """
    if not isinstance(mount_frame, str):
        raise InvalidArgumentError("mount_frame", "the name of a frame (str)", mount_frame)
    mount = pin.SE3.Identity() if mount is None else pose("mount", mount)
    if isinstance(locked_joints, str) or not all(isinstance(j, str) for j in locked_joints):
        raise InvalidArgumentError("locked_joints", "a sequence of joint names", locked_joints)
    if isinstance(package_dirs, (str, os.PathLike)):
        package_dirs = [package_dirs]
    for d in package_dirs:
        if not Path(d).is_dir():
            raise InvalidArgumentError("package_dirs", "existing directories", str(d))
    root, unlimited = _arm_tree(path)
    full = _build(root, unlimited, path)
    q_ref = None if srdf is None else _reference(full, srdf, reference)
    missing = [j for j in locked_joints if not full.existJointName(j)]
    if missing:
        raise UnknownNameError("locked_joints", missing[0], list(full.names)[1:])
    if locked_joints:
        hold = np.clip(pin.neutral(full), full.lowerPositionLimit, full.upperPositionLimit) if q_ref is None else q_ref
        joints = {str(j.get("name")): j for j in root.findall("joint")}
        for name_ in locked_joints:
            _lock(joints[name_], float(hold[full.joints[full.getJointId(name_)].idx_q]))
        model = _build(root, unlimited, path)
    else:
        model = full
    if q_ref is not None:  # the reference of the joints left
        q_ref = q_ref[[full.joints[full.getJointId(n)].idx_q for n in list(model.names)[1:]]]
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    for j in range(1, model.njoints):
        i = model.joints[j].idx_q
        if not (np.isfinite(lo[i]) and np.isfinite(hi[i]) and lo[i] < hi[i]):
            raise InvalidArgumentError(
                "path", "joints with a finite range (lower < upper)", f"{path} (joint {model.names[j]!r})"
            )
    parent = _frame_id(model, mount_frame)
    if model.existFrame(TOOL_MOUNT):
        raise InvalidArgumentError("path", f"a URDF without a frame named {TOOL_MOUNT!r} (qpucm adds it)", path)
    frame = model.frames[parent]
    frame_id = model.addFrame(
        pin.Frame(TOOL_MOUNT, frame.parentJoint, parent, frame.placement * mount, pin.FrameType.OP_FRAME)
    )
    if q_nominal is not None:
        nominal = vector("q_nominal", q_nominal, model.nq)
        if np.any(nominal < lo) or np.any(nominal > hi):
            raise InvalidArgumentError("q_nominal", "a configuration within the joint limits", q_nominal)
    else:
        start = (lo + hi) / 2 if q_ref is None else np.clip(q_ref, lo, hi)
        nominal = nominal_configuration(model, frame_id, start)
    robot = Robot(
        name=Path(path).stem if name is None else name,
        model=model,
        frame_id=frame_id,
        q_min=lo,
        q_max=hi,
        v_max=model.velocityLimit,
        q_nominal=nominal,
        urdf=ET.tostring(root, encoding="unicode"),
        package_dirs=(*(str(d) for d in package_dirs), str(Path(path).resolve().parent)),
    )
    robot = with_tool(robot, tool)
    return robot if base is None else robot.placed(base)


@dataclass(frozen=True)
class UrdfArm:
    """A URDF arm as the command line (``--robot FILE.urdf``) and scenario files (``[robot]``)
    describe it; :meth:`load` builds it with :func:`from_urdf`.

    Attributes:
        path: the URDF file.
        mount_frame: the frame R_e is attached to.
        mount_offset_mm: R_e's origin in ``mount_frame`` [mm].
        mount_rpy_deg: R_e's roll, pitch, yaw in ``mount_frame`` [deg] (see :func:`mount_pose`).
        locked_joints: joints held fixed.
        package_dirs: directories holding the URDF's ``package://`` meshes (see :func:`from_urdf`).
    """

    path: str
    mount_frame: str
    mount_offset_mm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    mount_rpy_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)
    locked_joints: tuple[str, ...] = ()
    package_dirs: tuple[str, ...] = ()

    def load(self, tool: Tool | None = None) -> Robot:
        """The arm, with ``tool`` (see :func:`from_urdf`); its base at the world's origin."""
        mount = mount_pose(self.mount_offset_mm, self.mount_rpy_deg)
        return from_urdf(self.path, self.mount_frame, mount, self.locked_joints, self.package_dirs, tool=tool)

    def table(self) -> dict[str, object]:
        """This arm as a scenario file's ``[robot]`` table (the file's path made absolute): what a run
        folder's ``run.json`` records, for the replay to build the arm again."""
        return {
            "urdf": os.path.abspath(self.path),
            "mount_frame": self.mount_frame,
            "mount_offset_mm": list(self.mount_offset_mm),
            "mount_rpy_deg": list(self.mount_rpy_deg),
            "locked_joints": list(self.locked_joints),
            "package_dirs": [os.path.abspath(d) for d in self.package_dirs],
        }

    def __str__(self) -> str:
        return self.path
