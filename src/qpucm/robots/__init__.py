"""Robot models (hexapod, the example-robot-data arms, any URDF), inverse kinematics and
per-scenario base placement, and the robot's body against the obstacles (:class:`RobotClearance`).

SI units; poses are ``pinocchio.SE3`` in the world; R_e (frame "tool_mount") carries the tool;
Jacobians are LOCAL to R_e, as the library's twists.
"""

from .body_clearance import RobotClearance, robot_body
from .ik import UnreachablePoseError, inverse_kinematics
from .placement import base_for, place_for
from .robot import ROBOTS, Robot, load
from .urdf import UrdfArm, from_urdf, mount_pose

__all__ = [
    "ROBOTS",
    "Robot",
    "RobotClearance",
    "UnreachablePoseError",
    "UrdfArm",
    "base_for",
    "from_urdf",
    "inverse_kinematics",
    "load",
    "mount_pose",
    "place_for",
    "robot_body",
]
