"""The virtual-spring weight ``alpha_obs`` of the UCM task (paper eq 43)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from .._validate import choice, finite_float, positive
from ..errors import InvalidArgumentError

WeightKind = Literal["smooth", "paper"]


def smoothstep(x: float) -> float:
    """C-infinity sigmoid on [0, 1]: 0 at 0, 1 at 1, all derivatives 0 at both ends."""
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    a, b = math.exp(-1.0 / x), math.exp(-1.0 / (1.0 - x))
    return a / (a + b)


@dataclass(frozen=True)
class UCMWeight:
    """``alpha_obs(||d_rcm||)``: 0 in the free region, 1 from ``d_max`` on.

    ``kind="smooth"`` (default, docs/design.md erratum 6) rises as a C-infinity sigmoid
    from 0 at ``d_min`` to 1 at ``d_max``. ``kind="paper"`` is eq 43 as printed,
    ``sigma_max / (1 + exp(sigma_step (d - sigma_min)))`` between ``d_min`` and
    ``d_max``; it jumps at both ends for most parameters. Its defaults
    (``sigma_max = 1``, ``sigma_min`` the middle of the safe region,
    ``sigma_step = -10 / (d_max - d_min)``, negative so that the stiffness grows
    toward the wall) keep the jumps small.

    Distances in [m].
    """

    d_min: float
    d_max: float
    kind: WeightKind = "smooth"
    sigma_max: float = 1.0
    sigma_min: float | None = None
    sigma_step: float | None = None

    def __post_init__(self) -> None:
        positive("d_min", self.d_min)
        positive("d_max", self.d_max)
        if self.d_max <= self.d_min:
            raise InvalidArgumentError("d_max", f"a distance > d_min = {self.d_min}", self.d_max)
        choice("ucm_weight", self.kind, ("smooth", "paper"))
        finite_float("sigma_max", self.sigma_max)
        if self.sigma_min is not None:
            finite_float("sigma_min", self.sigma_min)
        if self.sigma_step is not None:
            finite_float("sigma_step", self.sigma_step)

    def __call__(self, d: float) -> float:
        """``alpha_obs`` for the lateral distance ``d = ||d_rcm||`` [m]."""
        if d <= self.d_min:
            return 0.0
        if d >= self.d_max:
            return 1.0
        if self.kind == "smooth":
            return smoothstep((d - self.d_min) / (self.d_max - self.d_min))
        centre = 0.5 * (self.d_min + self.d_max) if self.sigma_min is None else self.sigma_min
        step = -10.0 / (self.d_max - self.d_min) if self.sigma_step is None else self.sigma_step
        return self.sigma_max / (1.0 + math.exp(step * (d - centre)))
