"""A scenario's stack resolved for one run: the task objects of each phase key, checked up front.

The names of :attr:`Scenario.stack <qpucm.Scenario.stack>` are looked up among the user's tasks
and the built-ins (:data:`~qpucm.tasks.registry.BUILTIN_TASKS`); what the backend or the run cannot
do (a joint task without a robot, an inequality-only task for the projection backend, ...) is
refused here, before any step.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np

from ._array import Array
from .errors import InvalidArgumentError, UnknownNameError
from .hierarchy.backend import HierarchyBackend
from .scenario import Scenario
from .stack import PHASE_KEYS, PhaseKey
from .tasks import RCMTask, Task, UCMWallTask
from .tasks.registry import BUILTIN_TASKS

if TYPE_CHECKING:
    from .robots import Robot

#: The UCM regions: the phase keys where the UCM wall is a hard constraint in UCM mode.
UCM_KEYS: tuple[PhaseKey, ...] = ("free", "safe", "critical")
#: What the phase logic reads whether or not a stack solves it.
PHASE_TASKS = ("rcm", "approach", "path_following")


class RunStack:
    """The tasks of one run by name, and per phase key its levels and hard tasks (as task objects).

    Args:
        scenario: the run's scenario (its ``stack``, ``mode`` and the built-ins' parameters).
        backend: the backend that will solve the levels.
        robot, q_start: the placed robot and its start configuration (None without a robot).
        user: the user's own tasks by name (not a built-in name).
    """

    def __init__(
        self,
        scenario: Scenario,
        backend: HierarchyBackend,
        robot: Robot | None,
        q_start: Array | None,
        user: Mapping[str, Task] | None,
    ) -> None:
        sc = scenario
        self.tasks = _tasks(sc, robot, q_start, user)
        if not backend.solves_inequalities:  # an inequality-only task's equality form, where it has one
            for name, task in self.tasks.items():
                form = None if task.has_equality_rows else task.equality_form()
                if form is not None:
                    self.tasks[name] = form
        rcm = self.tasks["rcm"]
        assert isinstance(rcm, RCMTask)  # a built-in name: the user's tasks cannot take it
        for task in self.tasks.values():  # one incision evaluation per step for every task reading it
            if isinstance(task, (RCMTask, UCMWallTask)) and _same_incision(task, rcm):
                task.state = rcm.state
        on_robot = sc.stack.on_robot if robot is not None else ()
        #: phase key -> levels of tasks, highest priority first (with the ``on_robot`` levels on a robot)
        self.levels = {
            key: tuple(tuple(self.tasks[n] for n in lv) for lv in (*sc.stack[key], *on_robot)) for key in PHASE_KEYS
        }
        wall = ("ucm_wall",) if sc.mode == "ucm" else ()
        #: phase key -> hard tasks (the UCM wall in the UCM regions, then the stack's own)
        self.hard = {
            key: tuple(self.tasks[n] for n in (*(wall if key in UCM_KEYS else ()), *sc.stack.hard.get(key, ())))
            for key in PHASE_KEYS
        }
        #: phase key -> the names solved there, in priority order
        self.names = {key: tuple(t.name for level in levels for t in level) for key, levels in self.levels.items()}
        #: phase key -> the names of its hard tasks
        self.hard_names = {key: tuple(t.name for t in tasks) for key, tasks in self.hard.items()}
        self._check(backend, robot is not None, any(sc.stack.hard.values()))

    def _check(self, backend: HierarchyBackend, robot: bool, user_hard: bool) -> None:
        for key, levels in self.levels.items():
            for task in (t for level in levels for t in level):
                if task.space == "joint" and not robot:
                    raise InvalidArgumentError(
                        f"stack[{key!r}]",
                        f"twist tasks only without a robot ({task.name!r} is a joint task)",
                        task.name,
                    )
                if not task.has_equality_rows and not backend.solves_inequalities:
                    raise InvalidArgumentError(
                        f"stack[{key!r}]",
                        f"tasks with equality rows for the {backend.name} backend "
                        f"({task.name!r} has inequality rows only; use backend='hqp')",
                        task.name,
                    )
        if user_hard and not backend.enforces_hard_constraints:
            raise InvalidArgumentError(
                "stack.hard",
                f"no hard task with the {backend.name} backend (it enforces none; use 'hqp')",
                backend.name,
            )
        for key, tasks in self.hard.items():
            for task in tasks:
                if not task.has_inequality_rows:
                    raise InvalidArgumentError(f"stack.hard[{key!r}]", "inequality tasks", task.name)


def _tasks(
    sc: Scenario, robot: Robot | None, q_start: Array | None, user: Mapping[str, Task] | None
) -> dict[str, Task]:
    """The tasks the run needs by name: the user's, then the built-ins the stack or the phase logic names."""
    user = dict(user or {})
    for name, task in user.items():
        if name in BUILTIN_TASKS:
            raise InvalidArgumentError(
                "tasks", f"names other than the built-in ones ({', '.join(BUILTIN_TASKS)})", name
            )
        if not isinstance(task, Task):
            raise InvalidArgumentError(f"tasks[{name!r}]", "a qpucm.Task", task)
    needed = sc.stack.names() | set(PHASE_TASKS) | ({"ucm_wall"} if sc.mode == "ucm" else set())
    out: dict[str, Task] = {}
    for name in sorted(needed):
        if name in user:
            out[name] = user[name]
        elif name in BUILTIN_TASKS:
            out[name] = BUILTIN_TASKS[name](sc, robot, q_start)
        else:
            raise UnknownNameError("stack", name, sorted({*BUILTIN_TASKS, *user}))
    return out


def _same_incision(task: RCMTask | UCMWallTask, rcm: RCMTask) -> bool:
    return task.tool is rcm.tool and np.array_equal(task.incision.translation, rcm.incision.translation)
