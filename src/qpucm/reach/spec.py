"""Reach specs: a setup, a target region and how each point's run is judged, in TOML (mm, deg).

::

    # the setup, either a scenario file's or a built-in scenario by name (relative to this file) ...
    scenario = "anatomy.toml"
    # ... or written here exactly as a scenario file: base, mode, [tool], [incision], [[obstacle]],
    # [gains], [ucm], [stack], [run] (backend, solver, projector, robot), [robot]; [[path]] is not
    # needed (each point has its own path) and, if given, is ignored
    [region]
    kind = "plane"               # a rectangle of a plane, in R_r (mm) ...
    origin_mm = [0, 0, 0]        # a point of the plane (default O_r)
    u_axis = [1, 0, 0]           # its two axes (directions in R_r, orthogonal; default r_x and r_y)
    v_axis = [0, 1, 0]
    u_range_mm = [-20, 20]       # the rectangle: origin + a u + b v, a and b in these ranges
    v_range_mm = [2, 30]
    resolution_mm = 1.0          # a cell size (or one per axis: [du, dv]); or cells = [40, 28]
    # kind = "box": min_mm = [x, y, z], max_mm = [x, y, z] (axis-aligned in R_r), resolution_mm or cells
    [reach]                      # optional; the defaults:
    speed_mm_s = 10.0            # the tissue speed of the runs (v_tis)
    margin_mm = 0.0              # the smallest clearance a reachable point's run may have
    tolerance_mm = 0.5           # how close the tip must end to the point
    incision_tolerance_mm = 0.1  # how far the tool's centre line may pass from O_r (RCM; UCM: d_cri + 0.01)
    start = "toward"             # the tip at O_r, the tool aimed at the point; "incision": aligned on r_y;
                                 # "setup": the setup's start (the approach first)
    screen = true                # skip the points no run can reach (beyond the tool's reach from O_r)
    # duration = 10.0            # each run's time limit [s]; default 2 * distance / speed + 2 * stall_time

The cells are counted before anything else: more than :data:`~qpucm.reach.region.MAX_CELLS` (10^6) is
refused naming ``region.resolution_mm`` (or ``region.cells``) unless ``max_cases`` (``qpucm reach
--max-cases``) raises the limit. Every error is a :class:`~qpucm.scenario_file.ScenarioFileError`
(one line: ``<file>: <field>: expected ..., got ...``), raised before any point runs.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import hashlib
import json
import math
import os
import pathlib
import pickle
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import pinocchio as pin

from .._validate import choice, non_negative, positive, power_text
from ..backend_options import backend_label, parse_backend
from ..errors import InvalidArgumentError, QpucmError
from ..obstacles import ToolClearance
from ..paths import Line
from ..robots import ROBOTS, Robot, UrdfArm
from ..scenario import LIMITS, Scenario, aligned_start, check_field, check_relations
from ..scenario_file import (
    MM,
    RUNAWAY,
    TOP_KEYS,
    RunOptions,
    ScenarioFileError,
    TomlTable,
    is_number,
    load_any,
    parse_toml,
    point_field,
    read_text,
    scenario_of,
)
from ..stack import Stack
from ..sweep.cases import KEY_LENGTH, case_key, scenario_identity
from ..sweep.spec import scenario_field
from .region import MAX_CELLS, BoxRegion, PlaneRegion, Region, cells_for

__all__ = ["NEAR_INCISION", "RCM_INCISION_TOLERANCE", "ReachCase", "ReachSpec", "load_spec", "loads_spec"]

#: The default incision tolerance in RCM mode [m]: how far the tool's centre line may pass from O_r.
RCM_INCISION_TOLERANCE = 0.1e-3
#: What the default incision tolerance in UCM mode adds to ``d_cri`` [m]: the wall's bound is first order,
#: and a curved tool sliding along the wall sits up to 6 um beyond ``d_cri`` (the runs of docs/design-tool.md).
UCM_WALL_SLACK = 10e-6
#: A point closer than this to O_r [m] is approached along r_y by this much (a path needs a length).
NEAR_INCISION = 1e-6
#: Decimals of the point's coordinates [mm] in its case's identity (and its run): 1 nm.
POINT_DIGITS = 6
Start = Literal["toward", "incision", "setup"]
STARTS: tuple[Start, ...] = ("toward", "incision", "setup")
_REGION_KEYS = {
    "plane": ("kind", "origin_mm", "u_axis", "v_axis", "u_range_mm", "v_range_mm", "resolution_mm", "cells"),
    "box": ("kind", "min_mm", "max_mm", "resolution_mm", "cells"),
}
_REACH_KEYS = ("speed_mm_s", "margin_mm", "tolerance_mm", "incision_tolerance_mm", "start", "screen", "duration")
# ReachSpec's arguments -> the [reach] keys they come from (for the errors)
_REACH_FIELDS = {
    "speed": "reach.speed_mm_s",
    "margin": "reach.margin_mm",
    "tolerance": "reach.tolerance_mm",
    "incision_tolerance": "reach.incision_tolerance_mm",
    "start": "reach.start",
    "screen": "reach.screen",
    "duration": "reach.duration",
}


@dataclass(frozen=True)
class ReachCase:
    """One point of a map: a case of the sweep engine (:func:`qpucm.sweep.runner.run_cases`).

    Attributes:
        key: content hash of :meth:`identity` (16 hex digits); the record's file name.
        seed: a 32-bit seed from the key (the runs are deterministic; recorded as a sweep's).
        setup: the setup's identity (see :attr:`ReachSpec.setup_id`).
        options: how the point is run and judged (:meth:`ReachSpec.options`).
        point_mm: the target point in R_r [mm], rounded to 1 nm.
    """

    key: str
    seed: int
    setup: str
    options: dict[str, Any]
    point_mm: tuple[float, float, float]

    @property
    def point(self) -> np.ndarray:
        """The target point in R_r [m]."""
        return np.array(self.point_mm) * MM

    def identity(self) -> dict[str, Any]:
        """What the key hashes: the setup, the options and the point (not its cell: two maps that
        share a point share its record)."""
        return {"kind": "reach", "setup": self.setup, "options": self.options, "point_mm": list(self.point_mm)}


@dataclass(frozen=True)
class ReachSpec:
    """A reachability map: a setup, a region and how each point's run is judged. SI units.

    Attributes:
        setup: the scenario whose tool, incision, mode, obstacles, gains and stack the runs use
            (its path is replaced by each point's, its start by the reach start, ``v_tis`` by ``speed``).
        region: the target points (:class:`~qpucm.reach.PlaneRegion` or :class:`~qpucm.reach.BoxRegion`).
        backend: ``projection[:PROJECTOR]`` or ``hqp[:SOLVER]`` (as a sweep's backends).
        robot: None, a robot name (:data:`qpucm.robots.ROBOTS`) or a :class:`~qpucm.robots.UrdfArm`
            (:meth:`placed_robot`).
        speed: the tissue speed of the runs [m/s].
        margin: the smallest clearance [m] a reachable point's run keeps from the obstacles.
        tolerance: how close [m] the tip must end to the point.
        incision_tolerance: how far [m] the tool's centre line may pass from O_r during the run;
            None: :data:`RCM_INCISION_TOLERANCE` in RCM mode, ``setup.d_cri`` plus :data:`UCM_WALL_SLACK` in
            UCM mode.
        start: "toward" (the tip at O_r, the tool turned about O_r from its alignment on r_y to
            aim at the point: a straight tool's run is then a pure insertion; aligned on r_y for a
            point not below the incision, ``y <= 0`` in R_r), "incision" (the tip
            at O_r, aligned on r_y: the tool turns while it goes in) or "setup" (``setup.start``:
            the approach runs first). A robot is placed once, for the start aligned on r_y (or the
            setup's); a start it cannot reach makes the point unreachable.
        screen: skip, as unreachable, the points farther from O_r than any run can reach (exact,
            see :attr:`reach_bound`).
        duration: each run's time limit [s]; None: ``2 * distance / speed + 2 * stall_time``
            (plus 20 s with ``start = "setup"``, for the approach).
        stack: the runs' stack; None: the setup's (the hook for tilt or depth limits).
        setup_id: the setup's identity in the cases' keys; None: a hash of the pickled setup
            (stable on one installation; a spec file names its setup by its text instead).
        source: where the spec came from (for messages and the manifest).
    """

    setup: Scenario
    region: Region
    backend: str = "projection:exact"
    robot: str | UrdfArm | None = None
    speed: float = 10e-3
    margin: float = 0.0
    tolerance: float = 0.5e-3
    incision_tolerance: float | None = None
    start: Start = "toward"
    screen: bool = True
    duration: float | None = None
    stack: Stack | None = None
    setup_id: str | None = None
    source: str = "<spec>"

    def __post_init__(self) -> None:
        if not isinstance(self.setup, Scenario):
            raise InvalidArgumentError("setup", "a qpucm.Scenario", self.setup)
        if not isinstance(self.region, PlaneRegion | BoxRegion):
            raise InvalidArgumentError("region", "a qpucm.reach.PlaneRegion or BoxRegion", self.region)
        if not isinstance(self.backend, str):
            raise InvalidArgumentError("backend", "a backend string such as projection or hqp:daqp", self.backend)
        object.__setattr__(self, "backend", backend_label(parse_backend(self.backend, "backend")))
        if self.robot is not None and not isinstance(self.robot, UrdfArm):
            choice("robot", self.robot, ROBOTS)
        object.__setattr__(self, "speed", check_field("v_tis", positive("speed", self.speed)))
        object.__setattr__(self, "margin", non_negative("margin", self.margin))
        object.__setattr__(self, "tolerance", positive("tolerance", self.tolerance))
        if self.incision_tolerance is not None:
            object.__setattr__(self, "incision_tolerance", positive("incision_tolerance", self.incision_tolerance))
        choice("start", self.start, STARTS)
        if not isinstance(self.screen, bool):
            raise InvalidArgumentError("screen", "True or False", self.screen)
        if self.duration is not None:
            object.__setattr__(self, "duration", positive("duration", self.duration))
        if self.stack is not None and not isinstance(self.stack, Stack):
            raise InvalidArgumentError("stack", "None or a qpucm.Stack", self.stack)
        if self.setup_id is None:
            digest = hashlib.sha256(pickle.dumps(self.setup)).hexdigest()[:KEY_LENGTH]
            object.__setattr__(self, "setup_id", f"scenario:{self.setup.name}:{digest}")
        elif not isinstance(self.setup_id, str) or not self.setup_id:
            raise InvalidArgumentError("setup_id", "None or a non-empty string", self.setup_id)
        self._check_runs()

    def _check_runs(self) -> None:
        """The runs' :attr:`template` and the run to the region's farthest corner are valid Scenarios
        (start, duration / dt, stack), and a robot reaches the start: bad input, before any point runs."""
        farthest = max(self._corners(), key=lambda p: float(np.linalg.norm(p)))
        try:
            self.scenario_for(farthest)
        except InvalidArgumentError as e:
            if e.argument == "duration":
                field = "duration" if self.duration is not None else "speed"
                raise InvalidArgumentError(field, f"{e.expected} (the run to the farthest point)", e.value) from None
            if e.argument.startswith("obstacles["):
                expected = f"a start where the tool is clear of {e.argument}: {e.expected}"
                raise InvalidArgumentError("start", expected, self.start) from None
            raise
        if self.robot is not None:
            try:
                self.placed_robot()
            except QpucmError as e:
                raise InvalidArgumentError("robot", f"a robot that reaches the reach start ({e})", self.robot) from None

    def _corners(self) -> list[np.ndarray]:
        r = self.region
        corners = np.array(np.meshgrid(*r.ranges, indexing="ij")).reshape(len(r.ranges), -1).T
        return [r.origin + c @ r.directions for c in corners]

    # -- what the runs are -----------------------------------------------------------------------

    @property
    def incision_bound(self) -> float:
        """How far [m] the tool's centre line may pass from O_r in a reachable point's run."""
        if self.incision_tolerance is not None:
            return self.incision_tolerance
        return self.setup.d_cri + UCM_WALL_SLACK if self.setup.mode == "ucm" else RCM_INCISION_TOLERANCE

    @property
    def reach_bound(self) -> float:
        """The farthest a reachable point can be from O_r [m]: the tool's length (the incision on its
        body, the chord no longer than the arc) + :attr:`incision_bound` + ``tolerance``."""
        return self.setup.tool.length + self.incision_bound + self.tolerance

    @functools.cached_property
    def template(self) -> Scenario:
        """The setup as every run uses it, validated once: the reference start (the setup's with
        ``start = "setup"``, else the tip at O_r aligned on r_y), ``speed``, the stack; a 1 mm path
        along r_y. :meth:`scenario_for` copies it (``Scenario.replace`` would rebuild the tool's body)."""
        sc = self.setup
        fields: dict[str, Any] = {
            "path": Line(np.zeros(3), [0.0, 1e-3, 0.0]),
            "start": sc.start if self.start == "setup" else aligned_start(sc.tool, sc.incision, 0.0),
            "v_tis": self.speed,
            "name": f"{sc.name} reach",
            "paper": None,
            "variants": {},
        }
        if self.stack is not None:
            fields["stack"] = self.stack
        try:
            return sc.replace(**fields)
        except InvalidArgumentError as e:
            if e.argument.startswith("obstacles["):
                expected = f"a start where the tool is clear of {e.argument}: {e.expected}"
                raise InvalidArgumentError("start", expected, self.start) from None
            raise

    def start_pose(self, point: Any) -> pin.SE3:
        """The ``oMe`` the run to ``point`` (R_r [m]) starts from (see ``start``)."""
        reference = self.template.start
        d = np.asarray(point, dtype=float)
        if self.start != "toward" or d[1] <= 0.0:  # a point not below the incision: no way in toward it
            return reference
        incision = self.setup.incision
        turn = pin.Quaternion.FromTwoVectors(np.array([0.0, 1.0, 0.0]), d / np.linalg.norm(d)).matrix()
        return incision * pin.SE3(turn, np.zeros(3)) * incision.inverse() * reference

    def run_duration(self, distance: float) -> float:
        """The time limit [s] of the run to a point ``distance`` [m] from O_r."""
        if self.duration is not None:
            return self.duration
        approach = 20.0 if self.start == "setup" else 0.0
        return 2.0 * distance / self.speed + 2.0 * self.setup.stall_time + approach

    def scenario_for(self, point: Any) -> Scenario:
        """The Scenario of the run to ``point`` (R_r [m]): :attr:`template` with a straight path from
        O_r to the point, its start (:meth:`start_pose`) and time limit (:meth:`run_duration`).

        Raises:
            InvalidArgumentError: the time limit is too many steps (``duration``), or, aimed at the
                point, the tool is inside an obstacle at the start (``obstacles[i] ('name')``).
        """
        p = np.asarray(point, dtype=float)
        if float(np.linalg.norm(p)) < NEAR_INCISION:
            p = p + np.array([0.0, NEAR_INCISION, 0.0])
        template = self.template
        duration = self.run_duration(float(np.linalg.norm(p)))
        check_relations({f: getattr(template, f) for f in LIMITS} | {"duration": duration}, ("duration",))
        sc = copy.copy(template)  # a frozen dataclass: its fields set as its __post_init__ does
        for name, value in (("path", Line(np.zeros(3), p)), ("start", self.start_pose(p)), ("duration", duration)):
            object.__setattr__(sc, name, value)
        if self.start == "toward" and sc.obstacles:
            clearance = ToolClearance(sc.tool_body, sc.obstacles, sc.incision)
            for pair in clearance.pairs(sc.start, reach=0.0):
                ob = sc.obstacles[pair.obstacle]
                expected = f"a start clear of the obstacle (the tool is {-1e3 * pair.distance:.3g} mm inside it)"
                raise InvalidArgumentError(f"obstacles[{pair.obstacle}] ({ob.name!r})", expected, ob)
        return sc

    def placed_robot(self) -> Robot | None:
        """The robot placed for the reference start (:attr:`template`'s), the same for every point."""
        if self.robot is None:
            return None
        from ..robots import place_for

        return place_for(self.robot, self.template)[0]

    def simulate_options(self) -> dict[str, Any]:
        """:func:`qpucm.simulate`'s backend options (the robot is the caller's: placed once)."""
        return parse_backend(self.backend, "backend")

    def robot_identity(self) -> Any:
        if self.robot is None:
            return "none"
        if isinstance(self.robot, UrdfArm):
            return {**dataclasses.asdict(self.robot), "path": scenario_identity(self.robot.path)}
        return self.robot

    def options(self) -> dict[str, Any]:
        """How the points are run and judged, in mm and s (part of every case's identity)."""
        return {
            "backend": self.backend,
            "robot": self.robot_identity(),
            "speed_mm_s": self.speed / MM,
            "margin_mm": self.margin / MM,
            "tolerance_mm": self.tolerance / MM,
            "incision_tolerance_mm": self.incision_bound / MM,
            "start": self.start,
            "screen": self.screen,
            "duration_s": self.duration,
            "stack": None if self.stack is None else repr(self.stack),
        }

    def case(self, point: Any) -> ReachCase:
        """The case of the point ``point`` (R_r [m])."""
        return _case(str(self.setup_id), self.options(), point)

    def cases(self) -> list[ReachCase]:
        """Every cell's case, in grid order (the region's first axis fastest)."""
        setup, options = str(self.setup_id), self.options()
        return [_case(setup, options, p) for p in self.region.points()]


def _case(setup: str, options: dict[str, Any], point: Any) -> ReachCase:
    x, y, z = (round(float(c) / MM, POINT_DIGITS) + 0.0 for c in np.asarray(point, dtype=float))  # + 0.0: no -0.0
    identity = {"kind": "reach", "setup": setup, "options": options, "point_mm": [x, y, z]}
    key, seed = case_key(identity)
    return ReachCase(key, seed, setup, options, (x, y, z))


# -- TOML -----------------------------------------------------------------------------------------


def _numbers(t: TomlTable, key: str, n: int, what: str) -> list[float]:
    v = t.get(key)
    if not (isinstance(v, list) and len(v) == n and all(is_number(x) for x in v)):
        raise t.fail(key, f"{what} (an array of {n} numbers)")
    return [float(x) for x in v]


def _direction(t: TomlTable, key: str, default: list[float]) -> np.ndarray:
    v = np.array(_numbers(t, key, 3, "a direction in R_r") if key in t.data else default)
    if float(np.linalg.norm(v)) <= 1e-12:
        raise t.fail(key, "a direction in R_r (a non-zero vector)")
    return v / np.linalg.norm(v)


def _extent(t: TomlTable, key: str) -> tuple[float, float]:
    low, high = _numbers(t, key, 2, "a range [low, high] in mm")
    if not low < high:
        raise t.fail(key, "a range [low, high] with low < high (a region of zero extent has no cell)")
    if max(abs(low), abs(high)) > 1e4:
        raise t.fail(key, "a range within 10000 mm of the origin")
    return low * MM, high * MM


def _counts(t: TomlTable, extents: list[float], max_cases: int) -> tuple[str, tuple[int, ...]]:
    """(key, cells per axis) from ``resolution_mm`` or ``cells``, counted against ``max_cases``."""
    given = [k for k in ("resolution_mm", "cells") if k in t.data]
    if not given:
        raise t.fail("resolution_mm", "resolution_mm (a cell size) or cells (cells per axis): the grid")
    if len(given) > 1:
        raise t.fail("cells", "either resolution_mm (a cell size) or cells (cells per axis), not both")
    key, v, n = given[0], t.data[given[0]], len(extents)
    if key == "cells":
        ints = isinstance(v, list) and len(v) == n and all(isinstance(c, int) and not isinstance(c, bool) for c in v)
        if not (ints and all(c >= 1 for c in v)):
            raise t.fail("cells", f"an array of {n} integers >= 1 (cells per axis)")
        counts = tuple(v)
    else:
        sizes = [v] * n if is_number(v) else v
        if not (isinstance(sizes, list) and len(sizes) == n and all(is_number(h) for h in sizes)):
            raise t.fail(key, f"a cell size in mm, or an array of {n} (one per axis)")
        if not all(h > 0 for h in sizes):
            raise t.fail(key, "cell sizes > 0 mm")
        try:
            counts = cells_for(extents, [h * MM for h in sizes])
        except InvalidArgumentError:
            raise t.fail(key, "a cell size not vanishingly small beside the region") from None
    total = math.prod(counts)
    if total > max_cases:
        shown = " x ".join(map(_count, counts))
        expected = f"at most {power_text(max_cases)} cells (qpucm reach --max-cases N raises the limit), not {shown}"
        raise ScenarioFileError(t.file, t.at(key), f"{expected} = {_count(total)} cells", v)
    return key, counts


def _count(n: int) -> str:
    """A count as it is, or about it when it has more than 12 digits."""
    if n < 10**12:
        return str(n)
    return f"{float(n):.3g}" if n < 10**308 else f"10^{len(str(n)) - 1}"


def _region(file: str, data: object, max_cases: int) -> Region:
    t = TomlTable(file, "region", data)
    kind = t.choice("kind", tuple(_REGION_KEYS))
    t.check(_REGION_KEYS[kind], f"a key of a {kind} [region]")
    if kind == "plane":
        origin = point_field(t, "origin_mm", np.zeros(3))
        u = _direction(t, "u_axis", [1.0, 0.0, 0.0])
        v = _direction(t, "v_axis", [0.0, 1.0, 0.0])
        if abs(float(u @ v)) > 1e-6:
            raise t.fail(
                "v_axis", "a direction orthogonal to u_axis" + ("" if "v_axis" in t.data else " (give v_axis)")
            )
        ranges = [_extent(t, "u_range_mm"), _extent(t, "v_range_mm")]
        key, counts = _counts(t, [hi - lo for lo, hi in ranges], max_cases)
        return PlaneRegion(origin, u, v, ranges[0], ranges[1], cells=counts)
    low, high = point_field(t, "min_mm"), point_field(t, "max_mm")
    for i, axis in enumerate("xyz"):
        if not low[i] < high[i]:
            expected = f"a corner above min_mm on every axis ({axis}: a box of zero extent has no cell)"
            raise t.fail("max_mm", expected)
    key, counts = _counts(t, list(high - low), max_cases)
    return BoxRegion(low, high, cells=counts)


def _reach(file: str, data: object) -> dict[str, Any]:
    """The ``[reach]`` table as :class:`ReachSpec` keyword arguments (SI)."""
    t = TomlTable(file, "reach", data, _REACH_KEYS)
    out: dict[str, Any] = {"speed": t.number("speed_mm_s", 10.0, ">0") * MM}
    try:
        check_field("v_tis", out["speed"])
    except InvalidArgumentError:
        raise t.fail("speed_mm_s", "a tissue speed in (0, 100] mm/s") from None
    out["margin"] = t.number("margin_mm", 0.0, ">=0") * MM
    out["tolerance"] = t.number("tolerance_mm", 0.5, ">0") * MM
    if "incision_tolerance_mm" in t.data:
        out["incision_tolerance"] = t.number("incision_tolerance_mm", sign=">0") * MM
    out["start"] = t.choice("start", STARTS, "toward")
    screen = t.get("screen", True)
    if not isinstance(screen, bool):
        raise t.fail("screen", "true or false")
    out["screen"] = screen
    if "duration" in t.data:
        out["duration"] = t.number("duration", sign=">0")
    return out


def _canonical(doc: dict[str, Any]) -> str:
    return json.dumps(doc, sort_keys=True, separators=(",", ":"), ensure_ascii=True, default=str)


def _setup(source: str, doc: dict[str, Any], folder: pathlib.Path) -> tuple[Scenario, RunOptions, str]:
    """The setup: ``scenario = NAME | FILE`` or the scenario file's tables in ``doc``; and its identity."""
    known = ("scenario", *TOP_KEYS)
    for key in doc:
        if key not in known:
            expected = "a key of a reach spec: scenario, [region], [reach], or a scenario file's: " + ", ".join(
                TOP_KEYS
            )
            raise ScenarioFileError(source, key, expected, key)
    if "scenario" in doc:
        t = TomlTable(source, "", doc)
        other = next((k for k in doc if k != "scenario"), None)
        if other is not None:
            raise t.fail(other, "nothing beside scenario = ... but [region] and [reach] (or the setup's tables here)")
        name = scenario_field(t, folder)
        sc, run = load_any(name)
        return sc, run, scenario_identity(name)
    setup = dict(doc)
    identity = "inline:" + hashlib.sha256(_canonical(setup).encode()).hexdigest()[:KEY_LENGTH]
    if "path" not in setup and "base" not in setup:
        setup["path"] = [{"kind": "line", "end_mm": [0.0, 1.0, 0.0]}]  # each point has its own path
    try:
        sc, run = scenario_of(source, setup, folder)
    except RUNAWAY as e:
        raise ScenarioFileError(source, "file", "values small enough to compute with", type(e).__name__) from None
    return sc, run, identity


def loads_spec(text: str, source: str = "<string>", max_cases: int = MAX_CELLS) -> ReachSpec:
    """A :class:`ReachSpec` from TOML text (see the module docstring); relative files are found next
    to ``source``. The cells are counted first (at most ``max_cases``); every error names its field."""
    if isinstance(max_cases, bool) or not isinstance(max_cases, int) or max_cases < 1:
        raise InvalidArgumentError("--max-cases", "an integer >= 1", max_cases)
    doc = parse_toml(text, source)
    folder = pathlib.Path(source).parent if not source.startswith("<") else pathlib.Path.cwd()
    if "region" not in doc:
        raise ScenarioFileError(source, "region", "a [region] table (required): kind = 'plane' or 'box'", "nothing")
    region = _region(source, doc.pop("region"), max_cases)
    options = _reach(source, doc.pop("reach", {}))
    setup, run, identity = _setup(source, doc, folder)
    backend = backend_label({"backend": run.backend, "solver": run.solver, "projector": run.projector})
    try:
        return ReachSpec(setup, region, backend, run.robot, setup_id=identity, source=source, **options)
    except InvalidArgumentError as e:
        robot = "robot" if "robot" in doc else "run.robot"
        field = _REACH_FIELDS.get(e.argument, robot if e.argument == "robot" else e.argument)
        raise ScenarioFileError(source, field, e.expected, e.value) from None


def load_spec(path: str | os.PathLike[str], max_cases: int = MAX_CELLS) -> ReachSpec:
    """The :class:`ReachSpec` of a TOML file (see the module docstring)."""
    return loads_spec(read_text(path), os.fspath(path), max_cases)
