"""What every task evaluates to, and the base class of all tasks.

Sign convention (for every task): a task has a *feature* ``f(oMe)`` whose rate
under the end-effector twist ``v_e`` (in R_e, Pinocchio's LOCAL convention) is

    d f / dt = J(oMe) v_e,

and a *target* rate ``f_dot*``. A backend asks ``J v_e = f_dot*`` (equality) or
``lower <= G v_e <= upper`` (bounds). Tasks know neither their priority nor the
backend: a hierarchy stacks their records.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import NamedTuple

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ..geometry import vec3

Array = NDArray[np.float64]


class Bounds(NamedTuple):
    """Inequality rows ``lower <= G v_e <= upper`` (``G``: k x 6; entries may be +-inf)."""

    G: Array
    lower: Array
    upper: Array


class TaskRecord(NamedTuple):
    """One task evaluated at one state: all a backend reads.

    Attributes:
        name: the task's name ("rcm", "ucm", "approach", "path_following").
        error: the task error (m,), in the task's own frame (see the task).
        jacobian: ``J`` (m x 6): rate of the task rows per unit twist ``v_e`` (in R_e).
        target: desired rate of the rows (m,), ``J v_e = target`` is asked.
        damping: fixed damping ``mu`` this level asks for (0: none).
        weight: the level's weight ``w`` in [0, 1] (1: plain task). A level is solved as
            ``min w^2 ||J v - target||^2 + mu^2 ||v||^2`` over what the levels above
            leave free; with ``mu > 0`` the command is continuous in ``w`` and the
            level vanishes at ``w = 0``.
        bounds: optional inequality rows on ``v_e`` (used by the QP backend).
        status: "ok", or what was degenerate when it was evaluated.
    """

    name: str
    error: Array
    jacobian: Array
    target: Array
    damping: float = 0.0
    weight: float = 1.0
    bounds: Bounds | None = None
    status: str = "ok"

    @property
    def rows(self) -> int:
        """Number of equality rows ``m``."""
        return int(self.jacobian.shape[0])


class Task(ABC):
    """A task: an error to regulate with a Jacobian w.r.t. the end-effector twist."""

    name: str = "task"

    @abstractmethod
    def evaluate(self, oMe: pin.SE3) -> TaskRecord:
        """The record a backend reads at pose ``oMe`` (end-effector in the world)."""

    def error(self, oMe: pin.SE3) -> Array:
        """The task error at ``oMe``, as the paper defines it."""
        return self.evaluate(oMe).error

    def feature(self, oMe: pin.SE3) -> Array:
        """The quantity whose rate :meth:`jacobian` gives (by default the error)."""
        return self.error(oMe)

    def jacobian(self, oMe: pin.SE3) -> Array:
        """``d feature / dt = jacobian @ v_e`` (rows x 6), ``v_e`` in R_e."""
        return self.evaluate(oMe).jacobian


def orthonormal_complement(u: Array) -> Array:
    """A 3x2 matrix whose columns are an orthonormal basis of the plane normal to unit ``u``."""
    a = np.zeros(3)
    a[int(np.argmin(np.abs(u)))] = 1.0
    b1 = a - (a @ u) * u
    b1 /= np.linalg.norm(b1)
    return np.column_stack((b1, vec3.cross_array(u, b1)))
