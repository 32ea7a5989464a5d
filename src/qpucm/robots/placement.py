"""Base placements that put a scenario's start pose in the middle of a robot's workspace."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from .._validate import pose
from ..errors import InvalidArgumentError
from ..geometry.tool import Tool
from .ik import UnreachablePoseError, inverse_kinematics
from .robot import ROBOTS, Robot, load, with_tool
from .urdf import UrdfArm

if TYPE_CHECKING:
    from ..scenario import Scenario


def _robot(robot: str | Robot | UrdfArm, tool: Tool | None = None) -> Robot:
    """The robot ``robot`` with ``tool``: a Robot that has a tool keeps its frames."""
    if isinstance(robot, Robot):
        return robot if robot.tool is not None else with_tool(robot, tool)
    if isinstance(robot, UrdfArm):
        return robot.load(tool)
    if isinstance(robot, str):
        return load(robot, tool=tool)
    raise InvalidArgumentError("robot", f"a robot name (one of {', '.join(ROBOTS)}), a Robot or a UrdfArm", robot)


def base_for(robot: str | Robot | UrdfArm, start: pin.SE3) -> pin.SE3:
    """The base placement (world) that puts R_e exactly at ``start`` at the nominal configuration.

    ``base = start * oMe(q_nominal)^-1``, with ``oMe`` taken relative to the robot's own base.
    """
    r = _robot(robot)
    start = pose("start", start)
    base_M_e = r.base.inverse() * r.pose(r.q_nominal)
    return start * base_M_e.inverse()


def place_for(
    robot: str | Robot | UrdfArm,
    scenario: Scenario,
    tool: Tool | None = None,
    base: pin.SE3 | None = None,
) -> tuple[Robot, NDArray[np.float64]]:
    """The robot placed for ``scenario`` and its start configuration (IK of ``scenario.start``).

    The base is ``base`` if given, else :func:`base_for` the scenario's start pose; ``tool``
    defaults to ``scenario.tool`` (it adds the "tool_tip" frame, also to a ``Robot`` without a
    tool). A :class:`~qpucm.robots.urdf.UrdfArm` is loaded first.

    Raises:
        UnreachablePoseError: the start pose is out of reach (e.g. with a user's ``base``).
    """
    start = pose("scenario.start", getattr(scenario, "start", None))
    tool = getattr(scenario, "tool", None) if tool is None else tool
    r = _robot(robot, tool)  # a Robot given as such keeps its own frames
    r = r.placed(base_for(r, start) if base is None else base)
    try:
        return r, inverse_kinematics(r, start, q0=r.q_nominal)
    except UnreachablePoseError as e:
        raise UnreachablePoseError(e.robot, e.position, e.angle, e.q, "scenario.start") from None
