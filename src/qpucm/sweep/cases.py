"""The cases of a sweep: one run each, named by a content hash that is stable over runs and machines.

A case's key hashes a canonical JSON of what defines its result: the scenario's identity (a
built-in name, or a scenario file's name and the SHA-256 of its text), the backend label, the
robot, the parameter values and the replicate index. The same case in another sweep, on another
machine, has the same key, so its record is found and reused. Its seed is drawn from the key.

Random draws are counter-based (SHA-256 of the block's seed, the draw and the field), not a
stateful generator, so they do not depend on the numpy version or on the order of fields.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import pathlib
from dataclasses import dataclass
from typing import Any

from .._validate import choice, power_text
from ..backend_options import parse_backend
from ..errors import InvalidArgumentError
from ..scenario import LIMITS, Scenario, check_field, check_relations
from ..scenario_file import ScenarioFileError, load_any
from .spec import STRING_FIELDS, RandomBlock, SweepSpec

__all__ = ["Case", "case_key", "check_cases", "expand", "load_base", "parameter_points", "scenario_identity"]

KEY_LENGTH = 16  # hex digits of the SHA-256 kept as a case's key (64 bits)
# the fields that Scenario checks together (check_relations), the others are checked one by one
_RELATED = ("d_min", "d_max", "d_cri", "dt", "duration")


@dataclass(frozen=True)
class Case:
    """One simulation of a sweep.

    Attributes:
        key: content hash (16 hex digits); the record's file name.
        seed: the case's own seed (32 bits), from the key; passed to the run's randomness.
        scenario: the scenario's identity (see :func:`scenario_identity`).
        backend: backend label (``projection:exact``, ``hqp:daqp``, ...).
        robot: ``"none"``, ``"hexapod"`` or ``"panda"``.
        params: Scenario field -> value (SI units), the grid's and the random draw's.
        replicate: index of the run among the point's replicates.
    """

    key: str
    seed: int
    scenario: str
    backend: str
    robot: str
    params: dict[str, Any]
    replicate: int = 0

    def simulate_options(self) -> dict[str, Any]:
        """Keyword arguments of :func:`qpucm.simulate` for this case's backend and robot."""
        return {**parse_backend(self.backend, "backend"), "robot": None if self.robot == "none" else self.robot}

    def identity(self) -> dict[str, Any]:
        """What the key hashes."""
        return {
            "scenario": self.scenario,
            "backend": self.backend,
            "robot": self.robot,
            "params": self.params,
            "replicate": self.replicate,
        }


def _canonical(obj: Any) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), ensure_ascii=True, allow_nan=False)


def case_key(identity: dict[str, Any]) -> tuple[str, int]:
    """(key, seed) of a case identity: the first 16 hex digits of the SHA-256 of its canonical JSON,
    and a 32-bit seed from the next 8."""
    digest = hashlib.sha256(_canonical(identity).encode()).hexdigest()
    return digest[:KEY_LENGTH], int(digest[KEY_LENGTH : KEY_LENGTH + 8], 16)


def scenario_identity(scenario: str) -> str:
    """A built-in name as it is; a file as ``file:<stem>:<sha256 of its text, 16 digits>``."""
    path = pathlib.Path(scenario)
    if not path.is_file():
        return scenario
    return f"file:{path.stem}:{hashlib.sha256(path.read_bytes()).hexdigest()[:KEY_LENGTH]}"


def _uniform(seed: int, draw: int, name: str) -> float:
    """A number in [0, 1) from (seed, draw, field): the first 53 bits of a SHA-256."""
    digest = hashlib.sha256(f"{seed}/{draw}/{name}".encode()).digest()
    return (int.from_bytes(digest[:8], "big") >> 11) / float(1 << 53)


def _draws(block: RandomBlock | None) -> list[dict[str, float]]:
    if block is None:
        return [{}]
    return [{name: r.at(_uniform(block.seed, i, name)) for name, r in block.ranges.items()} for i in range(block.n)]


