"""UCM task: the tool moves freely inside a hole wider than itself (paper eqs 42-44)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .._validate import non_negative, positive
from ..errors import InvalidArgumentError
from ..geometry import vec3
from ..geometry.incision import COINCIDENT, IncisionGeometry
from ..geometry.tool import Tool
from .rcm import RCMTask, reduced_alignment_record
from .task import Array, Bounds, TaskRecord
from .ucm_weight import UCMWeight, WeightKind


class UCMTask(RCMTask):
    """Alignment weighted by a virtual spring, plus a hard wall ``||d_rcm|| <= d_cri``.

    Equality rows: the alignment rows of :class:`RCMTask` with their target
    ``-lam e_rcm``, weighted by ``alpha_obs(||d_rcm||)`` (eq 42: rows and target
    scaled together) and solved with a fixed ``damping``: the command is then
    continuous in ``alpha_obs`` and the task vanishes in the free region
    (docs/design.md pitfalls).

    Bound row (for the QP backend): ``d/dt ||d_rcm|| <= bound_gain (d_cri - margin - ||d_rcm||)``
    with ``d/dt ||d_rcm|| = n^T A v_e`` (``n = d_rcm / ||d_rcm||``; the tangential part
    of the projected point's motion is normal to ``n``).

    Args:
        tool, incision_point, lam: as :class:`RCMTask`.
        d_min, d_max, d_cri: free / safe / critical radii [m], ``0 < d_min < d_max <= d_cri``.
        weight: "smooth" (default) or "paper" (eq 43 as printed); see :class:`UCMWeight`.
        damping: damping of the weighted alignment level (dimensionless, > 0).
        bound_gain: rate [1/s] at which the wall bound lets ``||d_rcm||`` approach ``d_cri``;
            ``1/dt`` allows reaching the wall in one control period.
        margin: [m] kept from the wall by the bound, for the second-order error of a step
            (the bound is first order): a tool sliding along the wall stays within ``d_cri``.
    """

    name = "ucm"

    def __init__(
        self,
        tool: Tool,
        incision_point: ArrayLike | pin.SE3,
        lam: float = 1.0,
        d_min: float = 1e-3,
        d_max: float = 1.25e-3,
        d_cri: float = 1.5e-3,
        weight: WeightKind = "smooth",
        damping: float = 1e-2,
        bound_gain: float = 100.0,
        margin: float = 1e-6,
        **weight_parameters: float,
    ) -> None:
        super().__init__(tool, incision_point, lam)
        self.weight = UCMWeight(d_min, d_max, weight, **weight_parameters)
        self.d_cri = positive("d_cri", d_cri)
        if self.d_cri < self.weight.d_max:
            raise InvalidArgumentError("d_cri", f"a distance >= d_max = {d_max}", d_cri)
        self.damping = positive("damping", damping)
        self.bound_gain = non_negative("bound_gain", bound_gain)
        self.margin = non_negative("margin", margin)

    def distance(self, oMe: pin.SE3) -> float:
        """``||d_rcm||`` [m] at ``oMe``."""
        return self.geometry(oMe).d_norm

    def distance_jacobian(self, oMe: pin.SE3) -> Array:
        """``d ||d_rcm|| / dt = distance_jacobian @ v_e`` (6,)."""
        return self._distance_row(self.geometry(oMe))

    @staticmethod
    def _distance_row(g: IncisionGeometry) -> Array:
        if g.d_norm < COINCIDENT:
            return np.zeros(6)  # the norm is not differentiable on the centre line
        n = vec3.scaled(vec3.of(g.d), 1.0 / g.d_norm)
        return np.array((-n[0], -n[1], -n[2], *vec3.cross(n, vec3.of(g.r))))  # n^T A, A = (-I, [V_er]x)

    def evaluate(self, oMe: pin.SE3, geometry: IncisionGeometry | None = None) -> TaskRecord:
        g = self.geometry(oMe) if geometry is None else geometry
        alpha = self.weight(g.d_norm)
        J, e2 = reduced_alignment_record(g)
        bounds = Bounds(
            self._distance_row(g)[None, :],
            np.array([-np.inf]),
            np.array([self.bound_gain * (self.d_cri - self.margin - g.d_norm)]),
        )
        return TaskRecord(self.name, e2, J, -self.lam * e2, self.damping, alpha, bounds, g.status)
