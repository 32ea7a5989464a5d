"""What runs on a worker: one case in, one record out. Never raises for a case's own error."""

from __future__ import annotations

import dataclasses
import functools
import importlib.metadata
import inspect
import os
import platform
import socket
import time
import traceback
from typing import Any, Protocol

from ..scenario import Scenario
from ..sim import simulate
from .cases import Case

__all__ = ["Recorded", "failed_record", "run_case", "versions"]

#: Distributions whose versions every record carries (qpucm, Pinocchio, the solvers, numpy).
PACKAGES = ("qpucm", "pin", "numpy", "scipy", "daqp", "proxsuite", "osqp", "quadprog", "qpsolvers")


@functools.cache
def versions() -> dict[str, str]:
    """Installed versions of :data:`PACKAGES` (``"-"`` if absent) and of Python."""
    out = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = "-"
    return out


class Recorded(Protocol):
    """What a record is made for: a :class:`~qpucm.sweep.Case`, or another engine's case (a reach
    map's point, :class:`~qpucm.reach.ReachCase`)."""

    @property
    def key(self) -> str: ...

    @property
    def seed(self) -> int: ...

    def identity(self) -> dict[str, Any]: ...


def _seeded(scenario: Scenario, seed: int) -> tuple[Scenario, dict[str, Any]]:
    """Hand the case's seed to whatever randomness the run has: a Scenario field ``seed``, or a
    ``seed`` argument of :func:`qpucm.simulate`. Today the scenarios are deterministic and neither exists."""
    if "seed" in {f.name for f in dataclasses.fields(scenario)}:
        return scenario.replace(seed=seed), {}
    if "seed" in inspect.signature(simulate).parameters:
        return scenario, {"seed": seed}
    return scenario, {}


def _record(case: Recorded, **fields: Any) -> dict[str, Any]:
    return {
        "key": case.key,
        "seed": case.seed,
        **case.identity(),
        **fields,
        "versions": versions(),
    }


def failed_record(case: Recorded, error: BaseException, seconds: float = 0.0, where: str = "") -> dict[str, Any]:
    """The record of a case that raised: ``status`` "failed", ``error`` ``"Type: message"``."""
    lines = traceback.format_exception(type(error), error, error.__traceback__)
    return _record(
        case,
        status="failed",
        error=f"{type(error).__name__}: {error}",
        traceback="".join(lines[-6:]),
        completed=False,
        metrics=None,
        run={"host": where or socket.gethostname(), "pid": os.getpid(), "seconds": seconds},
    )


def run_case(case: Case, base: Scenario) -> dict[str, Any]:
    """Simulate ``case`` (``base`` with the case's parameters) and return its record.

    ``status`` is "ok" when the simulation returned (``completed`` says whether it reached the
    path's end) and "failed" with ``error`` when it raised. ``run.seconds`` is the wall time [s].
    """
    t0 = time.perf_counter()
    try:
        scenario, extra = _seeded(base.replace(**case.params), case.seed)
        result = simulate(scenario, **case.simulate_options(), **extra)
    except Exception as e:
        return failed_record(case, e, time.perf_counter() - t0)
    run = {"host": socket.gethostname(), "pid": os.getpid(), "seconds": time.perf_counter() - t0}
    return _record(case, status="ok", error=None, completed=result.completed, metrics=result.metrics, run=run)
