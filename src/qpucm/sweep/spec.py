"""Sweep specs: a parameter study written in TOML, validated like scenario files.

::

    scenario = "paper-rcm-helix"          # a built-in name, or a scenario file (relative to this file)
    backends = ["projection", "hqp:daqp"] # default ["projection"]; entries as `qpucm compare --backends`
    robots = ["none"]                     # default ["none"]; "none", "hexapod", "panda"
    replicates = 1                        # optional: runs of each parameter point, each with its own seed
    [grid]                                # optional: full factorial over Scenario fields (SI units)
    lam = [0.1, 1.0, 10.0]
    v_tis = [0.001, 0.002]
    [random]                              # optional Monte Carlo block: n draws, uniform in [low, high)
    n = 200
    seed = 0
    beta = { low = -8.0, high = -2.0 }
    lam = { low = 0.1, high = 10.0, log = true }   # log-uniform

The cases are the product backends x robots x grid points x random draws x replicates, counted
before anything is expanded: more than :data:`MAX_CASES` (10^6) is refused (``max_cases`` raises
the limit; ``qpucm sweep --max-cases``). Grid fields
are the numeric Scenario fields (SI, as in :class:`~qpucm.Scenario`) and ``mode``, ``ucm_weight``;
random fields are the numeric ones. Every case's Scenario is built while loading, so a value
out of its range (:data:`qpucm.scenario.LIMITS`, e.g. ``dt`` in [1e-5, 1] s) fails here, naming
the field and the case. Every error is a
:class:`~qpucm.scenario_file.ScenarioFileError` (one line: ``<file>: <field>: expected ..., got ...``).
"""

from __future__ import annotations

import math
import os
import pathlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

from .. import scenarios
from .._validate import power_text
from ..backend_options import backend_label, parse_backend
from ..errors import InvalidArgumentError
from ..robots import ROBOTS
from ..scenario_file import NUMERIC_FIELDS, ScenarioFileError, TomlTable, is_number, parse_toml, read_text

__all__ = ["GRID_FIELDS", "MAX_CASES", "RANDOM_FIELDS", "RandomBlock", "Range", "SweepSpec", "load_spec", "loads_spec"]

#: Most cases a sweep may have unless told otherwise (``max_cases``, ``qpucm sweep --max-cases``).
MAX_CASES = 10**6

#: Scenario fields a sweep may vary at random (numbers, SI units).
RANDOM_FIELDS: tuple[str, ...] = tuple(sorted(NUMERIC_FIELDS))
#: Scenario fields a grid may vary: the numeric ones and two string choices.
GRID_FIELDS: tuple[str, ...] = (*RANDOM_FIELDS, "mode", "ucm_weight")
STRING_FIELDS = ("mode", "ucm_weight")
_TOP = ("scenario", "backends", "robots", "replicates", "grid", "random")


@dataclass(frozen=True)
class Range:
    """A random field's range: uniform in ``[low, high)``, or log-uniform if ``log`` (then ``low > 0``)."""

    low: float
    high: float
    log: bool = False

    def at(self, u: float) -> float:
        """The value at quantile ``u`` in [0, 1)."""
        if self.log:
            return math.exp(math.log(self.low) + u * (math.log(self.high) - math.log(self.low)))
        return self.low + u * (self.high - self.low)


@dataclass(frozen=True)
class RandomBlock:
    """``n`` Monte Carlo draws of ``ranges`` (field -> :class:`Range`) from ``seed``."""

    n: int
    seed: int
    ranges: dict[str, Range]


@dataclass(frozen=True)
class SweepSpec:
    """A parameter study.

    Attributes:
        scenario: a built-in scenario name, or the absolute path of a scenario file.
        backends: canonical backend labels (``projection:exact``, ``hqp:daqp``, ...).
        robots: ``"none"``, ``"hexapod"`` or ``"panda"``.
        grid: field -> the values of the full factorial (in the spec's order).
        random: the Monte Carlo block, or None.
        replicates: runs of each parameter point (they differ only by their seed).
        source: where the spec came from (for messages).
        max_cases: the most cases :func:`~qpucm.sweep.expand` expands.
    """

    scenario: str
    backends: tuple[str, ...] = ("projection:exact",)
    robots: tuple[str, ...] = ("none",)
    grid: dict[str, tuple[Any, ...]] = field(default_factory=dict)
    random: RandomBlock | None = None
    replicates: int = 1
    source: str = "<string>"
    max_cases: int = MAX_CASES

    @property
    def parameters(self) -> tuple[str, ...]:
        """The swept Scenario fields: the grid's, then the random block's."""
        return (*self.grid, *(self.random.ranges if self.random else ()))

    def factors(self) -> Iterator[tuple[str, int]]:
        """``(spec key, count)`` of each factor of the number of cases."""
        yield "backends", len(self.backends)
        yield "robots", len(self.robots)
        yield "grid", math.prod(len(v) for v in self.grid.values())
        yield "random.n", self.random.n if self.random else 1
        yield "replicates", self.replicates

    @property
    def cases(self) -> int:
        """How many cases the spec has (counted, not expanded)."""
        return math.prod(n for _, n in self.factors())

    def check_size(self) -> None:
        """A :class:`~qpucm.scenario_file.ScenarioFileError` if the spec has more than ``max_cases``
        cases, naming its largest factor."""
        if self.cases <= self.max_cases:
            return
        factors = list(self.factors())
        largest = max(factors, key=lambda f: f[1])[0]
        product = " x ".join(f"{n} ({key})" for key, n in factors)
        limit = f"at most {power_text(self.max_cases)} cases (qpucm sweep --max-cases N raises the limit)"
        raise ScenarioFileError(self.source, largest, f"{limit}, not {product} cases", self.cases)


