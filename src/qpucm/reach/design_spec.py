"""Tool design specs: a reach spec (the setup, the target region, how a cell is judged), a tool family
and how to search it, in TOML (mm).

::

    # a reach spec's keys (docs/reach.md): the setup (scenario = ... or a scenario file's tables),
    # [region] and [reach]; the setup's tool is replaced by each candidate (a [tool] table, if given,
    # only lends its diameters; without one, and without scenario or base, none is needed)
    [family]
    kind = "curved"               # circular arcs ...
    radius_mm = [8, 40]           # the radius range (low = high fixes it)
    arc_length_mm = [15, 40]      # the arc length range; a member needs arc length < 2 pi radius
    # kind = "spline": points = 3 (k >= 2 control points after O_e, at (x_i, i * spacing_mm, 0) in R_e),
    #   spacing_mm = 8, offset_mm = [-6, 6] (every x_i's range; or one range per point: [[lo, hi], ...])
    [design]                      # optional; the defaults:
    budget = 25                   # the most tool evaluations (one evaluation: one tool's whole map)
    method = "grid"               # "grid": a coarse grid then pattern refinement; "evolution": scipy's
                                  # differential evolution
    grid = 3                      # grid: points per parameter of the coarse grid
    min_step_mm = 0.25            # grid: the refinement stops when its step is below this on every parameter
    popsize = 5                   # evolution: scipy's popsize (a generation: popsize x parameters tools, >= 5)
    seed = 0                      # evolution: the seed (the grid method uses no randomness)
    # max_insertion_mm = 30       # a cell counts only if its run kept at most this much tool inside
                                  # (the arc length beyond the incision, the record's insertion_mm)

Every error is a :class:`~qpucm.scenario_file.ScenarioFileError` naming its field
(``family.arc_length_mm``, ``design.budget``, ``region.cells`` ...), raised before any tool is evaluated.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, Literal

import numpy as np

from .._validate import positive
from ..errors import InvalidArgumentError
from ..geometry import CurvedTool, SplineTool, Tool
from ..scenario import aligned_start
from ..scenario_file import MIN_TOOL_MM, MM, ScenarioFileError, TomlTable, is_number, parse_toml, read_text
from ..sweep.cases import KEY_LENGTH
from .region import MAX_CELLS
from .spec import ReachSpec, loads_spec

__all__ = [
    "METHODS",
    "CurvedFamily",
    "DesignSpec",
    "Family",
    "SplineFamily",
    "load_design",
    "loads_design",
]

Method = Literal["grid", "evolution"]
METHODS: tuple[Method, ...] = ("grid", "evolution")
#: Decimals of a tool's parameters [mm] in its identity: 1 um (two tools closer than that are one).
PARAM_DIGITS = 3
#: How far below ``2 pi radius`` a curved member's arc length must stay (relative): a closed circle is no tool.
_CLOSED = 1e-9
_FAMILY_KEYS = {
    "curved": ("kind", "radius_mm", "arc_length_mm"),
    "spline": ("kind", "points", "spacing_mm", "offset_mm"),
}
_DESIGN_KEYS = ("budget", "method", "grid", "min_step_mm", "popsize", "seed", "max_insertion_mm")
# DesignSpec's and the families' arguments -> their TOML fields (for the errors)
_FIELDS = {
    "radius": "family.radius_mm",
    "arc_length": "family.arc_length_mm",
    "points": "family.points",
    "spacing": "family.spacing_mm",
    "offsets": "family.offset_mm",
    "budget": "design.budget",
    "method": "design.method",
    "grid": "design.grid",
    "min_step": "design.min_step_mm",
    "popsize": "design.popsize",
    "seed": "design.seed",
    "max_insertion": "design.max_insertion_mm",
    "reach.start": "reach.start",
}


def _bounds(name: str, value: object) -> tuple[float, float]:
    """A range ``(low, high)`` [m], ``0 < low <= high`` (equal: the parameter is fixed)."""
    if not (isinstance(value, Sequence) and len(value) == 2):
        raise InvalidArgumentError(name, "a range (low, high) [m]", value)
    low, high = (positive(name, v) for v in value)
    if low > high:
        raise InvalidArgumentError(name, "a range (low, high) with low <= high (low > high: no member)", value)
    return low, high


def _signed_bounds(name: str, value: object) -> tuple[float, float]:
    if not (isinstance(value, Sequence) and len(value) == 2 and all(is_number(v) for v in value)):
        raise InvalidArgumentError(name, "a range (low, high) [m]", value)
    low, high = float(value[0]), float(value[1])
    if low > high:
        raise InvalidArgumentError(name, "a range (low, high) with low <= high (low > high: no member)", value)
    return low, high


def _mm(x: float) -> float:
    return round(float(x) / MM, PARAM_DIGITS) + 0.0  # + 0.0: no -0.0


@dataclass(frozen=True)
class Family:
    """A set of tools given by a parameter vector ``x`` (SI) in a box (:attr:`bounds`). Build a
    :class:`CurvedFamily` or a :class:`SplineFamily`."""

    kind: ClassVar[str] = ""

    @property
    def names(self) -> tuple[str, ...]:
        """The parameters' names (their TOML keys without ``_mm``)."""
        raise NotImplementedError

    @property
    def bounds(self) -> tuple[tuple[float, float], ...]:
        """Each parameter's range [m]."""
        raise NotImplementedError

    def valid(self, x: Sequence[float]) -> bool:
        """Whether ``x`` is a member (a tool can be built from it)."""
        return True

    def build(self, x: Sequence[float]) -> Tool:
        """The tool of ``x`` (a member)."""
        raise NotImplementedError

    def rounded(self, x: Sequence[float]) -> tuple[float, ...]:
        """``x`` rounded to 1 um (:data:`PARAM_DIGITS`), in m: the tool evaluated for ``x``."""
        return tuple(_mm(v) * MM for v in x)

    def params_mm(self, x: Sequence[float]) -> dict[str, float]:
        """``x`` by name, in mm, rounded to 1 um: the tool's identity."""
        return {f"{n}_mm": _mm(v) for n, v in zip(self.names, x, strict=True)}

    def label(self, x: Sequence[float]) -> str:
        """A short name of the tool of ``x``, e.g. ``curved r=16 L=25`` (mm)."""
        shown = " ".join(
            f"{_SHORT.get(n, n)}={v:g}" for n, v in zip(self.names, self.params_mm(x).values(), strict=True)
        )
        return f"{self.kind} {shown}"

    def key(self, x: Sequence[float]) -> str:
        """The tool's identity as 16 hex digits (in its cells' setup identity, so in their records' keys)."""
        text = json.dumps({"family": self.kind, **self.params_mm(x)}, sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:KEY_LENGTH]

    def reference(self) -> tuple[float, ...]:
        """A member: the box's centre if valid, else one that :meth:`valid` accepts (the setup's tool
        in a spec file that has none)."""
        centre = tuple(0.5 * (lo + hi) for lo, hi in self.bounds)
        return centre

    def describe(self) -> dict[str, Any]:
        """The family in mm, as JSON."""
        return {
            "kind": self.kind,
            **{f"{n}_mm": [lo / MM, hi / MM] for n, (lo, hi) in zip(self.names, self.bounds, strict=True)},
        }


