"""A scenario: the tool, the incision, the path, the mode and every gain, in one dataclass."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from ._validate import choice, finite_float, negative, pose, positive
from .errors import InvalidArgumentError
from .geometry.tool import Tool
from .paths import Path
from .phases import Mode
from .stack import PAPER_STACK, Stack
from .tasks.ucm_weight import UCMWeight, WeightKind


@dataclass(frozen=True)
class PaperFigures:
    """The paper's reported numbers for a scenario, for side-by-side tables.

    ``values`` maps a metric key (as in ``Result.metrics``, e.g. ``"pf_mm.median"``)
    to the paper's number; ``source`` says where it is printed (e.g. "Table II").
    ``by_variant`` holds them per value of the swept parameter (e.g. lam).
    """

    source: str
    parameter: str = ""
    by_variant: dict[float, dict[str, float]] = field(default_factory=dict)
    values: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True, kw_only=True)
class Scenario:
    """Everything a run needs. SI units; poses are ``pinocchio.SE3`` in the world.

    Attributes:
        tool: the tool (in R_e).
        incision: the incision frame R_r in the world (``O_r`` is the incision point;
            the path is defined in R_r and ``r_y`` points into the body).
        path: the path of the tool tip, in R_r.
        mode: "rcm" (bilateral) or "ucm" (unilateral) constraint inside.
        start: initial end-effector pose ``oMe``.
        lam: alignment gain ``lambda`` [1/s] (eq 40).
        gamma: approach gain ``gamma`` [1/s] (eq 45).
        v_tis: tissue speed [m/s] (eq 3).
        beta: return gain [1/s], < 0 (eq 2).
        d_min, d_max, d_cri: UCM radii [m] (eq 43, section 5.2).
        ucm_weight: "smooth" or "paper" (eq 43 as printed).
        ucm_damping: damping of the UCM level (see :class:`~qpucm.tasks.UCMTask`).
        dt: control period [s].
        duration: time limit of a simulation [s].
        approach_tolerance: the inside phase starts when the tip is this close to O_r [m] ...
        angle_tolerance: ... and the RCM angle is below this [rad].
        max_linear_speed: bound on the commanded ``||v||`` [m/s].
        max_angular_speed: bound on the commanded ``||omega||`` [rad/s].
        path_window: how far ahead the path projection looks [m].
        lost_distance: inside, an ``||d_rcm||`` beyond this is a lost state (a pose jump, a camera
            glitch): the step is a "fault" with a zero command [m]; above ``d_cri`` in UCM mode.
        lost_angle: likewise for the RCM angle [rad].
        stall_time: a run whose tip neither comes closer to the incision nor moves on along the
            path for this long is "stalled" and stops [s] (see :mod:`qpucm.progress`).
        stack: which tasks are solved in which priority order, per phase key (default
            :data:`~qpucm.PAPER_STACK`, sec. 5.2).
        name, description: for listings.
        paper: the paper's figures for this scenario, if any.
        variants: the paper's sweep, e.g. ``{"lam": (0.1, 1.0, 10.0)}``.
    """

    tool: Tool
    incision: pin.SE3
    path: Path
    mode: Mode = "rcm"
    start: pin.SE3
    lam: float = 1.0
    gamma: float = 1.0
    v_tis: float = 2e-3
    beta: float = -3.0
    d_min: float = 1e-3
    d_max: float = 1.25e-3
    d_cri: float = 1.5e-3
    ucm_weight: WeightKind = "smooth"
    ucm_damping: float = 1e-2
    dt: float = 0.01
    duration: float = 120.0
    approach_tolerance: float = 1e-5
    angle_tolerance: float = 1e-3
    max_linear_speed: float = 0.05
    max_angular_speed: float = 1.0
    path_window: float = 2e-3
    lost_distance: float = 10e-3
    lost_angle: float = math.radians(45.0)
    stall_time: float = 5.0
    stack: Stack = PAPER_STACK
    name: str = "custom"
    description: str = ""
    paper: PaperFigures | None = None
    variants: dict[str, tuple[float, ...]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.tool, Tool):
            raise InvalidArgumentError("tool", "a qpucm Tool (StraightTool, CurvedTool, SplineTool)", self.tool)
        if not isinstance(self.path, Path):
            raise InvalidArgumentError("path", "a qpucm.paths.Path", self.path)
        object.__setattr__(self, "incision", pose("incision", self.incision))
        object.__setattr__(self, "start", pose("start", self.start))
        choice("mode", self.mode, ("rcm", "ucm"))
        if not isinstance(self.stack, Stack):
            raise InvalidArgumentError("stack", "a qpucm.Stack", self.stack)
        for name in ("lam", "gamma", "v_tis", "ucm_damping", "dt", "duration", "approach_tolerance"):
            object.__setattr__(self, name, positive(name, getattr(self, name)))
        for name in ("angle_tolerance", "max_linear_speed", "max_angular_speed", "path_window", "stall_time"):
            object.__setattr__(self, name, positive(name, getattr(self, name)))
        object.__setattr__(self, "beta", negative("beta", self.beta))
        UCMWeight(self.d_min, self.d_max, self.ucm_weight)  # validates d_min < d_max and the kind
        if positive("d_cri", self.d_cri) < self.d_max:
            raise InvalidArgumentError("d_cri", f"a distance >= d_max = {self.d_max}", self.d_cri)
        object.__setattr__(self, "lost_angle", positive("lost_angle", self.lost_angle))
        object.__setattr__(self, "lost_distance", positive("lost_distance", self.lost_distance))
        if self.lost_angle > math.pi:
            raise InvalidArgumentError("lost_angle", "an angle in (0, pi] [rad]", self.lost_angle)
        floor = "d_cri" if self.mode == "ucm" else "approach_tolerance"
        if self.lost_distance <= getattr(self, floor):
            expected = f"a distance [m] above {floor} = {getattr(self, floor)}"
            raise InvalidArgumentError("lost_distance", expected, self.lost_distance)

    def replace(self, **overrides: Any) -> Scenario:
        """A copy with some fields changed; an unknown field name is an error naming it."""
        names = {f.name for f in dataclasses.fields(self)}
        for key in overrides:
            if key not in names:
                raise InvalidArgumentError(key, "a Scenario field: " + ", ".join(sorted(names)), overrides[key])
        return dataclasses.replace(self, **overrides)


def aligned_start(tool: Tool, incision: pin.SE3, offset: float = 2e-3) -> pin.SE3:
    """An ``oMe`` with the tool aligned on the incision and its tip ``offset`` [m] before it.

    The tool's centre line (extended past the tip if ``offset > 0``) passes through
    ``O_r`` at arc length ``length + offset``, with its tangent there along ``r_y``;
    a negative ``offset`` puts the tip inside, ``-offset`` deep.
    """
    s = tool.length + finite_float("offset", offset)
    if s <= 0.0:
        raise InvalidArgumentError("offset", f"a distance > -tool.length = {-tool.length}", offset)
    p = tool.point(s)
    k = tool.project(p).tangent
    R = pin.Quaternion.FromTwoVectors(k, np.array([0.0, 1.0, 0.0])).matrix()
    rMe = pin.SE3(R, -R @ p)
    return incision * rMe
