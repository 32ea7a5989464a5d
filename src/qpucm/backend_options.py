"""Backend strings such as ``"projection:paper"`` or ``"hqp:daqp"``: parsed into :func:`~qpucm.simulate` options.

One entry is ``projection``, ``projection:PROJECTOR`` (``exact`` by default, or ``paper``), ``hqp`` or
``hqp:SOLVER`` (the HQP's default solver, one of :data:`~qpucm.hierarchy.SOLVERS`, or ``qpsolvers:NAME`` for a
solver qpsolvers finds installed, as in ``hqp:qpsolvers:clarabel``). Used by
``qpucm compare --backends`` and by sweep specs.
"""

from __future__ import annotations

from typing import Any

from .errors import InvalidArgumentError, UnknownNameError
from .hierarchy import PROJECTORS
from .hierarchy.hqp import check_solver

__all__ = ["backend_label", "parse_backend", "parse_backends"]

_EXPECTED = "entries projection[:paper] or hqp[:SOLVER]"


def parse_backend(item: str, argument: str = "--backends") -> dict[str, Any]:
    """One entry -> ``{"backend": ..., "projector": ...}`` or ``{"backend": "hqp", "solver": ...}``.

    An unknown backend, projector or solver is an :class:`~qpucm.InvalidArgumentError` naming ``argument``.
    """
    backend, _, option = item.strip().partition(":")
    if backend == "projection":
        if option and option not in PROJECTORS:
            raise InvalidArgumentError(argument, "projection:PROJECTOR with one of " + ", ".join(PROJECTORS), item)
        return {"backend": "projection", "projector": option or "exact"}
    if backend == "hqp":
        if option:
            try:
                check_solver(option)
            except UnknownNameError as e:
                raise InvalidArgumentError(argument, "hqp:SOLVER with one of " + ", ".join(e.valid), item) from None
        return {"backend": "hqp", "solver": option or None}
    raise InvalidArgumentError(argument, _EXPECTED, item)


def parse_backends(text: str, argument: str = "--backends") -> list[dict[str, Any]]:
    """``"projection,hqp:proxqp"`` -> simulate options, one per comma-separated entry."""
    out = [parse_backend(item, argument) for item in text.split(",") if item.strip()]
    if not out:
        raise InvalidArgumentError(argument, "at least one backend", text)
    return out


def backend_label(options: dict[str, Any]) -> str:
    """The canonical string of parsed options: ``projection:exact``, ``projection:paper``, ``hqp``, ``hqp:SOLVER``."""
    if options["backend"] == "projection":
        return f"projection:{options.get('projector') or 'exact'}"
    return "hqp" + (f":{options['solver']}" if options.get("solver") else "")
