"""A sweep's folder: one JSON record per case, written atomically, a manifest, and the gathered CSV table.

::

    DIR/sweep.json            the manifest: the spec, the swept parameters, the keys of its cases
    DIR/cases/<key>.json      one record per finished case (written to a temp file, then os.replace)
    DIR/results.csv           every record of the manifest's cases, one row each (rewritten at the end)
    DIR/.lock                 held (flock, POSIX) by the sweep running in DIR: one at a time

A record that exists is a finished case; a temp file (``.<key>.*.tmp``) left by a crash is
ignored, and removed when the sweep runs again; a record that does not parse is ignored. CSV
(stdlib) rather than Parquet: a sweep's table has thousands of rows, not millions, and it keeps
pandas and pyarrow out of the install.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import pathlib
import tempfile
from collections.abc import Iterable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any

from ..errors import InvalidArgumentError

__all__ = [
    "flatten",
    "locked",
    "read_manifest",
    "read_records",
    "record_path",
    "remove_temp_files",
    "write_atomic",
    "write_manifest",
    "write_table",
]

CASES = "cases"
MANIFEST = "sweep.json"
TABLE = "results.csv"
_FIRST = ("key", "seed", "scenario", "backend", "robot", "replicate")
_AFTER = ("status", "error", "completed")


def write_atomic(path: pathlib.Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temp file in the same folder and ``os.replace``:
    a reader sees the old file or the whole new one, never a part."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        pathlib.Path(tmp).unlink(missing_ok=True)
        raise


@contextmanager
def locked(out: pathlib.Path) -> Iterator[None]:
    """Hold ``DIR/.lock`` for the block: a second sweep in the same folder is refused (naming
    ``--out``) rather than racing the first. Advisory (``flock``); no lock where there is no fcntl."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover (Windows)
        yield
        return
    with open(out / ".lock", "a") as f:
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise InvalidArgumentError("--out", "a folder no other sweep is running in", str(out)) from None
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


def remove_temp_files(out: pathlib.Path) -> int:
    """Remove the temp files a crashed write left in ``out`` and ``out/cases`` (call it holding
    :func:`locked`: no other sweep writes there); how many."""
    stale = [*out.glob(".*.tmp"), *(out / CASES).glob(".*.tmp")]
    for path in stale:
        path.unlink(missing_ok=True)
    return len(stale)


def record_path(out: pathlib.Path, key: str) -> pathlib.Path:
    """Where the record of case ``key`` lives."""
    return out / CASES / f"{key}.json"


def write_record(out: pathlib.Path, record: dict[str, Any]) -> None:
    """Write one case's record atomically (NaN metrics are written as JSON ``NaN``)."""
    write_atomic(record_path(out, record["key"]), json.dumps(record, indent=1) + "\n")


def read_records(out: pathlib.Path, keys: Iterable[str] | None = None) -> dict[str, dict[str, Any]]:
    """The records in ``out`` (those of ``keys`` only, if given), by key; unreadable files are skipped."""
    folder = out / CASES
    paths = [record_path(out, k) for k in keys] if keys is not None else sorted(folder.glob("*.json"))
    records = {}
    for path in paths:
        try:
            record = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        if isinstance(record, dict) and record.get("key") == path.stem:
            records[path.stem] = record
    return records


def write_manifest(out: pathlib.Path, manifest: dict[str, Any]) -> None:
    """Write ``DIR/sweep.json`` (atomically); creates ``DIR/cases``."""
    (out / CASES).mkdir(parents=True, exist_ok=True)
    write_atomic(out / MANIFEST, json.dumps(manifest, indent=1) + "\n")


def read_manifest(out: pathlib.Path) -> dict[str, Any]:
    """``DIR/sweep.json``; a missing one is a :class:`FileNotFoundError`."""
    return dict(json.loads((out / MANIFEST).read_text(encoding="utf-8")))


def flatten(record: dict[str, Any]) -> dict[str, Any]:
    """A record as one table row: parameters by their field name, metrics as ``rcm_angle_deg.mean``,
    versions as ``version.pin``; the run's host and time as ``run.host``, ``run.seconds``."""
    row: dict[str, Any] = {k: record.get(k) for k in _FIRST}
    row |= record.get("params", {})
    row |= {k: record.get(k) for k in _AFTER}
    for name, value in (record.get("metrics") or {}).items():
        if isinstance(value, dict) and name != "status_counts":
            row |= {f"{name}.{stat}": v for stat, v in value.items()}
        elif name != "completed" and not isinstance(value, dict):
            row[name] = value
    row |= {f"run.{k}": v for k, v in record.get("run", {}).items()}
    row |= {f"version.{k}": v for k, v in record.get("versions", {}).items()}
    return row


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return "nan" if math.isnan(v) else repr(v)
    return str(v)


def write_table(out: pathlib.Path, records: Sequence[dict[str, Any]]) -> pathlib.Path:
    """Write ``DIR/results.csv``: one row per record, columns in first-seen order; floats exact (repr)."""
    rows = [flatten(r) for r in records]
    columns = list(dict.fromkeys(c for row in rows for c in row))
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(columns)
    writer.writerows([_cell(row.get(c)) for c in columns] for row in rows)
    path = out / TABLE
    write_atomic(path, buf.getvalue())
    return path
