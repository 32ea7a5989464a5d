"""Clearance for the projection backend: a sigmoid-weighted repulsion level, like the UCM level."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .._validate import positive
from ..kinematics import Kinematics
from .task import Space, Task, TaskRecord
from .ucm_weight import smoothstep

if TYPE_CHECKING:
    from .clearance import ClearanceTask


class ClearanceRepulsionTask(Task):
    """One equality row, the closest pair's: ``d_dot = push max(0, d_safety - d) / (d_influence - d_safety)``
    (hold the distance; push out from within ``d_safety``), weighted by
    ``w = smoothstep((d_influence - d) / (d_influence - d_safety))`` (0 at ``d_influence``, 1 at ``d_safety``
    and closer) and solved with a fixed ``damping``, as the UCM level (eq 42) is.

    The paper's device (a virtual spring whose stiffness grows toward the boundary), generalised to
    obstacles: as the weight grows the level takes over the motion along the pair's normal from the
    levels below (the path), so the tool's approach slows and stops. It is a *soft* task and gives no
    hard guarantee: a level above it (the RCM alignment) or a fast approach can still bring the tool
    within ``d_safety`` or into contact; the ``hqp`` backend's damper is the guarantee. Holding the
    distance also holds a tool moving away, until the weight has fallen (sec. "Clearance" of
    docs/design.md).

    Args:
        clearance: the damper whose pairs, distances and parameters it uses.
        damping: the level's fixed damping (dimensionless, > 0).
        push: [m/s] the push's speed scale (its own: the damper's ``speed`` bounds an approach, this one
            drives a level, and a stronger push makes the levels below it oscillate).
    """

    name = "clearance"

    def __init__(self, clearance: ClearanceTask, damping: float = 0.1, push: float = 10e-3) -> None:
        self.clearance = clearance
        self.damping = positive("damping", damping)
        self.push = positive("push", push)

    def weight(self, d: float) -> float:
        """The repulsion's weight at the distance ``d`` [m]."""
        c = self.clearance
        return smoothstep((c.d_influence - d) / (c.d_influence - c.d_safety))

    def evaluate(self, k: Kinematics) -> TaskRecord:
        c = self.clearance
        d, G, describe = c.distances(k)
        space: Space = "twist" if k.J_e is None else "joint"
        if not len(d):
            return TaskRecord(self.name, np.zeros(0), G, np.zeros(0), self.damping, 0.0, space=space)
        i = int(np.argmin(d))
        target = self.push * max(0.0, c.d_safety - d[i]) / (c.d_influence - c.d_safety)
        note = f"within the safety distance ({1e3 * d[i]:.3f} mm, {describe(i)})" if d[i] < c.d_safety else ""
        return TaskRecord(
            self.name,
            d[i : i + 1],
            G[i : i + 1],
            np.array([target]),
            self.damping,
            self.weight(d[i]),
            space=space,
            note=note,
        )
