"""Exceptions raised by qpucm.

Every error derives from :class:`QpucmError`. An invalid argument is also a
:class:`ValueError`, so ``except ValueError`` works as users expect.
"""

from __future__ import annotations


class QpucmError(Exception):
    """Root of every exception raised by qpucm."""


class InvalidArgumentError(QpucmError, ValueError):
    """An argument is out of its documented range.

    Attributes:
        argument: name of the offending argument (as the caller spelled it).
        expected: human-readable description of the accepted values.
        value: the value that was received.
    """

    def __init__(self, argument: str, expected: str, value: object) -> None:
        self.argument = argument
        self.expected = expected
        self.value = value
        super().__init__(f"{argument}: expected {expected}, got {value!r}")


class UnknownNameError(InvalidArgumentError):
    """A string option (backend, solver, scenario, ...) names nothing known."""

    def __init__(self, argument: str, value: object, valid: list[str]) -> None:
        self.valid = list(valid)
        super().__init__(argument, "one of " + ", ".join(repr(v) for v in valid), value)
