"""Robot models (hexapod, Panda), inverse kinematics and per-scenario base placement.

SI units; poses are ``pinocchio.SE3`` in the world; R_e (frame "tool_mount") carries the tool;
Jacobians are LOCAL to R_e, as the library's twists.
"""

from .ik import UnreachablePoseError, inverse_kinematics
from .placement import base_for, place_for
from .robot import ROBOTS, Robot, load

__all__ = [
    "ROBOTS",
    "Robot",
    "UnreachablePoseError",
    "base_for",
    "inverse_kinematics",
    "load",
    "place_for",
]
