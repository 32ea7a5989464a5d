"""A scenario: the tool, the incision, the path, the mode and every gain, in one dataclass."""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Collection, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from ._validate import choice, finite_float, negative, pose, positive, power_text, within
from .errors import InvalidArgumentError
from .geometry.tool import Tool
from .geometry.tool_body import ToolBody
from .obstacles import Obstacle, ToolClearance
from .paths import Path
from .phases import Mode
from .stack import CLEARANCE_STACK, PAPER_STACK, Stack
from .tasks.ucm_weight import UCMWeight, WeightKind

#: Most control steps (``duration / dt``) a run may take.
MAX_STEPS = 10**7
#: Most obstacles a scenario may hold (each is checked against each tool capsule every step).
MAX_OBSTACLES = 256

#: Plausible ranges of the numeric Scenario fields, SI: ``field -> (low, high, unit, what)``
#: (None: no bound beyond the sign). They are finite ceilings well above what a surgical tool
#: does, so that a value in the wrong unit (``v_tis = 1.5`` meant as mm/s) or a runaway number
#: (1e308) is refused before any work. ``duration`` is bounded by :data:`MAX_STEPS` periods.
LIMITS: dict[str, tuple[float | None, float | None, str, str]] = {
    "lam": (None, 1e3, "1/s", "an alignment gain"),
    "gamma": (None, 1e3, "1/s", "an approach gain"),
    "beta": (-1e3, None, "1/s", "a return gain"),
    "v_tis": (None, 0.1, "m/s", "a tissue speed"),
    "d_min": (None, 0.05, "m", "a UCM radius"),
    "d_max": (None, 0.05, "m", "a UCM radius"),
    "d_cri": (None, 0.05, "m", "a UCM radius"),
    "ucm_damping": (None, 1e3, "(dimensionless)", "a damping"),
    "dt": (1e-5, 1.0, "s", "a control period"),
    "duration": (None, None, "s", "a time limit"),
    "approach_tolerance": (None, 0.01, "m", "a distance"),
    "angle_tolerance": (None, math.pi, "rad", "an angle"),
    "max_linear_speed": (None, 1.0, "m/s", "a speed bound"),
    "max_angular_speed": (None, 10.0, "rad/s", "an angular speed bound"),
    "path_window": (None, 0.1, "m", "a distance"),
    "lost_distance": (None, 1.0, "m", "a lost-state distance"),
    "lost_angle": (None, math.pi, "rad", "a lost-state angle"),
    "stall_time": (None, 3600.0, "s", "a stall time"),
    "d_influence": (None, 0.1, "m", "an influence distance"),
    "d_safety": (None, 0.05, "m", "a safety distance"),
    "clearance_speed": (None, 1.0, "m/s", "an approach speed"),
    "max_tilt": (None, math.pi, "rad", "a tilt angle"),
    "max_depth": (None, 1.0, "m", "an insertion depth"),
}


def check_field(name: str, value: object) -> float:
    """``value`` as a float in the range of the numeric Scenario field ``name`` (sign, then :data:`LIMITS`)."""
    x = negative(name, value) if name == "beta" else positive(name, value)
    low, high, unit, what = LIMITS[name]
    return within(name, x, low, high, unit, what)


