"""One finite-difference registry for every task (docs/design.md: relative error <= 1e-5).

A case draws a random state and returns the rows a task's record exports and their finite
differences at that state. Every concrete :class:`qpucm.Task` subclass, the package's and any a
test defines, must register at least one case (``@fd_case(TaskClass)``), or
``tests/test_jacobians.py::test_every_task_has_a_finite_difference_case`` fails.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin

import qpucm

TOLERANCE = 1e-5
STATES = 40

#: rng -> (analytic rows, finite differences)
Case = Callable[[np.random.Generator], tuple[np.ndarray, np.ndarray]]
CASES: dict[type, list[tuple[str, Case]]] = {}


def fd_case(task_class: type, label: str = "") -> Callable[[Case], Case]:
    """Register ``case`` as a finite-difference check of ``task_class``."""

    def register(case: Case) -> Case:
        CASES.setdefault(task_class, []).append((label or case.__name__, case))
        return case

    return register


def twist_differences(f: Callable[[pin.SE3], np.ndarray], oMe: pin.SE3, h: float = 1e-6) -> np.ndarray:
    """Central differences of ``f`` over ``oMe * exp6(xi)`` (the twist in R_e): column i is d f / d xi_i."""
    cols = []
    for i in range(6):
        xi = np.zeros(6)
        xi[i] = h
        cols.append((np.atleast_1d(f(oMe * pin.exp6(xi))) - np.atleast_1d(f(oMe * pin.exp6(-xi)))) / (2 * h))
    return np.array(cols).T


def joint_differences(
    f: Callable[[np.ndarray], np.ndarray], model: pin.Model, q: np.ndarray, h: float = 1e-6
) -> np.ndarray:
    """Central differences of ``f`` over ``integrate(model, q, dq)``: column i is d f / d dq_i."""
    cols = []
    for i in range(model.nv):
        dq = np.zeros(model.nv)
        dq[i] = h
        plus, minus = pin.integrate(model, q, dq), pin.integrate(model, q, -dq)
        cols.append((np.atleast_1d(f(plus)) - np.atleast_1d(f(minus))) / (2 * h))
    return np.array(cols).T


def relative_error(J: np.ndarray, J_ref: np.ndarray) -> float:
    """Frobenius-norm relative error of ``J`` against ``J_ref``."""
    return float(np.linalg.norm(J - J_ref) / max(np.linalg.norm(J_ref), 1e-12))


def check(case: Case, states: int = STATES, seed: int = 7) -> float:
    """The worst relative error of ``case`` over ``states`` random states (asserts matching shapes)."""
    rng = np.random.default_rng(seed)
    worst = 0.0
    for _ in range(states):
        J, J_fd = case(rng)
        assert J.shape == J_fd.shape, (J.shape, J_fd.shape)
        worst = max(worst, relative_error(J, J_fd))
    return worst


def record(task: qpucm.Task, oMe: pin.SE3) -> qpucm.TaskRecord:
    """``task``'s record at the pose ``oMe`` (no robot)."""
    return task.evaluate(qpucm.Kinematics(oMe))
