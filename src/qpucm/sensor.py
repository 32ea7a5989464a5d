"""A camera-like pose sensor: measurements at a set rate, with Gaussian noise and a latency.

The controller holds the last measurement between frames. Used by :func:`qpucm.simulate`
(``sensor=``, with or without a robot) and by the link client (``qpucm drive --camera-rate ...``).
On a robot the camera measures the pose of R_e only: the joints keep their encoders (see
:func:`measured_kinematics`).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from ._array import Array
from ._validate import non_negative, positive
from .command import StepErrors
from .errors import InvalidArgumentError
from .kinematics import Kinematics

if TYPE_CHECKING:
    from .robots import Robot

__all__ = ["PoseSensor", "errors_at", "measured_kinematics"]


@dataclass
class PoseSensor:
    """Pose measurements of R_e taken at ``rate`` [Hz], each available ``latency`` [s] after its capture.

    A frame captured at ``t_c = k / rate`` sees the true pose at ``t_c`` (the latest pose
    given to :meth:`measure` at or before ``t_c``; before the first one, the first one: the
    robot is at rest before a run starts) and adds noise: a translation ``N(0, position_noise^2)``
    per world axis [m] and a rotation ``exp3(N(0, orientation_noise^2) per axis)`` [rad] on the
    right (in R_e). The frame is published at ``t_c + latency``; :meth:`measure` returns the
    newest published frame (the controller holds it between frames). Noise is drawn per frame
    from ``seed``, so a run is reproducible.

    Args:
        rate: frame rate [Hz], > 0 (20 Hz in the paper's experiments).
        position_noise: standard deviation of each position coordinate [m], >= 0.
        orientation_noise: standard deviation of each rotation-vector coordinate [rad], >= 0.
        latency: delay from capture to availability [s], >= 0.
        seed: seed of the noise generator.
    """

    rate: float = 20.0
    position_noise: float = 0.0
    orientation_noise: float = 0.0
    latency: float = 0.0
    seed: int = 0
    _history: deque[tuple[float, pin.SE3]] = field(default_factory=deque, init=False, repr=False)
    _frame: pin.SE3 | None = field(default=None, init=False, repr=False)
    _last_k: int | None = field(default=None, init=False, repr=False)
    _first: pin.SE3 | None = field(default=None, init=False, repr=False)
    _rng: np.random.Generator = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self.rate = positive("rate", self.rate)
        self.position_noise = non_negative("position_noise", self.position_noise)
        self.orientation_noise = non_negative("orientation_noise", self.orientation_noise)
        self.latency = non_negative("latency", self.latency)
        if not isinstance(self.seed, int) or isinstance(self.seed, bool):
            raise InvalidArgumentError("seed", "an integer", self.seed)
        self.reset()

    def reset(self) -> None:
        """Forget every pose and frame; the noise sequence starts again from ``seed``."""
        self._history = deque()
        self._frame = None
        self._first = None
        self._rng = np.random.default_rng(self.seed)
        self._last_k = None

    def measure(self, t: float, oMe: pin.SE3) -> pin.SE3:
        """The measurement available at time ``t`` [s], given the true pose ``oMe`` at ``t``.

        Calls must come with non-decreasing ``t``.
        """
        if self._history and t < self._history[-1][0]:
            raise InvalidArgumentError("t", f"a time >= the previous one ({self._history[-1][0]})", t)
        if self._first is None:
            self._first = oMe.copy()
        self._history.append((t, oMe.copy()))
        k = math.floor((t - self.latency) * self.rate + 1e-9)  # the newest frame published by t
        if self._frame is None or self._last_k is None or k > self._last_k:
            self._frame = self._capture(k / self.rate)
            self._last_k = k
        # the history before the newest capture is no longer needed, but for the pose at it
        t_c = k / self.rate
        while len(self._history) > 1 and self._history[1][0] <= t_c + 1e-12:
            self._history.popleft()
        return self._frame.copy()

    def _capture(self, t_c: float) -> pin.SE3:
        true = self._first
        for t, M in self._history:
            if t <= t_c + 1e-12:
                true = M
            else:
                break
        assert true is not None  # set on the first call of measure
        noisy = true.copy()
        if self.position_noise > 0.0:
            noisy.translation = true.translation + self._rng.normal(0.0, self.position_noise, 3)
        if self.orientation_noise > 0.0:
            noisy.rotation = true.rotation @ pin.exp3(self._rng.normal(0.0, self.orientation_noise, 3))
        return noisy


def measured_kinematics(
    sensor: PoseSensor, t: float, robot: Robot, q: Array, data: pin.Data
) -> tuple[pin.SE3, Kinematics]:
    """``(oMe, k)`` on a robot at joint positions ``q`` (nq,) [m or rad] at time ``t`` [s]: the true pose
    ``oMe(q)`` of R_e in the world, and what the controller steps on, ``Kinematics(measured oMe, q, J_e(q))``.

    The camera gives the pose the tasks' errors are taken at (held, noisy, late: ``sensor.measure(t,
    oMe)``); the joint positions and the LOCAL Jacobian of R_e are the robot's own (its encoders, its
    model), so the joint limits bound the true configuration and the command is mapped to the joints
    where they are. ``data``: the robot's ``pinocchio.Data`` (overwritten).
    """
    oMe, J_e = robot.kinematics(q, data)
    return oMe, Kinematics(sensor.measure(t, oMe), q, J_e.copy())


def errors_at(ctrl: object, oMe: pin.SE3) -> StepErrors:
    """The errors of :class:`~qpucm.command.StepErrors` at the *true* pose ``oMe``, for a
    controller that stepped on a measurement: what a run's metrics must summarise.

    Reads the controller's tasks without advancing its state (phase, path progress).
    """
    from .controller import Controller

    if not isinstance(ctrl, Controller):
        raise InvalidArgumentError("ctrl", "a qpucm.Controller", ctrl)
    g = ctrl.rcm.geometry(oMe)
    e_app = d_pf = alpha = math.nan
    if ctrl.phase == "outside":
        e_app = float(np.linalg.norm(ctrl.approach.error(oMe)))
    else:
        d_pf = float(np.linalg.norm(ctrl.path_following.error(oMe)))
    if ctrl.scenario.mode == "ucm" and ctrl.phase == "inside":
        alpha = ctrl.ucm_weight(g.d_norm)
    return StepErrors(g.angle, g.d_norm, d_pf, e_app, alpha, ctrl.path_following.tracker.s)
