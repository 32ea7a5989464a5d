"""Finite-difference cases of the clearance rows (imported by ``test_jacobians.py``, which runs them).

Each case puts one obstacle at a chosen distance from a random tool pose: the obstacle is drawn at
random about the tool's body, then moved along the closest pair's normal so that the distance is
``gap`` (from 5 um, near contact, to 3 mm). Every pair (each tool capsule against the obstacle) is
a row; the finite differences are those of coal's distances of the same pairs.

Near an edge or a corner the distance curves on the scale of the gap itself (``sqrt(x^2 + d^2)``), so
the finite-difference step is a thousandth of the smallest distance (at most 1e-6): a fixed 1e-6 step
errs by ``(h / d)^2``, 2.5e-3 at a 20 um gap, while the rows are exact.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from conftest import INCISION, TOOLS, pose_near_incision
from fd_registry import fd_case, record, twist_differences

import qpucm
from qpucm.obstacles import Box, Capsule, Mesh, Obstacle, Sphere

#: Large enough that no pair enters or leaves the influence zone under a finite-difference step.
REACH = 0.5


def random_obstacle(kind: str, rng: np.random.Generator, at: np.ndarray) -> Obstacle:
    """An obstacle of ``kind`` of a few mm about the point ``at`` of R_r [m]."""
    if kind == "sphere":
        return Sphere(rng.uniform(1e-3, 4e-3), at)
    if kind == "capsule":
        u = rng.normal(size=3)
        u *= rng.uniform(2e-3, 8e-3) / np.linalg.norm(u)
        return Capsule(rng.uniform(0.5e-3, 2e-3), at - u, at + u)
    if kind == "box":
        return Box(rng.uniform(1e-3, 6e-3, size=3), at, rng.uniform(-np.pi, np.pi, size=3))
    return Mesh(rng.normal(size=(12, 3)) * 2e-3, at, rng.uniform(-np.pi, np.pi, size=3))


def placed(tool: qpucm.Tool, kind: str, rng: np.random.Generator) -> tuple[qpucm.ClearanceTask, pin.SE3]:
    """A clearance task with one obstacle at a random distance from the tool at a random pose."""
    oMe = pose_near_incision(tool, rng)
    body = qpucm.ToolBody(tool)
    s = rng.uniform(0.2, 1.0) * tool.length
    near = INCISION.actInv(oMe.act(tool.point(s))) + rng.normal(size=3) * 4e-3
    ob = random_obstacle(kind, rng, near)
    closest = qpucm.obstacles.ToolClearance(body, [ob], INCISION).closest(oMe)
    assert closest is not None
    gap = float(np.exp(rng.uniform(np.log(5e-6), np.log(3e-3))))
    n_r = INCISION.rotation.T @ oMe.rotation @ closest.normal  # in R_r
    moved = type(ob).__new__(type(ob))
    moved.__dict__.update(ob.__dict__)
    shift = pin.SE3(np.eye(3), -(gap - closest.distance) * n_r)
    qpucm.obstacles.Obstacle.__init__(moved, ob.name, ob.geometry, shift * ob.placement)
    task = qpucm.ClearanceTask(body, [moved], INCISION, d_influence=REACH)
    return task, oMe


def _distances(task: qpucm.ClearanceTask, oMe: pin.SE3) -> np.ndarray:
    return task.distances(qpucm.Kinematics(oMe))[0]


def _step(task: qpucm.ClearanceTask, oMe: pin.SE3) -> float:
    return min(1e-6, 1e-3 * float(np.min(np.abs(_distances(task, oMe)))))


for _tool_name in ("straight", "curved-16mm", "spline"):
    for _kind in ("sphere", "capsule", "box", "mesh"):

        def _case(rng: np.random.Generator, tool: qpucm.Tool = TOOLS[_tool_name], kind: str = _kind):  # type: ignore[no-untyped-def]
            task, oMe = placed(tool, kind, rng)
            bounds = record(task, oMe).bounds
            assert bounds is not None
            return bounds.G, twist_differences(lambda M: _distances(task, M), oMe, h=_step(task, oMe))

        def _repulsion(rng: np.random.Generator, tool: qpucm.Tool = TOOLS[_tool_name], kind: str = _kind):  # type: ignore[no-untyped-def]
            task, oMe = placed(tool, kind, rng)
            form = task.equality_form()
            rec = record(form, oMe)
            i = int(np.argmin(_distances(task, oMe)))
            h = _step(task, oMe)
            return rec.jacobian, twist_differences(lambda M: _distances(task, M)[i : i + 1], oMe, h=h)

        fd_case(qpucm.ClearanceTask, f"damper rows, {_tool_name} tool vs {_kind}")(_case)
        fd_case(qpucm.tasks.ClearanceRepulsionTask, f"repulsion row, {_tool_name} tool vs {_kind}")(_repulsion)
