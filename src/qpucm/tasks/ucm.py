"""UCM level: the alignment weighted by a virtual spring (paper eqs 42-43)."""

from __future__ import annotations

import pinocchio as pin
from numpy.typing import ArrayLike

from .._validate import positive
from ..geometry.tool import Tool
from ..kinematics import Kinematics
from .rcm import RCMTask
from .task import Space, TaskRecord
from .ucm_weight import UCMWeight, WeightKind


class UCMTask(RCMTask):
    """The alignment rows of :class:`RCMTask` with their target ``-lam e_rcm``, weighted by
    ``alpha_obs(||d_rcm||)`` (eq 42: rows and target scaled together) and solved with a fixed
    ``damping``: the command is then continuous in ``alpha_obs`` and the level vanishes in the
    free region (docs/design.md, numerical pitfalls). The hole's wall ``||d_rcm|| <= d_cri`` is
    :class:`~qpucm.tasks.UCMWallTask`.

    Args:
        tool, incision_point, lam: as :class:`RCMTask`.
        d_min, d_max: free / safe radii [m], ``0 < d_min < d_max``.
        weight: "smooth" (default) or "paper" (eq 43 as printed); see :class:`UCMWeight`.
        damping: damping of the weighted alignment level (dimensionless, > 0).
        weight_parameters: the "paper" weight's ``sigma_*`` (see :class:`UCMWeight`).
    """

    name = "ucm"

    def __init__(
        self,
        tool: Tool,
        incision_point: ArrayLike | pin.SE3,
        lam: float = 1.0,
        d_min: float = 1e-3,
        d_max: float = 1.25e-3,
        weight: WeightKind = "smooth",
        damping: float = 1e-2,
        **weight_parameters: float,
    ) -> None:
        super().__init__(tool, incision_point, lam)
        self.weight = UCMWeight(d_min, d_max, weight, **weight_parameters)
        self.damping = positive("damping", damping)

    def evaluate(self, k: Kinematics) -> TaskRecord:
        J, e2, d_norm, status = self.state.alignment(k)
        space: Space = "twist" if k.J_e is None else "joint"
        weight = self.weight(d_norm)
        # every field in order, by tuple.__new__ (the named tuple's own __new__ is a Python call; docs/speed.md)
        return tuple.__new__(
            TaskRecord, (self.name, e2, J, -self.lam * e2, self.damping, weight, None, status, space, "")
        )
