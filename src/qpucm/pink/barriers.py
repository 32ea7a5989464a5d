"""The UCM wall as a Pink barrier: the tool stays inside the hole, ``||d_rcm|| <= d_cri``."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike
from pink import Configuration
from pink.barriers import Barrier

from .. import tasks as qt
from .._validate import non_negative, positive
from ..geometry.tool import Tool
from .tasks import FrameReader


class UCMWallBarrier(Barrier):
    """``h(q) = d_cri - margin - ||d_rcm(q)|| >= 0`` [m] (paper sec. 5.2), one row.

    ``dh/dq = -(n^T A) J_e`` (1 x nv) with ``n = d_rcm / ||d_rcm||`` and ``A = -(I, -[V_er]x)``:
    the row of qpucm's :class:`~qpucm.UCMWallTask` chained with the frame's LOCAL Jacobian (zero on
    the centre line, where the norm is not differentiable). Pink then asks
    ``dh/dq dq / dt >= -gain h``: with ``gain = 1 / dt`` the tool may reach the wall in one period,
    qpucm's ``ucm_wall`` uses ``0.5 / dt``.

    Args:
        frame: the name of the frame R_e of the Pink model that carries the tool.
        tool: the tool, in R_e.
        incision_point: the incision ``O_r`` in the world: a point (3,) [m] or a pose.
        d_cri: the hole's radius [m], > 0.
        margin: [m] kept from the wall for the second-order error of a step.
        gain: Pink's barrier gain [1/s], > 0.
        gain_function: Pink's class-kappa function of ``h`` (default: the identity).
        safe_displacement_gain: Pink's gain of the safe-displacement cost (default 0: none; the safe
            displacement is Pink's default, zero).
    """

    def __init__(
        self,
        frame: str,
        tool: Tool,
        incision_point: ArrayLike | pin.SE3,
        d_cri: float = 1.5e-3,
        margin: float = 1e-6,
        gain: float = 1.0,
        gain_function: Callable[[float], float] | None = None,
        safe_displacement_gain: float = 0.0,
    ) -> None:
        super().__init__(
            dim=1,
            gain=positive("gain", gain),
            gain_function=gain_function,
            safe_displacement_gain=non_negative("safe_displacement_gain", safe_displacement_gain),
        )
        self.read = FrameReader(frame)
        self.task = qt.UCMWallTask(tool, incision_point, d_cri, margin=margin)

    @property
    def frame(self) -> str:
        """The frame R_e that carries the tool."""
        return self.read.frame

    def distance(self, configuration: Configuration) -> float:
        """``||d_rcm||`` [m] at ``configuration``."""
        return float(self.task.evaluate(self.read(configuration)).error[0])

    def compute_barrier(self, configuration: Configuration) -> np.ndarray:
        """``h(q) = d_cri - margin - ||d_rcm||`` (1,) [m]."""
        return np.array([self.task.d_cri - self.task.margin - self.distance(configuration)])

    def compute_jacobian(self, configuration: Configuration) -> np.ndarray:
        """``dh/dq`` (1, nv) [m per unit of the tangent space]."""
        bounds = self.task.evaluate(self.read(configuration)).bounds
        assert bounds is not None
        return -bounds.G

    def compute_qp_objective(self, configuration: Configuration) -> tuple[np.ndarray, np.ndarray]:
        """Pink's safe-displacement cost; none where ``dh/dq`` is zero (on the centre line), where
        Pink's ``gain / ||dh/dq||^2`` is not defined."""
        nv = configuration.model.nv
        if self.safe_displacement_gain > 1e-6 and not np.any(self.compute_jacobian(configuration)):
            return np.zeros((nv, nv)), np.zeros(nv)
        return super().compute_qp_objective(configuration)

    def __repr__(self) -> str:
        return (
            f"UCMWallBarrier(frame={self.frame!r}, d_cri={self.task.d_cri}, margin={self.task.margin}, "
            f"gain={self.gain}, safe_displacement_gain={self.safe_displacement_gain})"
        )
