"""The insertion depth: the length of tool beyond the incision stays at most ``max_depth``."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .._array import Array
from .._validate import finite_float, non_negative
from ..errors import InvalidArgumentError
from ..geometry import vec3
from ..geometry.incision import IncisionGeometry, incision_geometry
from ..geometry.tool import Tool
from ..kinematics import Kinematics
from .incision_point import as_incision_frame
from .task import Bounds, Task, TaskRecord

#: Within this much [m] of the limit the record's note says the depth limit is close to binding.
NEAR_DEPTH = 0.5e-3


def projection_rate(g: IncisionGeometry) -> Array:
    """``ds/dt`` per unit twist in R_e (6,): the rate of the arc length ``s`` of the incision's projection
    on the tool's (extended) centre line.

    The projection ``p(s)`` keeps ``(V_er - p(s)) . k_t(s) = 0``; its time derivative, with
    ``d V_er/dt = A v_e`` (``A = -(I, -[V_er]x)``, erratum 1) and ``dk_t/ds = kappa``, gives
    ``s_dot = k_t^T A v_e / (1 - d_rcm . kappa)`` (eqs 17/39 with errata 1 and 2; the denominator is
    :attr:`IncisionGeometry.denominator`, clamped near the curvature singularity, erratum 7)::

        ds/dt = (-k_t, k_t x V_er) . v_e / (1 - d_rcm . kappa)
    """
    k = vec3.of(g.proj.tangent)
    kr = vec3.cross(k, vec3.of(g.r))
    inv = 1.0 / g.denominator
    return np.array((-k[0] * inv, -k[1] * inv, -k[2] * inv, kr[0] * inv, kr[1] * inv, kr[2] * inv))


def checked_range(name: str, value: object, high: float | None, unit: str, what: str) -> float:
    """``value`` as a float in ``(0, high]`` (``high`` None: ``> 0``), else an error naming ``name``,
    the range and its ``unit`` (``what``: "a depth", "a tilt angle")."""
    x = finite_float(name, value)
    if x <= 0.0 or (high is not None and x > high):
        hint = ""
        if unit == "rad" and high is not None and 0.0 < math.radians(x) <= high:
            hint = f" (is {x:g} in deg? that is {math.radians(x):.4g} rad)"
        bounds = "> 0" if high is None else f"in (0, {high:.6g}]"
        raise InvalidArgumentError(name, f"{what} {bounds} {unit}{hint}", value)
    return x


def checked_margin(name: str, value: object, limit: float, unit: str) -> float:
    """``value`` as a float in ``[0, limit)`` [``unit``], else an error naming ``name`` and the range."""
    x = finite_float(name, value)
    if not 0.0 <= x < limit:
        raise InvalidArgumentError(name, f"a margin in [0, {limit:.6g}) {unit}", value)
    return x


def checked_gain(name: str, value: object) -> float:
    """``value`` as a float >= 0 [1/s], else an error naming ``name``, the range and the unit."""
    try:
        return non_negative(name, value)
    except InvalidArgumentError:
        raise InvalidArgumentError(name, "a gain >= 0 1/s", value) from None


class DepthLimitTask(Task):
    """One inequality row: ``d/dt depth <= gain (max_depth - margin - depth)``.

    ``depth = L - s`` [m] is the arc length of tool beyond the incision: ``L`` the tool's length, ``s``
    the arc length of ``O_r``'s projection on the tool's (extended) centre line (negative while the
    tip is outside). Its rate is ``-ds/dt`` (:func:`projection_rate`). The bound is a velocity damper:
    the depth may grow toward ``max_depth - margin`` at most exponentially, at the rate ``gain``; past
    it the tool is pulled back out. The record has no equality rows; its ``error`` is ``[depth]`` [m];
    its status is the incision geometry's (the incision on the axis of curvature of a curved tool,
    where ``s`` is not differentiable, at ``O_e``, or behind it).

    Args:
        tool: the tool, in R_e.
        incision_point: the incision ``O_r`` in the world: a point (3,) [m] or a pose.
        max_depth: the deepest insertion allowed [m], > 0.
        gain: [1/s], >= 0, the damper's rate; ``gain * dt`` is the fraction of the distance to the
            limit one control period may cover (the registry uses ``0.5 / dt``).
        margin: [m] kept from ``max_depth``, in ``[0, max_depth)``, for a step's second-order error
            (the bound is first order).
    """

    name = "depth"
    has_equality_rows = False
    has_inequality_rows = True

    def __init__(
        self,
        tool: Tool,
        incision_point: ArrayLike | pin.SE3,
        max_depth: float,
        gain: float = 50.0,
        margin: float = 1e-6,
    ) -> None:
        self.tool = tool
        self.incision = as_incision_frame("incision_point", incision_point)
        self.max_depth = checked_range("max_depth", max_depth, None, "m", "a depth")
        self.gain = checked_gain("gain", gain)
        self.margin = checked_margin("margin", margin, self.max_depth, "m")
        self._lower = np.array([-np.inf])
        self._no_rows = np.zeros((0, 6))
        self._nothing = np.zeros(0)

    def geometry(self, oMe: pin.SE3) -> IncisionGeometry:
        """The incision geometry at ``oMe`` (:func:`~qpucm.geometry.incision.incision_geometry`)."""
        return incision_geometry(self.tool, oMe, self.incision.translation)

    def depth(self, oMe: pin.SE3) -> float:
        """``L - s`` [m] at ``oMe``."""
        return self.tool.length - self.geometry(oMe).proj.s

    def evaluate(self, k: Kinematics) -> TaskRecord:
        g = self.geometry(k.oMe)
        depth = self.tool.length - g.proj.s
        row = -projection_rate(g)
        upper = np.array([self.gain * (self.max_depth - self.margin - depth)])
        note = ""
        if depth > self.max_depth - NEAR_DEPTH:
            note = f"close to the depth limit ({1e3 * depth:.3f} mm; limit {1e3 * self.max_depth:g} mm)"
        bounds = Bounds(row[None, :], self._lower, upper)
        return TaskRecord(
            self.name, np.array([depth]), self._no_rows, self._nothing, bounds=bounds, status=g.status, note=note
        )
