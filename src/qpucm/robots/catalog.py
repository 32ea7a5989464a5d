"""The fixed-base arms of example-robot-data, each with its tool mount (see :data:`ARMS`).

R_e is the arm's flange frame turned so that the tool's +y (its shaft, R_e) points along the
arm's last joint axis, away from the wrist: ``Arm.axis`` names the flange's axis that becomes
R_e's +y. docs/backends-and-robots.md has the table of these choices.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from functools import cache

import numpy as np
import pinocchio as pin

from .._array import Array
from .robot import Robot

#: R_e in the flange frame, per flange axis that becomes R_e's +y (a pure rotation).
_TURNS: dict[str, Array] = {
    "+x": pin.exp3(np.array([0.0, 0.0, -np.pi / 2])),
    "-x": pin.exp3(np.array([0.0, 0.0, np.pi / 2])),
    "+y": np.eye(3),
    "-y": pin.exp3(np.array([0.0, 0.0, np.pi])),
    "+z": pin.exp3(np.array([np.pi / 2, 0.0, 0.0])),
    "-z": pin.exp3(np.array([-np.pi / 2, 0.0, 0.0])),
}


@dataclass(frozen=True)
class Arm:
    """An arm of example-robot-data: where its files are and how the tool is mounted.

    Attributes:
        urdf: the URDF, relative to example-robot-data's ``robots`` directory.
        flange: the frame R_e is attached to.
        axis: the flange's axis ("+z", "-y", ...) along the last link, which becomes R_e's +y.
        srdf: the SRDF holding the reference configuration ``reference``, if any.
        reference: the name of that configuration (a ``group_state``).
        locked: joints held fixed (grippers), at their reference value, else 0.
        q_nominal: a hand-picked nominal configuration (used as is), if any.
    """

    urdf: str
    flange: str
    axis: str
    srdf: str | None = None
    reference: str | None = None
    locked: tuple[str, ...] = ()
    q_nominal: tuple[float, ...] | None = None

    @property
    def mount(self) -> pin.SE3:
        """The pose of R_e in the flange frame (a rotation only)."""
        return pin.SE3(_TURNS[self.axis], np.zeros(3))


#: The Panda's "ready" configuration (Franka's), its nominal one [rad].
PANDA_READY = (0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4)

_UR = "ur_description/urdf/"
#: Every fixed-base arm of example-robot-data, by the name :func:`qpucm.robots.load` takes. Left
#: out: the legged robots, humanoids (and Talos's arm), mobile bases, hands and fingers, the
#: gripper variants (ur3_gripper, ur5_gripper, bravo7_gripper: the tool replaces the gripper),
#: the dual-arm Baxter and the 2-DoF toys (double pendulum, asr_twodof).
ARMS: dict[str, Arm] = {
    "panda": Arm(
        "panda_description/urdf/panda.urdf",
        "panda_link8",
        "+z",
        locked=("panda_finger_joint1", "panda_finger_joint2"),
        q_nominal=PANDA_READY,
    ),
    "ur3": Arm(_UR + "ur3_robot.urdf", "tool0", "+z"),
    "ur3_limited": Arm(_UR + "ur3_joint_limited_robot.urdf", "tool0", "+z"),
    "ur5": Arm(_UR + "ur5_robot.urdf", "tool0", "+z"),
    "ur5_limited": Arm(_UR + "ur5_joint_limited_robot.urdf", "tool0", "+z"),
    "ur10": Arm(_UR + "ur10_robot.urdf", "tool0", "+z"),
    "ur10_limited": Arm(_UR + "ur10_joint_limited_robot.urdf", "tool0", "+z"),
    "kinova": Arm(
        "kinova_description/robots/kinova.urdf",
        "j2s6s200_end_effector",
        "+x",
        srdf="kinova_description/srdf/kinova.srdf",
        reference="arm_up",
    ),
    "xarm7": Arm(
        "xarm_description/urdf/xarm7.urdf",
        "link_eef",
        "+z",
        srdf="xarm_description/srdf/xarm7.srdf",
        reference="home",
    ),
    "z1": Arm(
        "z1_description/urdf/z1.urdf",
        "link06",
        "+x",
        srdf="z1_description/srdf/z1.srdf",
        reference="arm_up",
        locked=("jointGripper",),
    ),
    "bravo7": Arm(
        "bravo7_description/urdf/bravo7_no_ee.urdf",
        "link7",
        "+z",
        srdf="bravo7_description/srdf/bravo7_no_ee.srdf",
        reference="standing",
    ),
    "so100": Arm("so_arm_description/urdf/so100.urdf", "gripper", "-y", locked=("gripper",)),
    "so101": Arm("so_arm_description/urdf/so101.urdf", "gripper_link", "-z", locked=("gripper",)),
}


def robots_dir() -> str:
    """example-robot-data's ``robots`` directory (where ``Arm.urdf`` and ``Arm.srdf`` are)."""
    import example_robot_data as erd

    return str(erd.getModelPath(ARMS["ur5"].urdf))


@cache
def _arm(name: str) -> Robot:
    from .urdf import from_urdf

    arm, root = ARMS[name], robots_dir()
    return from_urdf(
        os.path.join(root, arm.urdf),
        arm.flange,
        arm.mount,
        arm.locked,
        srdf=None if arm.srdf is None else os.path.join(root, arm.srdf),
        reference=arm.reference,
        q_nominal=arm.q_nominal,
        name=name,
        package_dirs=[os.path.normpath(os.path.join(root, "..", ".."))],  # "package://example-robot-data/robots/..."
    )


def arm_model(name: str) -> tuple[pin.Model, Array]:
    """A new copy of the model (with R_e) of the arm ``name`` and its nominal configuration."""
    r = _arm(name)
    return pin.Model(r.model), r.q_nominal.copy()


def arm_urdf(name: str) -> tuple[str, tuple[str, ...]]:
    """The URDF text the model of the arm ``name`` is built from and where its meshes are."""
    r = _arm(name)
    return r.urdf, r.package_dirs
