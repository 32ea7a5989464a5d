"""One TOML table with typed, unit-aware getters, and the errors every file format of the project raises: the
file, the dotted key, what was expected and what was found (:class:`ScenarioFileError`). The scenario files, the
sweep, reach and tool-design specs read their tables with :class:`TomlTable`; :func:`parse_toml` and
:func:`read_text` read a file within the budgets (nesting depth, UTF-8)."""

from __future__ import annotations

import math
import os
import re
import sys
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path as FilePath
from typing import Any

import numpy as np

from .errors import InvalidArgumentError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = [
    "DEG",
    "MAX_NESTING",
    "MISSING",
    "MM",
    "RUNAWAY",
    "UNIT_SCALE",
    "ScenarioFileError",
    "TomlTable",
    "is_number",
    "parse_toml",
    "read_text",
]

MM, DEG = 1e-3, math.pi / 180.0  # a millimetre and a degree in SI units
#: A getter's default when a key is required (shown as "nothing" in an error).
MISSING: Any = type("_Missing", (), {"__repr__": lambda self: "nothing"})()
#: The unit suffixes of keys and their value in SI.
UNIT_SCALE = {"": 1.0, "_mm": MM, "_mm_s": MM, "_deg": DEG, "_deg_s": DEG}
#: Deepest nesting of arrays and inline tables in a TOML file (the parser recurses on each level).
MAX_NESTING = 32
# strings and comments, whose brackets do not nest (a multi-line one keeps its newlines)
_NOT_NESTING = re.compile(r'"""(?:\\.|[^\\])*?"""|\'\'\'.*?\'\'\'|"(?:\\.|[^"\\\n])*"|\'[^\'\n]*\'|#[^\n]*', re.S)
#: What a computation on a file's values may raise beyond InvalidArgumentError (a number too large, a structure
#: too deep or too big): reported as the table it came from.
RUNAWAY = (ArithmeticError, MemoryError, RecursionError)


def _show(value: object) -> str:
    """``repr(value)`` on one line, at most 80 characters."""
    s = " ".join(repr(value).split())
    return s if len(s) <= 80 else s[:77] + "..."


class ScenarioFileError(InvalidArgumentError):
    """A scenario file is invalid: ``file``, the dotted TOML ``field``, what was ``expected``."""

    def __init__(self, file: str, field: str, expected: str, value: object) -> None:
        super().__init__(field, expected, value)
        self.file, self.field = file, field
        self.args = (" ".join(f"{file}: {field}: expected {expected}, got {_show(value)}".split()),)


