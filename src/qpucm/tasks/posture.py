"""Posture: the joints move toward a configuration (joint space, robot runs only)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .._validate import finite_float, positive, vector
from ..errors import InvalidArgumentError
from ..kinematics import Kinematics
from .task import Task, TaskRecord


class PostureTask(Task):
    """Error ``e = q - q_target``, driven by ``q_dot = -gain e`` (nv rows over the joint
    velocities [rad/s or m/s]).

    The difference is Pinocchio's ``difference(model, q_target, q)`` (in the tangent space,
    also for joints whose configuration is not a plain vector).

    Args:
        model: the robot's Pinocchio model (``robot.model``).
        q_target: the configuration to move toward (nq,) [rad or m].
        gain: [1/s], > 0.
        weight: in (0, 1]; weighs the task against others sharing its level (alone in a level,
            a weight changes nothing).
    """

    name = "posture"
    space = "joint"

    def __init__(self, model: pin.Model, q_target: ArrayLike, gain: float = 1.0, weight: float = 1.0) -> None:
        if not isinstance(model, pin.Model):
            raise InvalidArgumentError("model", "a pinocchio.Model (robot.model)", model)
        self.model = model
        self.q_target = vector("q_target", q_target, model.nq)
        self.gain = positive("gain", gain)
        self.weight = finite_float("weight", weight)
        if not 0.0 < self.weight <= 1.0:
            raise InvalidArgumentError("weight", "a number in (0, 1]", weight)
        self._J = np.eye(model.nv)

    def evaluate(self, k: Kinematics) -> TaskRecord:
        if k.q is None:
            raise InvalidArgumentError("k.q", "a joint configuration: the posture task needs a robot", k.q)
        e = pin.difference(self.model, self.q_target, k.q)
        return TaskRecord(self.name, e, self._J, -self.gain * e, weight=self.weight, space="joint")