_SHORT = {"radius": "r", "arc_length": "L"}


@dataclass(frozen=True)
class CurvedFamily(Family):
    """Circular-arc tools (:class:`~qpucm.CurvedTool`): ``x = (radius, arc_length)`` [m] in the ranges
    ``radius`` and ``arc_length``; a member has ``arc_length < 2 pi radius``.

    Raises:
        InvalidArgumentError: a range that is not ``0 < low <= high``, or no member (every arc
            length of the range at least ``2 pi`` times every radius), naming ``arc_length``.
    """

    radius: tuple[float, float]
    arc_length: tuple[float, float]
    kind: ClassVar[str] = "curved"

    def __post_init__(self) -> None:
        object.__setattr__(self, "radius", _bounds("radius", self.radius))
        object.__setattr__(self, "arc_length", _bounds("arc_length", self.arc_length))
        if not self.arc_length[0] < 2.0 * math.pi * self.radius[1] * (1.0 - _CLOSED):
            most = 2.0 * math.pi * self.radius[1]
            expected = (
                f"an arc length below 2 pi radius for some radius of the range (2 pi x {self.radius[1] / MM:g} mm = "
                f"{most / MM:.4g} mm): no curved tool of these ranges exists"
            )
            raise InvalidArgumentError("arc_length", expected, self.arc_length)

    @property
    def names(self) -> tuple[str, ...]:
        return ("radius", "arc_length")

    @property
    def bounds(self) -> tuple[tuple[float, float], ...]:
        return (self.radius, self.arc_length)

    def valid(self, x: Sequence[float]) -> bool:
        r, s = self.rounded(x)
        return bool(s < 2.0 * math.pi * r * (1.0 - _CLOSED))

    def build(self, x: Sequence[float]) -> Tool:
        r, s = self.rounded(x)
        return CurvedTool(radius=r, arc_length=s)

    def reference(self) -> tuple[float, ...]:
        centre = super().reference()
        return centre if self.valid(centre) else (self.radius[1], self.arc_length[0])

    @property
    def longest(self) -> float:
        """The longest member's arc length (its supremum) [m]."""
        return min(self.arc_length[1], 2.0 * math.pi * self.radius[1])


