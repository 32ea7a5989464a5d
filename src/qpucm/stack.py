"""Task stacks as data: which tasks are solved, in which priority order, in each phase.

A :class:`Stack` maps a phase key to an ordered tuple of levels, highest priority first;
a level is a tuple of task names solved at the same priority. The keys: "outside" (before
the incision), "inside" (RCM mode), and the UCM regions "free", "safe", "critical" (by
``||d_rcm||``, see :func:`~qpucm.phases.region_of`). The controller's phase logic picks
the key at each step; the stack says what is solved there.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from typing import Literal, Union

from .errors import InvalidArgumentError

PhaseKey = Literal["outside", "inside", "free", "safe", "critical"]
PHASE_KEYS: tuple[PhaseKey, ...] = ("outside", "inside", "free", "safe", "critical")

#: Levels, highest priority first; each level the names of the tasks solved at that priority.
Levels = tuple[tuple[str, ...], ...]
#: What a level may be written as: one name, or several.
LevelSpec = Union[str, "tuple[str, ...]", "list[str]"]


class Stack(Mapping[str, Levels]):
    """Levels of task names per phase key; keys not given are :data:`PAPER_STACK`'s.

    Args:
        levels: phase key -> levels (as the keyword arguments).
        hard: phase key -> names of inequality tasks made hard constraints there (above every
            level; enforced by the ``hqp`` backend, which the ``projection`` one cannot do).
        on_robot: levels appended to every phase's on a robot run (default ``(("no_spin",),)``:
            the redundancy the tasks leave in joint space is not resolved by spinning the tool).
        outside, inside, free, safe, critical: the levels of that key, e.g.
            ``inside=("rcm", "plane", "path_following")`` or ``inside=(("rcm",), ("a", "b"))``.

    Raises:
        InvalidArgumentError: an unknown key, a level that is not a name or a tuple of names.
    """

    def __init__(
        self,
        levels: Mapping[str, tuple[LevelSpec, ...] | tuple[tuple[str, ...], ...]] | None = None,
        *,
        hard: Mapping[str, tuple[str, ...]] | None = None,
        on_robot: tuple[LevelSpec, ...] = (("no_spin",),),
        **by_key: tuple[LevelSpec, ...],
    ) -> None:
        given = {**(levels or {}), **by_key}
        base: Mapping[str, Levels] = {} if _PAPER is None else _PAPER._levels
        self._levels: dict[str, Levels] = {key: base[key] for key in base}
        for key, value in given.items():
            self._levels[_key("stack", key)] = _levels(f"stack[{key!r}]", value)
        missing = [key for key in PHASE_KEYS if key not in self._levels]
        if missing:
            raise InvalidArgumentError("stack", f"levels for every phase key (missing: {', '.join(missing)})", given)
        self.hard: dict[str, tuple[str, ...]] = {}
        for key, names in (hard or {}).items():
            self.hard[_key("hard", key)] = _names(f"hard[{key!r}]", names)
        self.on_robot: Levels = _levels("on_robot", on_robot, allow_empty=True)

    def __getitem__(self, key: str) -> Levels:
        return self._levels[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._levels)

    def __len__(self) -> int:
        return len(self._levels)

    def names(self) -> set[str]:
        """Every task name the stack uses (levels, hard constraints and ``on_robot``)."""
        out = {name for levels in self._levels.values() for level in levels for name in level}
        out |= {name for names in self.hard.values() for name in names}
        return out | {name for level in self.on_robot for name in level}

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Stack):
            return NotImplemented
        return (self._levels, self.hard, self.on_robot) == (other._levels, other.hard, other.on_robot)

    def __hash__(self) -> int:
        return hash((tuple(sorted(self._levels.items())), tuple(sorted(self.hard.items())), self.on_robot))

    def __repr__(self) -> str:
        return f"Stack({self._levels!r}, hard={self.hard!r}, on_robot={self.on_robot!r})"


def _key(argument: str, key: object) -> str:
    if key not in PHASE_KEYS:
        raise InvalidArgumentError(argument, "a phase key: " + ", ".join(PHASE_KEYS), key)
    return str(key)


def _names(argument: str, value: object) -> tuple[str, ...]:
    names = (value,) if isinstance(value, str) else value
    if not isinstance(names, (tuple, list)) or not all(isinstance(n, str) and n for n in names):
        raise InvalidArgumentError(argument, "a task name or a tuple of task names", value)
    if len(set(names)) != len(names):
        raise InvalidArgumentError(argument, "names that appear once", value)
    return tuple(names)


def _levels(argument: str, value: object, allow_empty: bool = False) -> Levels:
    if isinstance(value, str) or not isinstance(value, (tuple, list)) or (not value and not allow_empty):
        raise InvalidArgumentError(argument, "a non-empty tuple of levels (a level: a name or a tuple of names)", value)
    levels = tuple(_names(f"{argument}[{i}]", level) for i, level in enumerate(value))
    names = [name for level in levels for name in level]
    if len(set(names)) != len(names):
        raise InvalidArgumentError(argument, "each task in one level only", value)
    return levels


_PAPER: Stack | None = None
#: Section 5.2's table (eqs 46-49): outside, the alignment then the approach of the tip to the
#: incision (eq 46); inside in RCM mode, the alignment then the path (eq 47); in the UCM free and
#: safe regions, the path then the weighted alignment (eq 48; its weight is 0 in the free region);
#: in the critical region, the alignment first (eq 49 with ``alpha_obs = 1``). On a robot,
#: ``no_spin`` last.
PAPER_STACK = Stack(
    outside=(("rcm",), ("approach",)),
    inside=(("rcm",), ("path_following",)),
    free=(("path_following",), ("ucm",)),
    safe=(("path_following",), ("ucm",)),
    critical=(("rcm",), ("path_following",)),
)
_PAPER = PAPER_STACK

#: The paper's stack with the ``clearance`` task above the path (and the approach): below the RCM
#: alignment where that comes first (outside, inside in RCM mode, the critical region), first in the
#: UCM free and safe regions. The default of a scenario with obstacles.
CLEARANCE_STACK = Stack(
    outside=(("rcm",), ("clearance",), ("approach",)),
    inside=(("rcm",), ("clearance",), ("path_following",)),
    free=(("clearance",), ("path_following",), ("ucm",)),
    safe=(("clearance",), ("path_following",), ("ucm",)),
    critical=(("rcm",), ("clearance",), ("path_following",)),
)
