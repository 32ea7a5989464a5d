"""Path-following task: the tool tip advances along the path at the tissue speed (eqs 1-5)."""

from __future__ import annotations

import copy
import math

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .._validate import negative, positive
from ..geometry import vec3
from ..geometry.tool import Tool
from ..paths import Path, PathPoint, PathTracker
from .incision_point import as_incision_frame
from .task import Array, Task, TaskRecord
from .tip import TipKinematics


def tip_velocity(d_pf: Array, k_p: Array, v_tis: float, beta: float) -> Array:
    """``v_t = alpha k_p + beta d_pf`` with ``||v_t|| = v_tis`` (eqs 2-4, erratum 3).

    ``alpha = sqrt(v_tis^2 - ||beta d_pf||^2)``; when the return velocity alone
    exceeds ``v_tis``, ``alpha = 0`` and the return velocity is scaled down to
    ``v_tis`` so that the tissue speed is never exceeded. Units: [m], [m/s].
    """
    v_ret = vec3.scaled(vec3.of(d_pf), beta)
    n2 = vec3.dot(v_ret, v_ret)
    if n2 < v_tis * v_tis:
        return np.array(vec3.axpy(math.sqrt(v_tis * v_tis - n2), vec3.of(k_p), v_ret))
    return np.array(vec3.scaled(v_ret, v_tis / math.sqrt(n2)))


class PathFollowingTask(Task):
    """Make the tool tip follow ``path`` (defined in R_r) at speed ``v_tis``.

    Error ``d_pf = O_t - p_p`` (eq 1, in R_r [m]); feature: the tip ``O_t`` in R_r,
    whose rate is ``rRe L_epf v_e`` with ``L_epf = (I, -[V_et]x)`` (eq 5); target:
    the tip velocity of eq 2. The task keeps the progress along the path: each
    :meth:`evaluate` advances it (:class:`~qpucm.paths.PathTracker`); :meth:`error`
    does not.

    Args:
        tool: the tool, in R_e.
        incision: the incision frame R_r in the world (or a point, R_r parallel to the world).
        path: the path, in R_r.
        v_tis: tissue speed [m/s], > 0.
        beta: return gain [1/s], < 0.
        window: how far ahead [m] the projection may look (see :class:`PathTracker`).
    """

    name = "path_following"

    def __init__(
        self,
        tool: Tool,
        incision: ArrayLike | pin.SE3,
        path: Path,
        v_tis: float = 2e-3,
        beta: float = -3.0,
        window: float = 2e-3,
    ) -> None:
        self.tool = tool
        self.incision = as_incision_frame("incision", incision)
        self.path = path
        self.v_tis = positive("v_tis", v_tis)
        self.beta = negative("beta", beta)
        self.tracker: PathTracker = path.tracker(positive("window", window))
        self._tip = TipKinematics(tool, self.incision)
        self.last: PathPoint | None = None

    def reset(self) -> None:
        """Put the progress back to the start of the path."""
        self.tracker.reset()
        self.last = None

    def _project(self, oMe: pin.SE3, tracker: PathTracker) -> tuple[Array, PathPoint]:
        tip = self._tip.position(oMe)
        return tip, tracker._project(tip)

    def feature(self, oMe: pin.SE3) -> Array:
        """The tool tip ``O_t`` in R_r [m]."""
        return self._tip.position(oMe)

    def error(self, oMe: pin.SE3) -> Array:
        """``d_pf`` in R_r [m], without advancing the progress."""
        tip, pp = self._project(oMe, copy.copy(self.tracker))
        return tip - pp.point

    def jacobian(self, oMe: pin.SE3) -> Array:
        return self._tip.jacobian(oMe)

    def evaluate(self, oMe: pin.SE3) -> TaskRecord:
        tip, pp = self._project(oMe, self.tracker)
        self.last = pp
        d_pf = tip - pp.point
        v_t = np.zeros(3) if pp.at_end else tip_velocity(d_pf, pp.tangent, self.v_tis, self.beta)
        status = "end of path" if pp.at_end else "ok"
        return TaskRecord(self.name, d_pf, self._tip.jacobian(oMe), v_t, status=status)