@dataclass(frozen=True)
class SplineFamily(Family):
    """Planar spline tools (:class:`~qpucm.SplineTool`) through ``O_e`` and ``points`` control points
    ``(x_i, i * spacing, 0)`` in R_e (``i = 1 .. points``), their offsets ``x = (x_1, ..)`` [m] each in
    its range of ``offsets`` (one range for all, or one per point). Every ``x`` is a member.
    """

    points: int
    spacing: float
    offsets: tuple[tuple[float, float], ...]
    kind: ClassVar[str] = "spline"

    def __post_init__(self) -> None:
        k = self.points
        if isinstance(k, bool) or not isinstance(k, int | np.integer) or k < 2:
            raise InvalidArgumentError("points", "an integer >= 2 (control points after O_e)", k)
        object.__setattr__(self, "points", int(k))
        object.__setattr__(self, "spacing", positive("spacing", self.spacing))
        given = self.offsets
        if isinstance(given, Sequence) and len(given) == 2 and all(is_number(v) for v in given):
            ranges = [_signed_bounds("offsets", given)] * k
        elif isinstance(given, Sequence) and len(given) == k:
            ranges = [_signed_bounds("offsets", r) for r in given]
        else:
            raise InvalidArgumentError("offsets", f"a range (low, high) [m], or {k} of them (one per point)", given)
        object.__setattr__(self, "offsets", tuple(ranges))

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(f"offset{i + 1}" for i in range(self.points))

    @property
    def bounds(self) -> tuple[tuple[float, float], ...]:
        return self.offsets

    def control_points(self, x: Sequence[float]) -> np.ndarray:
        """The spline's samples in R_e [m], ``O_e`` first, (points + 1, 3)."""
        xs = self.rounded(x)
        return np.array([[0.0, 0.0, 0.0]] + [[v, (i + 1) * self.spacing, 0.0] for i, v in enumerate(xs)])

    def build(self, x: Sequence[float]) -> Tool:
        return SplineTool(self.control_points(x))

    def describe(self) -> dict[str, Any]:
        return {"kind": self.kind, "points": self.points, "spacing_mm": self.spacing / MM} | {
            "offset_mm": [[lo / MM, hi / MM] for lo, hi in self.offsets]
        }