def _strings(t: TomlTable, key: str, default: tuple[str, ...]) -> list[str]:
    v = t.get(key, list(default))
    if not (isinstance(v, list) and v and all(isinstance(x, str) for x in v)):
        raise t.fail(key, "a non-empty array of strings")
    if len(set(v)) != len(v):
        raise t.fail(key, "distinct entries")
    return v


def scenario_field(t: TomlTable, folder: pathlib.Path) -> str:
    v = t.string("scenario")
    if v.endswith(".toml") or (folder / v).is_file():
        path = (folder / v).resolve()
        if not path.is_file():
            raise t.fail("scenario", f"a built-in scenario ({', '.join(scenarios.names())}) or an existing file")
        return str(path)
    if v not in scenarios.names():
        raise t.fail("scenario", f"a built-in scenario ({', '.join(scenarios.names())}) or a .toml file")
    return v


def _grid_value(g: TomlTable, name: str, x: object) -> Any:
    if name in STRING_FIELDS:
        if not isinstance(x, str):
            raise g.fail(name, "an array of strings")
        return x
    if not is_number(x):
        raise g.fail(name, "an array of finite numbers (SI units)")
    return float(x)  # type: ignore[arg-type]


def _grid(file: str, data: object) -> dict[str, tuple[Any, ...]]:
    g = TomlTable(file, "grid", data)
    g.check(GRID_FIELDS, "a Scenario field")
    grid: dict[str, tuple[Any, ...]] = {}
    for name, values in g.data.items():
        if not (isinstance(values, list) and values):
            raise g.fail(name, "a non-empty array of values")
        vals = tuple(_grid_value(g, name, x) for x in values)
        if len(set(vals)) != len(vals):
            raise g.fail(name, "distinct values")
        grid[name] = vals
    return grid


def _range(r: TomlTable, name: str) -> Range:
    t = TomlTable(r.file, r.at(name), r.data[name], ("low", "high", "log"))
    low, high = t.number("low"), t.number("high")
    log = t.get("log", False)
    if not isinstance(log, bool):
        raise t.fail("log", "true or false")
    if not low < high:
        raise ScenarioFileError(r.file, t.at("high"), f"a number > low = {low:g}", high)
    if log and low <= 0:
        raise t.fail("low", "a number > 0 with log = true")
    return Range(low, high, log)


def _random(file: str, data: object, grid: dict[str, tuple[Any, ...]]) -> RandomBlock:
    r = TomlTable(file, "random", data)
    r.check(("n", "seed", *RANDOM_FIELDS), "n, seed or a numeric Scenario field")
    n, seed = r.get("n"), r.get("seed", 0)
    if not (isinstance(n, int) and not isinstance(n, bool) and n >= 1):
        raise r.fail("n", "an integer >= 1")
    if not (isinstance(seed, int) and not isinstance(seed, bool) and seed >= 0):
        raise r.fail("seed", "an integer >= 0")
    ranges = {name: _range(r, name) for name in r.data if name not in ("n", "seed")}
    if not ranges:
        raise r.fail("n", "at least one field to draw beside n and seed, e.g. beta = { low = -8.0, high = -2.0 }")
    for name in ranges:
        if name in grid:
            raise ScenarioFileError(file, f"random.{name}", "a field not also in [grid]", name)
    return RandomBlock(n, seed, ranges)


def loads_spec(text: str, source: str = "<string>", max_cases: int = MAX_CASES) -> SweepSpec:
    """A :class:`SweepSpec` from TOML text; a relative scenario file is found next to ``source``.

    The cases are counted (at most ``max_cases``), then every value is checked as its case's
    Scenario would check it, so an invalid value fails here, before any case runs.
    """
    if isinstance(max_cases, bool) or not isinstance(max_cases, int) or max_cases < 1:
        raise InvalidArgumentError("--max-cases", "an integer >= 1", max_cases)
    doc = parse_toml(text, source)
    t = TomlTable(source, "", doc)
    t.check(_TOP, "a known key")
    folder = pathlib.Path(source).parent if not source.startswith("<") else pathlib.Path.cwd()
    scenario = scenario_field(t, folder)
    backends = []
    for item in _strings(t, "backends", ("projection",)):
        try:
            backends.append(backend_label(parse_backend(item, "backends")))
        except InvalidArgumentError as e:
            raise ScenarioFileError(source, "backends", e.expected, item) from None
    if len(set(backends)) != len(backends):
        raise t.fail("backends", "distinct backends (projection is projection:exact)")
    robots = _strings(t, "robots", ("none",))
    for robot in robots:
        if robot not in ("none", *ROBOTS):
            raise ScenarioFileError(source, "robots", "entries " + ", ".join(("none", *ROBOTS)), robot)
    replicates = t.get("replicates", 1)
    if not (isinstance(replicates, int) and not isinstance(replicates, bool) and replicates >= 1):
        raise t.fail("replicates", "an integer >= 1")
    grid = _grid(source, doc.get("grid", {}))
    random = _random(source, doc["random"], grid) if "random" in doc else None
    spec = SweepSpec(scenario, tuple(backends), tuple(robots), grid, random, replicates, source, max_cases)
    spec.check_size()
    from .cases import check_cases  # cases imports this module

    check_cases(spec)
    return spec


def load_spec(path: str | os.PathLike[str], max_cases: int = MAX_CASES) -> SweepSpec:
    """The :class:`SweepSpec` of a TOML file (see the module docstring)."""
    return loads_spec(read_text(path), os.fspath(path), max_cases)