def parameter_points(spec: SweepSpec) -> list[dict[str, Any]]:
    """Every parameter point: the grid's full factorial (last field fastest) times the random draws."""
    names = list(spec.grid)
    grid = [dict(zip(names, values, strict=True)) for values in itertools.product(*spec.grid.values())]
    return [{**g, **d} for g in grid for d in _draws(spec.random)]


def expand(spec: SweepSpec) -> list[Case]:
    """The cases of ``spec``, in the order backends, robots, parameter points, replicates; at most
    ``spec.max_cases`` (counted first)."""
    if spec.cases > spec.max_cases:
        expected = f"at most {power_text(spec.max_cases)} cases to expand (raise the spec's max_cases)"
        raise InvalidArgumentError("--max-cases", expected, spec.cases)
    scenario = scenario_identity(spec.scenario)
    cases = []
    for backend, robot, params, r in itertools.product(
        spec.backends, spec.robots, parameter_points(spec), range(spec.replicates)
    ):
        c = Case("", 0, scenario, backend, robot, params, r)
        key, seed = case_key(c.identity())
        cases.append(Case(key, seed, scenario, backend, robot, params, r))
    return cases


def load_base(spec: SweepSpec) -> Scenario:
    """The sweep's base scenario (a built-in or the file's)."""
    return load_any(spec.scenario)[0]


def _show_case(params: dict[str, Any]) -> str:
    return ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in params.items())


def _check_value(name: str, value: Any) -> None:
    """A grid value as the Scenario checks its field on its own."""
    if name in STRING_FIELDS:
        choice(name, value, ("rcm", "ucm") if name == "mode" else ("smooth", "paper"))
    else:
        check_field(name, value)


def check_cases(spec: SweepSpec) -> None:
    """Check every parameter point as its Scenario would; the first invalid one is a ScenarioFileError
    naming the field (``grid.lam``, ``random.beta``, or the Scenario field that it conflicts with) and the case.

    Each grid value is checked alone (its sign, range or choice) and the related fields
    (``d_min < d_max <= d_cri``, ``duration / dt``) over their own product, so that a large sweep
    is checked in a time of the order of its number of distinct values.
    """
    base = load_base(spec)
    for name, r in (spec.random.ranges if spec.random else {}).items():
        for end in ("low", "high"):
            try:
                base.replace(**{name: getattr(r, end)})
            except InvalidArgumentError as e:
                expected = f"a range whose ends are valid values of {name}: {e.expected}"
                raise ScenarioFileError(spec.source, f"random.{name}.{end}", expected, e.value) from None
    draws = _draws(spec.random)
    first = {name: values[0] for name, values in spec.grid.items()} | draws[0]

    def fail(e: InvalidArgumentError, params: dict[str, Any]) -> ScenarioFileError:
        where = "grid." if e.argument in spec.grid else "random." if e.argument in params else ""
        case = {name: params.get(name, first[name]) for name in spec.parameters}
        expected = f"{e.expected} (in the case {_show_case(case)})"
        return ScenarioFileError(spec.source, where + e.argument, expected, e.value)

    for name, values in spec.grid.items():
        for v in values:
            try:
                _check_value(name, v)
            except InvalidArgumentError as e:
                raise fail(e, {name: v}) from None
    # a draw lies between the ends of its range, checked above; the relations are checked per draw
    grid = {name: spec.grid[name] for name in _RELATED if name in spec.grid}
    drawn = list({tuple((k, d[k]) for k in _RELATED if k in d): None for d in draws})
    if grid or drawn != [()]:
        for values in itertools.product(*grid.values()):
            for draw in drawn:
                params = dict(zip(grid, values, strict=True)) | dict(draw)
                try:
                    check_relations({f: params.get(f, getattr(base, f)) for f in LIMITS}, params)
                except InvalidArgumentError as e:
                    raise fail(e, params) from None
    try:  # the rest (a string choice Scenario checks itself), on the first case
        base.replace(**first)
    except InvalidArgumentError as e:
        raise fail(e, first) from None