@dataclass(frozen=True)
class DesignSpec:
    """A tool design: which member of ``family`` reaches the most of ``reach``'s region. SI units.

    Attributes:
        reach: the setup, the region and how each cell's run is judged (:class:`~qpucm.reach.ReachSpec`;
            its ``margin`` is the clearance a reachable cell's run keeps). Its setup's tool is replaced
            by each candidate (its diameters kept), and so is its start (``reach.start`` must be
            "toward" or "incision": the setup's own start is its tool's).
        family: the candidates (:class:`CurvedFamily` or :class:`SplineFamily`).
        budget: the most tool evaluations (one evaluation: one tool's whole map); exact, see
            :func:`~qpucm.reach.design_tool`.
        method: "grid" (a coarse grid of ``grid`` points per parameter, then pattern refinement) or
            "evolution" (:func:`scipy.optimize.differential_evolution`, ``popsize`` and ``seed``).
        grid: the coarse grid's points per parameter (>= 2).
        min_step: the grid method's refinement stops when its step is below this on every parameter [m].
        popsize: differential evolution's population size per parameter (a generation: ``popsize x
            parameters`` tools, at least 5; the budget must hold one).
        seed: differential evolution's seed (the grid method is deterministic without one).
        max_insertion: a cell counts only if its run kept at most this arc length of the tool beyond
            the incision (the record's ``insertion_mm``) [m]; None: no bound beyond the tool's length.
        source: where the spec came from.
    """

    reach: ReachSpec
    family: CurvedFamily | SplineFamily
    budget: int = 25
    method: Method = "grid"
    grid: int = 3
    min_step: float = 0.25e-3
    popsize: int = 5
    seed: int = 0
    max_insertion: float | None = None
    source: str = "<design>"

    def __post_init__(self) -> None:
        if not isinstance(self.reach, ReachSpec):
            raise InvalidArgumentError("reach", "a qpucm.reach.ReachSpec", self.reach)
        if not isinstance(self.family, CurvedFamily | SplineFamily):
            raise InvalidArgumentError("family", "a CurvedFamily or a SplineFamily", self.family)
        if self.reach.start == "setup":
            expected = "'toward' or 'incision' (the setup's own start is its tool's, not the candidates')"
            raise InvalidArgumentError("reach.start", expected, self.reach.start)
        for name, least in (("budget", 1), ("grid", 2), ("popsize", 1), ("seed", 0)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < least:
                raise InvalidArgumentError(name, f"an integer >= {least}", v)
            object.__setattr__(self, name, int(v))
        if self.method not in METHODS:
            raise InvalidArgumentError("method", "one of " + ", ".join(repr(m) for m in METHODS), self.method)
        object.__setattr__(self, "min_step", positive("min_step", self.min_step))
        if self.max_insertion is not None:
            object.__setattr__(self, "max_insertion", positive("max_insertion", self.max_insertion))
        self._check_budget()
        self._check_reach()

    @property
    def dimensions(self) -> int:
        """The parameters that vary (a range of zero width fixes its parameter)."""
        return sum(hi > lo for lo, hi in self.family.bounds)

    def coarse_grid(self) -> list[tuple[float, ...]]:
        """The grid method's first tools: ``grid`` points per varying parameter (one for a fixed one),
        the first parameter slowest, the members only."""
        axes = [np.linspace(lo, hi, self.grid) if hi > lo else np.array([lo]) for lo, hi in self.family.bounds]
        mesh = np.meshgrid(*axes, indexing="ij")
        points = [tuple(float(a.ravel()[i]) for a in mesh) for i in range(mesh[0].size)]
        out = list(dict.fromkeys(self.family.rounded(p) for p in points if self.family.valid(p)))
        return out

    @property
    def generation(self) -> int:
        """Differential evolution's tools per generation: ``popsize x`` the varying parameters, at
        least 5 (scipy's least population)."""
        return max(5, self.popsize * max(1, self.dimensions))

    def _check_budget(self) -> None:
        if self.method == "grid":
            n = len(self.coarse_grid())
            if self.budget < n:
                expected = f"at least the coarse grid's {n} tools (or a smaller design.grid)"
                raise InvalidArgumentError("budget", expected, self.budget)
        elif self.budget < self.generation:
            expected = (
                f"at least one generation of {self.generation} tools (popsize x {max(1, self.dimensions)} parameters)"
            )
            raise InvalidArgumentError("budget", expected, self.budget)

    def _check_reach(self) -> None:
        """A curved family with a member long enough to reach the region's nearest cell."""
        if not isinstance(self.family, CurvedFamily):
            return
        nearest = (
            float(np.min(np.linalg.norm(self.reach.region.points(), axis=1)))
            if self.reach.region.count <= 10**5
            else 0.0
        )
        reach = self.family.longest + self.reach.incision_bound + self.reach.tolerance
        if self.reach.screen and reach < nearest:
            expected = (
                f"arc lengths that reach the region's nearest cell, {nearest / MM:.4g} mm from O_r "
                f"(the longest member reaches {reach / MM:.4g} mm): no member reaches any cell"
            )
            raise InvalidArgumentError("arc_length", expected, self.family.arc_length)

    # -- the candidates' reach specs -------------------------------------------------------------

    def tool_spec(self, x: Sequence[float]) -> ReachSpec:
        """The reach spec of the tool of ``x``: :attr:`reach` with the setup's tool replaced (its
        diameters kept; its start aligned on r_y 2 mm above the incision, the runs' start being the
        reach's) and a setup identity naming the tool.

        Raises:
            InvalidArgumentError: ``x`` is no member, or its runs cannot be set up (e.g. it starts
                inside an obstacle).
        """
        if not self.family.valid(x):
            raise InvalidArgumentError("x", f"a member of the {self.family.kind} family", tuple(x))
        base = self.reach
        tool = self.family.build(x)
        sc = base.setup
        setup = sc.replace(tool=tool, start=aligned_start(tool, sc.incision))
        setup_id = f"{base.setup_id}|tool:{self.family.key(x)}"
        return dataclasses.replace(base, setup=setup, setup_id=setup_id)

    def describe(self) -> dict[str, Any]:
        """The spec as JSON (mm)."""
        return {
            "source": self.source,
            "setup": self.reach.setup_id,
            "region": self.reach.region.describe(),
            "options": self.reach.options(),
            "family": self.family.describe(),
            "budget": self.budget,
            "method": self.method,
            "grid": self.grid,
            "min_step_mm": self.min_step / MM,
            "popsize": self.popsize,
            "seed": self.seed,
            "max_insertion_mm": None if self.max_insertion is None else self.max_insertion / MM,
        }


# -- TOML -----------------------------------------------------------------------------------------


def _range_mm(t: TomlTable, key: str, sign: str = ">0") -> tuple[float, float]:
    return _range_of(t.file, t.at(key), t.get(key), sign)


def _range_of(file: str, field: str, v: object, sign: str) -> tuple[float, float]:
    """A range ``[low, high]`` in mm (``sign`` ">0": lengths) as ``(low, high)`` [m]."""
    if not (isinstance(v, list) and len(v) == 2 and all(is_number(x) for x in v)):
        raise ScenarioFileError(file, field, "a range [low, high] in mm (an array of 2 numbers)", v)
    low, high = float(v[0]), float(v[1])
    if sign == ">0" and low < MIN_TOOL_MM:
        expected = f"a range [low, high] of tool dimensions >= {MIN_TOOL_MM:g} mm"
        hint = f" (is {low:g} in m? that is {low * 1e3:g} mm)" if low > 0 and low * 1e3 >= MIN_TOOL_MM else ""
        raise ScenarioFileError(file, field, expected + hint, v)
    if low > high:
        raise ScenarioFileError(file, field, "a range [low, high] with low <= high (low > high: no member)", v)
    if max(abs(low), abs(high)) > 1e4:
        raise ScenarioFileError(file, field, "a range within 10000 mm", v)
    return low * MM, high * MM


def _family(file: str, data: object) -> CurvedFamily | SplineFamily:
    t = TomlTable(file, "family", data)
    kind = t.choice("kind", tuple(_FAMILY_KEYS))
    t.check(_FAMILY_KEYS[kind], f"a key of a {kind} [family]")
    with t.blame({"radius": "radius_mm", "arc_length": "arc_length_mm", "offsets": "offset_mm"}):
        if kind == "curved":
            return CurvedFamily(_range_mm(t, "radius_mm"), _range_mm(t, "arc_length_mm"))
        k = t.get("points")
        if isinstance(k, bool) or not isinstance(k, int) or not 2 <= k <= 12:
            raise t.fail("points", "an integer in [2, 12] (control points after O_e)")
        spacing = t.number("spacing_mm", sign=">0")
        if spacing < MIN_TOOL_MM:
            raise t.fail("spacing_mm", f"a spacing >= {MIN_TOOL_MM:g} mm")
        offsets = t.get("offset_mm")
        if isinstance(offsets, list) and offsets and all(isinstance(r, list) for r in offsets):
            if len(offsets) != k:
                raise t.fail("offset_mm", f"one range [low, high] in mm, or {k} of them (one per point)")
            ranges = [_range_of(file, f"family.offset_mm[{i}]", r, "") for i, r in enumerate(offsets)]
        else:
            ranges = [_range_mm(t, "offset_mm", "")]
        return SplineFamily(k, spacing * MM, tuple(ranges if len(ranges) == k else ranges * k))


def _design(file: str, data: object) -> dict[str, Any]:
    """The ``[design]`` table as :class:`DesignSpec` keyword arguments (SI)."""
    t = TomlTable(file, "design", data, _DESIGN_KEYS)
    out: dict[str, Any] = {}
    for key, least in (("budget", 1), ("grid", 2), ("popsize", 1), ("seed", 0)):
        if key in t.data:
            v = t.data[key]
            if isinstance(v, bool) or not isinstance(v, int) or v < least or v > 2**31:
                raise t.fail(
                    key, f"an integer >= {least}" + (" (the most tool evaluations)" if key == "budget" else "")
                )
            out[key] = v
    if "method" in t.data:
        out["method"] = t.choice("method", METHODS)
    if "min_step_mm" in t.data:
        out["min_step"] = t.number("min_step_mm", sign=">0") * MM
    if "max_insertion_mm" in t.data:
        out["max_insertion"] = t.number("max_insertion_mm", sign=">0") * MM
    return out


def _toml_value(v: Any) -> str:
    """A parsed TOML value written back as TOML (tables inline)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=True)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {_toml_value(x)}" for k, x in v.items()) + "}"
    return v.isoformat() if hasattr(v, "isoformat") else json.dumps(str(v))


def _reach_text(doc: dict[str, Any]) -> str:
    """The reach spec's part of a design spec as TOML text (for :func:`~qpucm.reach.loads_spec`)."""
    return "".join(f"{json.dumps(k)} = {_toml_value(v)}\n" for k, v in doc.items())


def loads_design(text: str, source: str = "<string>", max_cases: int = MAX_CELLS) -> DesignSpec:
    """A :class:`DesignSpec` from TOML text (see the module docstring); relative files are found next
    to ``source``. Everything is checked before any tool is evaluated; every error names its field."""
    doc = parse_toml(text, source)
    if "family" not in doc:
        raise ScenarioFileError(source, "family", "a [family] table (required): kind = 'curved' or 'spline'", "nothing")
    family = _family(source, doc.pop("family"))
    options = _design(source, doc.pop("design", {}))
    if not ({"scenario", "base", "tool"} & set(doc)):  # the setup's tool is replaced: any member will do
        x = family.reference()
        if isinstance(family, CurvedFamily):
            doc["tool"] = {"kind": "curved", "radius_mm": x[0] / MM, "arc_length_mm": x[1] / MM}
        else:
            doc["tool"] = {"kind": "spline", "points_mm": (family.control_points(x) / MM).tolist()}
    reach = loads_spec(_reach_text(doc), source, max_cases)
    try:
        return DesignSpec(reach, family, source=source, **options)
    except InvalidArgumentError as e:
        raise ScenarioFileError(source, _FIELDS.get(e.argument, e.argument), e.expected, e.value) from None


def load_design(path: str | os.PathLike[str], max_cases: int = MAX_CELLS) -> DesignSpec:
    """The :class:`DesignSpec` of a TOML file (see the module docstring)."""
    return loads_design(read_text(path), os.fspath(path), max_cases)