class TomlTable:
    """One TOML table (``field`` is its dotted name) with typed, unit-aware getters."""

    def __init__(self, file: str, field: str, data: object, keys: tuple[str, ...] | None = None) -> None:
        self.file, self.field = file, field
        if not isinstance(data, dict):
            raise ScenarioFileError(file, field, "a table", data)
        self.data: dict[str, Any] = data
        if keys is not None:
            self.check(keys)

    def check(self, keys: tuple[str, ...], what: str = "") -> None:
        """Every key is one of ``keys``."""
        for key in self.data:
            if key not in keys:
                what = what or f"a key of [{self.field}]"
                raise ScenarioFileError(self.file, self.at(key), f"{what}, one of {', '.join(keys)}", key)

    def at(self, key: str) -> str:
        return f"{self.field}.{key}" if self.field else key

    def fail(self, key: str, expected: str) -> ScenarioFileError:
        return ScenarioFileError(self.file, self.at(key), expected, self.data.get(key, MISSING))

    def get(self, key: str, default: Any = MISSING) -> Any:
        if key not in self.data and default is MISSING:
            raise self.fail(key, "a value (required)")
        return self.data.get(key, default)

    def choice(self, key: str, valid: tuple[str, ...], default: Any = MISSING) -> str:
        v = self.get(key, default)
        if v not in valid:
            raise self.fail(key, "one of " + ", ".join(repr(x) for x in valid))
        return str(v)

    def string(self, key: str, default: Any = MISSING) -> str:
        v = self.get(key, default)
        if not isinstance(v, str):
            raise self.fail(key, "a string")
        return v

    def number(self, key: str, default: Any = MISSING, sign: str = "") -> float:
        """A finite number; ``sign`` ">0", ">=0" or "<0" checks it (in the file's unit)."""
        v = self.get(key, default)
        if isinstance(v, int) and not isinstance(v, bool) and not is_number(v):
            raise self.fail(key, "a number within the range of a float (|x| < 1.8e308)")
        if not is_number(v):
            raise self.fail(key, "a number")
        if (sign == ">0" and v <= 0) or (sign == ">=0" and v < 0) or (sign == "<0" and v >= 0):
            raise self.fail(key, f"a number {sign[0]} 0" if sign != ">=0" else "a number >= 0")
        return float(v)

    def vector(self, key: str, default: Any = MISSING, scale: float = MM) -> np.ndarray:
        """Three numbers times ``scale``; ``default`` (already scaled) if the key is absent."""
        if key not in self.data and default is not MISSING:
            return np.array(default, dtype=float)
        v = self.get(key)
        if not (isinstance(v, list) and len(v) == 3 and all(is_number(x) for x in v)):
            raise self.fail(key, "an array of 3 numbers")
        return np.array(v, dtype=float) * scale

    def points(self, key: str) -> np.ndarray:
        v = self.get(key)
        ok = isinstance(v, list) and len(v) >= 2
        if not (ok and all(isinstance(p, list) and len(p) == 3 and all(map(is_number, p)) for p in v)):
            raise self.fail(key, "an array of at least 2 points [x, y, z]")
        return np.array(v, dtype=float) * MM

    @contextmanager
    def blame(self, rename: Mapping[str, str] | None = None) -> Iterator[None]:
        """Re-raise a constructor's InvalidArgumentError as the key of this table it came from
        (the argument's name, with a unit suffix, or its key in ``rename``)."""
        try:
            yield
        except ScenarioFileError:
            raise
        except RUNAWAY as e:
            expected = f"values small enough to compute with ({type(e).__name__}: {e})"
            raise ScenarioFileError(self.file, self.field, expected, self.data) from None
        except InvalidArgumentError as e:
            argument = (rename or {}).get(e.argument, e.argument)
            for key in (argument, *(argument + suffix for suffix in UNIT_SCALE)):
                if key in self.data:
                    si = key != argument and re.search(r"\d", e.expected)
                    expected = e.expected + (" (limits in SI: m, rad)" if si else "")
                    raise ScenarioFileError(self.file, self.at(key), expected, self.data[key]) from None
            raise ScenarioFileError(self.file, self.field or e.argument, e.expected, e.value) from None


def is_number(x: object) -> bool:
    """A finite int or float, not a bool (TOML's ``true`` is no number), nor an int beyond float."""
    if not isinstance(x, int | float) or isinstance(x, bool):
        return False
    try:
        return math.isfinite(x)
    except OverflowError:  # an int of hundreds of digits
        return False


def parse_toml(source_text: str, source: str = "<string>") -> dict[str, Any]:
    """TOML text as a dict; a syntax error is a :class:`ScenarioFileError` naming the line, and so
    are arrays or inline tables nested more than :data:`MAX_NESTING` deep."""
    depth, lines = 0, 1
    for token in re.finditer(r"[\[\]{}\n]", _NOT_NESTING.sub(lambda s: "\n" * s[0].count("\n"), source_text)):
        c = token[0]
        lines += c == "\n"
        depth += 1 if c in "[{" else -1 if c in "]}" else 0
        if depth > MAX_NESTING:
            line = source_text.splitlines()[lines - 1]
            expected = f"valid TOML with arrays and inline tables nested at most {MAX_NESTING} deep"
            raise ScenarioFileError(source, f"line {lines}", expected, line)
    try:
        return tomllib.loads(source_text)
    except RecursionError:  # nested deeper than the scan above saw
        raise ScenarioFileError(source, "file", "valid TOML nested less deep", "a RecursionError") from None
    except tomllib.TOMLDecodeError as e:
        m = re.search(r"^(.*) \(at line (\d+), column (\d+)\)$", str(e))
        if m is None:
            raise ScenarioFileError(source, "end of file", "valid TOML", str(e)) from None
        line = source_text.splitlines()[int(m[2]) - 1] if source_text.splitlines() else ""
        raise ScenarioFileError(source, f"line {m[2]}", f"valid TOML ({m[1]} at column {m[3]})", line) from None
    except ValueError as e:  # e.g. an integer of more than 4300 digits (Python's limit on int(str))
        raise ScenarioFileError(source, "file", f"valid TOML ({str(e).split(';')[0]})", "ValueError") from None


def read_text(path: str | os.PathLike[str]) -> str:
    """A file's UTF-8 text; an unreadable file is a :class:`ScenarioFileError`."""
    name = os.fspath(path)
    try:
        return FilePath(name).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise ScenarioFileError(name, "file", "a readable UTF-8 TOML file", type(e).__name__) from None