def check_relations(values: Mapping[str, float], changed: Collection[str] = ()) -> None:
    """``d_min < d_max <= d_cri``, ``d_safety < d_influence``, ``clearance_speed * dt < d_influence -
    d_safety`` and ``duration / dt <= MAX_STEPS`` (SI values by field).

    Of a pair that fails, the error names the field in ``changed`` if only one of them is (the
    value just set, not the one kept), else the second of the pair.
    """
    for lo, hi, strict in (("d_min", "d_max", True), ("d_max", "d_cri", False), ("d_safety", "d_influence", True)):
        if values[hi] > values[lo] or (not strict and values[hi] == values[lo]):
            continue
        if lo in changed and hi not in changed:
            op = "<" if strict else "<="
            raise InvalidArgumentError(lo, f"a distance {op} {hi} = {values[hi]:g} m", values[lo])
        op = ">" if strict else ">="
        raise InvalidArgumentError(hi, f"a distance {op} {lo} = {values[lo]:g} m", values[hi])
    dt, duration = values["dt"], values["duration"]
    band = values["d_influence"] - values["d_safety"]
    if values["clearance_speed"] * dt >= band:  # the damper could cross d_safety within one period
        if "dt" in changed and "clearance_speed" not in changed:
            limit = band / values["clearance_speed"]
            raise InvalidArgumentError("dt", f"a period < (d_influence - d_safety) / clearance_speed = {limit:g} s", dt)
        expected = f"a speed < (d_influence - d_safety) / dt = {band / dt:g} m/s"
        raise InvalidArgumentError("clearance_speed", expected, values["clearance_speed"])
    if duration / dt > MAX_STEPS:
        steps = power_text(MAX_STEPS)
        if "dt" in changed and "duration" not in changed:
            expected = f"a control period >= duration / {steps} = {duration / MAX_STEPS:g} s ({steps} steps at most)"
            raise InvalidArgumentError("dt", expected, dt)
        expected = f"a time limit <= {steps} * dt = {MAX_STEPS * dt:g} s ({steps} steps at most)"
        raise InvalidArgumentError("duration", expected, duration)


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

    Numbers are checked against their sign and :data:`LIMITS` (e.g. ``dt`` in [1e-5, 1] s,
    ``v_tis <= 0.1`` m/s), then ``d_min < d_max <= d_cri`` and at most :data:`MAX_STEPS` steps.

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
            :data:`~qpucm.PAPER_STACK`, sec. 5.2; with obstacles :data:`~qpucm.CLEARANCE_STACK`).
        obstacles: the anatomy, placed in R_r (:mod:`qpucm.obstacles`); the stack must name the
            ``clearance`` task when there are any.
        tool_diameter: ``(base, tip)`` [m] of the tool's body (linear in between); None: the paper's,
            2.4 -> 0.5 mm for a straight tool, 1 mm otherwise (:class:`~qpucm.geometry.ToolBody`).
        d_influence: obstacles farther than this from the body are not constrained [m].
        d_safety: the clearance the ``clearance`` task keeps [m].
        clearance_speed: the fastest approach to an obstacle the damper allows (at ``d_influence``) [m/s].
        max_tilt: the ``tilt`` task's limit [rad], in (0, pi]: the tool's axis where it crosses the
            incision stays within this angle of ``r_y`` (:class:`~qpucm.TiltLimitTask`). The default,
            pi/2, is no limit in practice: a tool crossing the incision into the body is within it.
        max_depth: the ``depth`` task's limit [m], in (0, 1]: the arc length of tool beyond the
            incision (:class:`~qpucm.DepthLimitTask`). The default, 1 m, is longer than any tool: no limit.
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
    obstacles: tuple[Obstacle, ...] = ()
    tool_diameter: tuple[float, float] | None = None
    d_influence: float = 5e-3
    d_safety: float = 0.5e-3
    clearance_speed: float = 50e-3
    max_tilt: float = math.pi / 2
    max_depth: float = 1.0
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
        obstacles = self.obstacles
        if not isinstance(obstacles, (tuple, list)) or not all(isinstance(o, Obstacle) for o in obstacles):
            raise InvalidArgumentError("obstacles", "a tuple of qpucm.obstacles shapes", obstacles)
        object.__setattr__(self, "obstacles", tuple(obstacles))
        if self.obstacles and self.stack is PAPER_STACK:
            object.__setattr__(self, "stack", CLEARANCE_STACK)
        if self.obstacles and "clearance" not in self.stack.names():
            raise InvalidArgumentError("stack", "a stack naming 'clearance' (the scenario has obstacles)", self.stack)
        if self.tool_diameter is not None:
            d = self.tool_diameter
            if not isinstance(d, (tuple, list)) or len(d) != 2:
                raise InvalidArgumentError("tool_diameter", "None or (base, tip) diameters [m]", d)
            object.__setattr__(self, "tool_diameter", (float(d[0]), float(d[1])))
        for name in LIMITS:
            object.__setattr__(self, name, check_field(name, getattr(self, name)))
        check_relations({name: getattr(self, name) for name in LIMITS})
        UCMWeight(self.d_min, self.d_max, self.ucm_weight)  # validates the kind
        object.__setattr__(self, "tool_body", ToolBody(self.tool, self.tool_diameter))  # checks its diameters
        self._check_obstacles()
        floor = "d_cri" if self.mode == "ucm" else "approach_tolerance"
        if self.lost_distance <= getattr(self, floor):
            expected = f"a distance above {floor} = {getattr(self, floor):g} m"
            raise InvalidArgumentError("lost_distance", expected, self.lost_distance)

    def _check_obstacles(self) -> None:
        """No obstacle holds the incision point, and the tool touches none at ``start``."""
        if len(self.obstacles) > MAX_OBSTACLES:
            raise InvalidArgumentError("obstacles", f"at most {MAX_OBSTACLES} obstacles", f"{len(self.obstacles)}")
        for i, ob in enumerate(self.obstacles):
            if ob.contains(np.zeros(3)):
                raise InvalidArgumentError(
                    f"obstacles[{i}] ({ob.name!r})", "an obstacle that leaves the incision point O_r free", ob
                )
        for pair in ToolClearance(self.tool_body, self.obstacles, self.incision).pairs(self.start, reach=0.0):
            ob = self.obstacles[pair.obstacle]
            raise InvalidArgumentError(
                f"obstacles[{pair.obstacle}] ({ob.name!r})",
                f"an obstacle clear of the tool at start (the tool is {-1e3 * pair.distance:.3g} mm inside it)",
                ob,
            )

    @functools.cached_property
    def tool_body(self) -> ToolBody:
        """The tool's capsules (from ``tool`` and ``tool_diameter``), in R_e."""
        return ToolBody(self.tool, self.tool_diameter)

    def replace(self, **overrides: Any) -> Scenario:
        """A copy with some fields changed; an unknown field name is an error naming it.

        A changed value that conflicts with a kept one (``d_min`` >= the kept ``d_max``) is the
        one the error names.
        """
        names = {f.name for f in dataclasses.fields(self)}
        for key in overrides:
            if key not in names:
                raise InvalidArgumentError(key, "a Scenario field: " + ", ".join(sorted(names)), overrides[key])
        numbers = {name: check_field(name, v) for name, v in overrides.items() if name in LIMITS}
        check_relations({name: numbers.get(name, getattr(self, name)) for name in LIMITS}, numbers)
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
