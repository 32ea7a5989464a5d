"""The tool's tilt at the incision: its axis there stays within a cone about ``r_y``."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .._array import Array
from ..geometry import vec3
from ..geometry.incision import IncisionGeometry, incision_geometry
from ..geometry.tool import Tool
from ..kinematics import Kinematics
from .depth_limit import checked_gain, checked_margin, checked_range, projection_rate
from .incision_point import as_incision_frame
from .task import Bounds, Task, TaskRecord

#: Within this angle [rad] of the limit the record's note says the tilt limit is close to binding.
NEAR_TILT = math.radians(0.5)
#: The least margin [rad] the bound keeps from ``max_tilt`` (the default).
MARGIN = 1e-5


def tilt_margin(max_tilt: float, turn: float, fraction: float) -> float:
    """The margin [rad] that keeps a tool sliding along the cone within ``max_tilt`` [rad], when its axis
    turns by at most ``turn`` [rad] per control period and the bound lets it cover ``fraction`` (``gain *
    dt``, in (0, 1]) of the distance to the limit in one: at least :data:`MARGIN`, at most ``max_tilt / 2``.

    The bound is first order: a turn by ``phi`` about a unit axis ``a`` changes ``c`` by
    ``phi (a x k_t) . r_y + phi^2 / 2 ((a . k_t)(a . r_y) - c)``, whose second term is at least
    ``-phi^2 (1 + c) / 4``. Step after step along the cone ``c`` then settles that much below the bound's
    ``cos(max_tilt - margin)`` divided by ``fraction``: in angle, ``phi^2 / (4 tan(max_tilt / 2) fraction)``.
    """
    second_order = turn**2 / (4.0 * math.tan(0.5 * max_tilt) * fraction)
    return min(max(MARGIN, second_order), 0.5 * max_tilt)


class TiltLimitTask(Task):
    """One inequality row: ``d/dt c >= -gain (c - cos(max_tilt - margin))``, ``c = k_t . r_y``.

    ``k_t`` is the unit tangent of the tool's centre line at the projection of ``O_r`` (the tool's axis
    where it crosses the incision), in the world; ``r_y`` the incision frame's axis into the body; the
    tilt is ``acos(c)`` [rad]. ``k_t`` turns with R_e and, on a curved tool, as the projection slides
    along the tool: ``d (R k_t)/dt = R (w x k_t + kappa ds/dt)`` (``ds/dt``:
    :func:`~qpucm.tasks.depth_limit.projection_rate`; ``kappa = 0`` on a straight tool). With
    ``r = R^T r_y`` (``r_y`` in R_e) the row over the twist ``v_e = [v, w]`` (R_e) is::

        d c/dt = (kappa . r) ds/dt + (k_t x r) . w

    The bound is a velocity damper: ``c`` may fall toward ``cos(max_tilt - margin)`` at most
    exponentially, at the rate ``gain``; past it the tool is turned back. The record has no equality
    rows; its ``error`` is ``[c]`` (dimensionless); its status is the incision geometry's (the incision
    on the axis of curvature of a curved tool, where the projection is not differentiable, ...).

    Args:
        tool: the tool, in R_e.
        incision: the incision frame R_r in the world (a pose; a point (3,) [m] takes R_r parallel to
            the world, ``r_y`` the world's ``y``).
        max_tilt: the cone's half-angle [rad], in ``(0, pi]``.
        gain: [1/s], >= 0, the damper's rate; ``gain * dt`` is the fraction of the distance to the
            limit one control period may cover (the registry uses ``0.5 / dt``).
        margin: [rad] kept from ``max_tilt``, in ``[0, max_tilt)``, for a step's second-order error
            (the bound is first order: see :func:`tilt_margin`, which the registry uses with the
            scenario's ``max_angular_speed * dt``; a curved tool's axis also turns as the projection
            slides along it).
    """

    name = "tilt"
    has_equality_rows = False
    has_inequality_rows = True

    def __init__(
        self,
        tool: Tool,
        incision: ArrayLike | pin.SE3,
        max_tilt: float,
        gain: float = 50.0,
        margin: float = MARGIN,
    ) -> None:
        self.tool = tool
        self.incision = as_incision_frame("incision", incision)
        self.max_tilt = checked_range("max_tilt", max_tilt, math.pi, "rad", "a tilt angle")
        self.gain = checked_gain("gain", gain)
        self.margin = checked_margin("margin", margin, self.max_tilt, "rad")
        self._r_y = self.incision.rotation[:, 1].copy()
        #: ``cos(max_tilt - margin)``: the least ``c`` the bound keeps
        self.least_cosine = math.cos(self.max_tilt - self.margin)
        self._upper = np.array([np.inf])
        self._no_rows = np.zeros((0, 6))
        self._nothing = np.zeros(0)

    def geometry(self, oMe: pin.SE3) -> IncisionGeometry:
        """The incision geometry at ``oMe`` (:func:`~qpucm.geometry.incision.incision_geometry`)."""
        return incision_geometry(self.tool, oMe, self.incision.translation)

    def cosine(self, oMe: pin.SE3) -> float:
        """``c = k_t . r_y`` at ``oMe``."""
        return self.row(self.geometry(oMe), oMe)[0]

    def tilt(self, oMe: pin.SE3) -> float:
        """The angle [rad] between the tool's axis at the incision and ``r_y``, at ``oMe``."""
        return self.row(self.geometry(oMe), oMe)[1]

    def row(self, g: IncisionGeometry, oMe: pin.SE3) -> tuple[float, float, Array]:
        """``(c, the tilt [rad], d c/dt per unit twist (6,))`` for the geometry ``g`` at ``oMe``."""
        r = vec3.of(self._r_y @ oMe.rotation)  # r_y in R_e
        k = vec3.of(g.proj.tangent)
        kappa = vec3.of(g.proj.curvature)
        c = k[0] * r[0] + k[1] * r[1] + k[2] * r[2]
        bend = kappa[0] * r[0] + kappa[1] * r[1] + kappa[2] * r[2]
        row = bend * projection_rate(g) if bend != 0.0 else np.zeros(6)
        turn = vec3.cross(k, r)  # its norm is the tilt's sine
        row[3] += turn[0]
        row[4] += turn[1]
        row[5] += turn[2]
        return c, math.atan2(math.sqrt(turn[0] ** 2 + turn[1] ** 2 + turn[2] ** 2), c), row

    def evaluate(self, k: Kinematics) -> TaskRecord:
        g = self.geometry(k.oMe)
        c, tilt, row = self.row(g, k.oMe)
        lower = np.array([-self.gain * (c - self.least_cosine)])
        note = ""
        if tilt > self.max_tilt - NEAR_TILT:
            limit = math.degrees(self.max_tilt)
            note = f"close to the tilt limit ({math.degrees(tilt):.3f} deg; limit {limit:g} deg)"
        bounds = Bounds(row[None, :], lower, self._upper)
        return TaskRecord(
            self.name, np.array([c]), self._no_rows, self._nothing, bounds=bounds, status=g.status, note=note
        )
