"""What every task evaluates to, and the base class of all tasks.

Sign convention (for every task): a task has a *feature* whose rate under the command
``x`` is ``d feature / dt = J x`` and a *target* rate for it. ``x`` is the end-effector
twist ``v_e = [v, w]`` in R_e (Pinocchio's LOCAL convention) for a task of ``space``
"twist", the joint velocities for one of ``space`` "joint". A backend asks
``J x = target`` (equality rows) and ``lower <= G x <= upper`` (inequality rows).
Tasks know neither their priority nor the backend: a stack orders them, a backend
solves their records (docs/design.md, "The control pipeline").
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import ClassVar, Literal, NamedTuple

import numpy as np

from .._array import Array
from ..geometry import vec3
from ..kinematics import Kinematics

#: What a task's rows are written over: the end-effector twist, or the robot's joint velocities.
Space = Literal["twist", "joint"]


class Bounds(NamedTuple):
    """Inequality rows ``lower <= G x <= upper`` (``G``: k x n; bounds may be +-inf)."""

    G: Array
    lower: Array
    upper: Array


class TaskRecord(NamedTuple):
    """One task evaluated at one state: all a backend reads.

    Attributes:
        name: the task's name.
        error: the task error (m,), in the task's own frame (see the task).
        jacobian: ``J`` (m x n): rate of the equality rows per unit command (m may be 0).
        target: desired rate of the rows (m,): ``J x = target`` is asked.
        damping: fixed damping ``mu`` this level asks for (0: none).
        weight: the task's weight ``w`` in [0, 1] (1: plain task). A level is solved as
            ``min w^2 ||J x - target||^2 + mu^2 ||x||^2`` (plus ``w^2`` times the violation of its
            inequality rows, on the ``hqp`` backend) over what the levels above leave free; with
            ``mu > 0`` the command is continuous in ``w`` and the level vanishes at ``w = 0``.
            Tasks sharing a level are weighed against each other by it.
        bounds: inequality rows on ``x`` (``hqp`` only), or None.
        status: "ok", or what was degenerate when it was evaluated.
        space: "twist" (columns: the twist ``v_e`` in R_e) or "joint" (the joint velocities).
        note: what the step should report without degrading it (a constraint close to binding), or "".
    """

    name: str
    error: Array
    jacobian: Array
    target: Array
    damping: float = 0.0
    weight: float = 1.0
    bounds: Bounds | None = None
    status: str = "ok"
    space: Space = "twist"
    note: str = ""

    @property
    def rows(self) -> int:
        """Number of equality rows ``m``."""
        return int(self.jacobian.shape[0])


class Task(ABC):
    """A task: rows over the end-effector twist (or the joint velocities) with a target.

    Subclasses set ``name`` (a task's name in a stack), ``space`` and which rows their records
    carry (``has_equality_rows``, ``has_inequality_rows``: read when a stack is checked against
    a backend, before any step), and implement :meth:`evaluate`.
    """

    name: str = "task"
    space: ClassVar[Space] = "twist"
    has_equality_rows: ClassVar[bool] = True
    has_inequality_rows: ClassVar[bool] = False

    @abstractmethod
    def evaluate(self, k: Kinematics) -> TaskRecord:
        """The record a backend reads at the state ``k`` (its rows over ``space``)."""

    def equality_form(self) -> Task | None:
        """An inequality-only task's weighted equality form, which a backend that solves no inequality
        rows (``projection``) solves instead; None (the default): it has none, and such a backend refuses it."""
        return None


def orthonormal_complement(u: Array) -> Array:
    """A 3x2 matrix whose columns are an orthonormal basis of the plane normal to unit ``u``."""
    a = np.zeros(3)
    a[int(np.argmin(np.abs(u)))] = 1.0
    b1 = a - (a @ u) * u
    b1 /= np.linalg.norm(b1)
    return np.column_stack((b1, vec3.cross_array(u, b1)))
