"""The robot ``qpucm serve-sim`` simulates: a pose (no robot) or a joint configuration, moved by the commands
the link accepts, exactly as :func:`qpucm.simulate` moves it."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .._validate import choice, positive
from ..robots import ROBOTS, Robot, load
from . import protocol as P

__all__ = ["SimRobot"]


class SimRobot:
    """The simulated robot: a pose (no robot) or a joint configuration, and its velocity limits.

    Args:
        robot: "none", "hexapod" or "panda".
        max_linear_speed, max_angular_speed: without a robot, the largest ``||v||`` [m/s] and
            ``||omega||`` [rad/s] accepted (the scenarios' defaults, 0.05 and 1).
    """

    def __init__(self, robot: str, max_linear_speed: float = 0.05, max_angular_speed: float = 1.0) -> None:
        self.name = choice("robot", robot, ("none", *ROBOTS))
        self.max_linear_speed = positive("max_linear_speed", max_linear_speed)
        self.max_angular_speed = positive("max_angular_speed", max_angular_speed)
        self.robot: Robot | None = None if robot == "none" else load(robot)
        self.oMe = pin.SE3.Identity()
        self.q = None if self.robot is None else self.robot.q_nominal.copy()
        self._data = None if self.robot is None else self.robot.data()
        self.initialised = False

    @property
    def size(self) -> int:
        """The size of a command: 6 (a twist) or the robot's nv."""
        return 6 if self.robot is None else self.robot.nv

    def check_start(self, start: tuple[float, ...], base: tuple[float, ...]) -> None:
        """Raise :class:`~qpucm.link.protocol.ProtocolError` naming the field unless ``start`` (a
        pose, or nq joint positions; may be empty) and ``base`` (a pose; empty without a robot or to
        keep the base) are valid for this robot. Changes nothing."""
        if self.robot is None:
            if base:
                raise P.ProtocolError("malformed", "hello.base: robot 'none' has no base; send none")
            if start:
                P.pose_from_wire(start, "hello.start")
            return
        if base:
            P.pose_from_wire(base, "hello.base")
        if start and (len(start) != self.robot.nq or not P.finite(start)):
            raise P.ProtocolError(
                "malformed",
                f"hello.start: expected {self.robot.nq} finite joint positions [rad or m], got {len(start)} values"
                + ("" if P.finite(start) else " with NaN or inf"),
            )

    def reset(self, start: tuple[float, ...], base: tuple[float, ...]) -> None:
        """Place the robot's base (12 floats) and put it at ``start`` (a pose, 12 floats, or q,
        clipped to the joint limits). Checks both first (:meth:`check_start`): on an error nothing
        has changed."""
        self.check_start(start, base)
        if self.robot is None:
            self.oMe = P.pose_from_wire(start, "hello.start")
            return
        if base:
            self.robot = self.robot.placed(P.pose_from_wire(base, "hello.base"))
            self._data = self.robot.data()
        self.q = np.clip(np.asarray(start, dtype=float), self.robot.q_min, self.robot.q_max)

    def check(self, v: tuple[float, ...]) -> tuple[str, str] | None:
        """None if ``v`` is a valid command, else ``(reason, text)``."""
        if len(v) != self.size:
            return "bad_command", f"velocity of size {len(v)}, expected {self.size}"
        if not P.finite(v):
            return "nonfinite", "velocity with NaN or inf"
        a = np.asarray(v)
        if self.robot is None:
            lin, ang = float(np.linalg.norm(a[:3])), float(np.linalg.norm(a[3:]))
            if lin > self.max_linear_speed * (1 + 1e-9) or ang > self.max_angular_speed * (1 + 1e-9):
                return "over_limit", (
                    f"twist |v| {lin:.3g} m/s, |w| {ang:.3g} rad/s beyond "
                    f"{self.max_linear_speed:g} m/s, {self.max_angular_speed:g} rad/s"
                )
        else:
            over = np.abs(a) > self.robot.v_max * (1 + 1e-9)
            if np.any(over):
                j = int(np.argmax(over))
                return "over_limit", f"joint {j} velocity {a[j]:.3g} beyond its limit {self.robot.v_max[j]:.3g}"
        return None

    def integrate(self, v: np.ndarray, h: float) -> None:
        """Move with velocity ``v`` for ``h`` [s], exactly as :func:`qpucm.simulate` does (plus the
        joint position limits, which a real robot enforces)."""
        if self.robot is None:
            self.oMe = self.oMe * pin.exp6(v * h)
        else:
            assert self.q is not None
            q = pin.integrate(self.robot.model, self.q, v * h)
            self.q = np.clip(q, self.robot.q_min, self.robot.q_max)

    def pose(self) -> pin.SE3:
        """The pose ``oMe`` of R_e in the world."""
        if self.robot is None:
            return self.oMe
        assert self.q is not None
        return self.robot.pose(self.q, self._data)
