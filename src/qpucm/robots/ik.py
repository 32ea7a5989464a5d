"""Inverse kinematics of R_e within the joint limits (damped least-squares CLIK, Pinocchio)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .._array import Array
from .._validate import pose, positive, vector
from ..errors import InvalidArgumentError, QpucmError
from .robot import Robot

MAX_STEP = 1.0  # largest joint motion per iteration [m or rad]
PATIENCE = 50  # iterations allowed for the error to halve


class UnreachablePoseError(QpucmError):
    """No configuration within the joint limits reaches the target pose.

    Attributes:
        robot: the robot's name.
        position: the best residual distance between R_e and the target [m].
        angle: the best residual rotation angle between R_e and the target [rad].
        q: the configuration that reached that residual, (nq,).
        argument: the argument that gave the pose ("oMe_target", "scenario.start").
    """

    def __init__(self, robot: str, position: float, angle: float, q: Array, argument: str = "oMe_target") -> None:
        self.robot = robot
        self.position = float(position)
        self.angle = float(angle)
        self.q = q
        self.argument = argument
        super().__init__(
            f"{argument}: pose out of reach of the {robot} within its joint limits: the closest configuration found "
            f"leaves a residual of {self.position:.3e} m ({self.position * 1e3:.3g} mm) "
            f"and {self.angle:.3e} rad ({np.degrees(self.angle):.3g} deg)"
        )


def _solve(robot: Robot, target: pin.SE3, q: Array, tol: float, max_iter: int, damping: float) -> tuple[Array, Array]:
    """CLIK from ``q``: returns the last iterate and its error ``log6(oMe^-1 target)`` (LOCAL).

    Each step is a damped least-squares step (damping ``damping + E^2 / 200``, E the error norm,
    so it fades out near the solution) over the joints not held on a limit, its largest joint
    motion capped at ``MAX_STEP``, the iterate clipped to the limits. The attempt is dropped when
    the error has not halved within ``PATIENCE`` iterations (a local minimum on the limits).
    """
    model, data = robot.model, robot.data()
    history: list[float] = []
    for _ in range(max_iter):
        eMt = robot.pose(q, data).actInv(target)
        err = pin.log6(eMt).vector
        norm = float(np.linalg.norm(err))
        if norm <= tol or (len(history) >= PATIENCE and norm > 0.5 * history[-PATIENCE]):
            return q, err
        history.append(norm)
        J = -pin.Jlog6(eMt.inverse()) @ robot.jacobian(q, data)  # d err / dq
        lam = damping + 0.005 * norm**2
        free = np.ones(model.nv, dtype=bool)
        for _ in range(model.nv):  # leave out the joints on a limit that the step pushes past it
            Jf = J * free
            v = -Jf.T @ np.linalg.solve(Jf @ Jf.T + lam * np.eye(6), err)
            blocked = free & (((q <= robot.q_min) & (v < 0)) | ((q >= robot.q_max) & (v > 0)))
            if model.nq != model.nv or not blocked.any():
                break
            free &= ~blocked
        v *= min(1.0, MAX_STEP / max(float(np.abs(v).max()), 1e-300))
        q = np.clip(pin.integrate(model, q, v), robot.q_min, robot.q_max)
    eMt = robot.pose(q, data).actInv(target)
    return q, pin.log6(eMt).vector


def inverse_kinematics(
    robot: Robot,
    oMe_target: pin.SE3,
    q0: ArrayLike | None = None,
    tol: float = 1e-10,
    max_iter: int = 500,
    restarts: int = 50,
    damping: float = 1e-12,
    seed: int = 0,
) -> Array:
    """A configuration within the limits whose R_e is at ``oMe_target`` (world).

    Damped least squares on ``log6(oMe(q)^-1 * oMe_target)`` (LOCAL, metres and radians),
    each iterate clipped to ``[q_min, q_max]``. Starts from ``q0`` (default ``q_nominal``),
    then from ``restarts`` random configurations within the limits (fixed ``seed``).
    Converged when the norm of the 6-vector error is <= ``tol``.

    Raises:
        UnreachablePoseError: no start converged; it carries the best residual.
    """
    if not isinstance(robot, Robot):
        raise InvalidArgumentError("robot", "a qpucm.robots.Robot", robot)
    target = pose("oMe_target", oMe_target)
    q_start = robot.q_nominal if q0 is None else vector("q0", q0, robot.nq)
    tol = positive("tol", tol)
    damping = positive("damping", damping)
    if not isinstance(max_iter, int) or max_iter < 1:
        raise InvalidArgumentError("max_iter", "an int >= 1", max_iter)
    if not isinstance(restarts, int) or restarts < 0:
        raise InvalidArgumentError("restarts", "an int >= 0", restarts)
    rng = np.random.default_rng(seed)
    lo = np.where(np.isfinite(robot.q_min), robot.q_min, -np.pi)
    hi = np.where(np.isfinite(robot.q_max), robot.q_max, np.pi)
    best: tuple[float, Array] = (np.inf, q_start)
    for attempt in range(restarts + 1):
        start = q_start if attempt == 0 else rng.uniform(lo, hi)
        q, err = _solve(robot, target, np.clip(start, robot.q_min, robot.q_max), tol, max_iter, damping)
        if np.linalg.norm(err) <= tol:
            return q
        if np.linalg.norm(err) < best[0]:
            best = (float(np.linalg.norm(err)), q)
    q = best[1]
    oMe = robot.pose(q)
    position = np.linalg.norm(target.translation - oMe.translation)
    angle = np.linalg.norm(pin.log3(oMe.rotation.T @ target.rotation))
    raise UnreachablePoseError(robot.name, float(position), float(angle), q)
