"""No spin: zero angular velocity of R_e, the redundancy a robot leaves below the tasks."""

from __future__ import annotations

import numpy as np

from ..kinematics import Kinematics
from .task import Task, TaskRecord


class NoSpinTask(Task):
    """``omega = 0`` (3 rows over the twist, in R_e [rad/s]).

    Put last on a robot (:data:`qpucm.PAPER_STACK`'s ``on_robot`` level), it resolves the
    redundancy the tasks leave (for a straight tool, the spin about its own axis) without
    spinning the tool when a joint limit binds.
    """

    name = "no_spin"

    def __init__(self) -> None:
        self._record = TaskRecord(self.name, np.zeros(3), np.hstack((np.zeros((3, 3)), np.eye(3))), np.zeros(3))

    def evaluate(self, k: Kinematics) -> TaskRecord:
        if k.J_e is None:
            return self._record
        # the rows [0 I] chained with J_e are J_e's angular rows (a view: a step's J_e is its own array)
        return TaskRecord(self.name, self._record.error, k.J_e[3:6], self._record.target, 0.0, 1.0, None, "ok", "joint")
