"""Tables of a scenario's metrics beside the paper's figures (plain text or Markdown), and the
generated blocks of the docs pages that ``qpucm tables --write`` replaces.

A generated block sits between two marker comments in a Markdown page::

    <!-- qpucm tables: NAME -->
    ...the generated text...
    <!-- /qpucm tables: NAME -->

:func:`replace_blocks` swaps the text between the markers and leaves the rest of the page alone.
"""

from __future__ import annotations

import math
import os
import pathlib
import re
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from .errors import InvalidArgumentError
from .sim import Result

#: The docs page (relative to the docs folder) holding each kind of generated block:
#: one block per paper scenario (named after it), and the backend/robot matrix ("matrix").
REPRODUCTION_PAGE = "reproduction.md"
MATRIX_PAGE = "backends-and-robots.md"
MATRIX_BLOCK = "matrix"
#: The robots of the backend/robot matrix (besides none): the paper's, the Panda, and two of the
#: example-robot-data arms (a 6-DoF UR5 and Kinova); every other arm runs the same way
#: (``qpucm run --robot NAME``), left out of the matrix only to keep its regeneration short.
MATRIX_ROBOTS = ("hexapod", "panda", "ur5", "kinova")

#: The metric columns shown for each mode, as "metric.statistic" keys of Result.metrics.
COLUMNS = {
    "rcm": (
        "rcm_angle_deg.median",
        "rcm_angle_deg.mean",
        "rcm_angle_deg.std",
        "pf_mm.median",
        "pf_mm.mean",
        "pf_mm.std",
    ),
    "ucm": (
        "ucm_lateral_mm.median",
        "ucm_lateral_mm.mean",
        "ucm_lateral_mm.std",
        "ucm_lateral_mm.max",
        "pf_mm.median",
        "pf_mm.mean",
        "pf_mm.std",
    ),
}


def metric(result: Result, key: str) -> float:
    """``result.metrics`` looked up by a dotted key such as ``"pf_mm.median"``."""
    name, stat = key.split(".")
    return float(result.metrics[name][stat])


@dataclass(frozen=True)
class Row:
    """One line of a comparison table: a label, our run, and the paper's figures (may be empty)."""

    label: str
    result: Result
    paper: dict[str, float]


def rows_for(results: Sequence[Result], parameter: str = "") -> list[Row]:
    """Rows pairing each result with the paper's figures for its variant, if the paper has them."""
    rows = []
    for r in results:
        figures = r.scenario.paper
        paper: dict[str, float] = {}
        how = r.projector if r.backend == "projection" else f"hqp:{r.solver}"
        how += f", {r.robot.name}" if r.robot is not None else ""
        label = f"{r.scenario.name} [{how}]"
        if figures is not None:
            if figures.parameter:
                value = float(getattr(r.scenario, figures.parameter))
                paper = figures.by_variant.get(value, {})
                label = f"{figures.parameter}={value:g} [{how}]"
            else:
                paper = figures.values
        rows.append(Row(label, r, paper))
    return rows


def format_number(x: float) -> str:
    """A number for a table: 3 significant digits, '-' for NaN."""
    if math.isnan(x):
        return "-"
    if x == 0.0:
        return "0"
    return f"{x:.3g}" if abs(x) >= 1e-3 else f"{x:.1e}"


def table(rows: Sequence[Row], markdown: bool = False) -> str:
    """A table with, per metric, our value and the paper's ("ours / paper")."""
    if not rows:
        return ""
    cols = COLUMNS[rows[0].result.scenario.mode]
    header = ["run", *cols, "done"]
    body = []
    for row in rows:
        cells = [row.label]
        for key in cols:
            ours = format_number(metric(row.result, key))
            cells.append(f"{ours} / {format_number(row.paper[key])}" if key in row.paper else ours)
        cells.append("yes" if row.result.completed else "no")
        body.append(cells)
    if markdown:
        lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        lines += ["| " + " | ".join(cells) + " |" for cells in body]
        return "\n".join(lines)
    widths = [max(len(r[i]) for r in [header, *body]) for i in range(len(header))]
    line = "  ".join(f"{{:<{w}}}" for w in widths)
    return "\n".join(line.format(*r) for r in [header, *body])


def _markers(name: str) -> tuple[str, str]:
    return f"<!-- qpucm tables: {name} -->", f"<!-- /qpucm tables: {name} -->"


def _lines(text: str, line: str) -> list[re.Match[str]]:
    """Where ``line`` occurs in ``text`` as a whole line (a marker quoted inside prose does not count)."""
    return list(re.finditer(rf"^{re.escape(line)}[ \t]*$", text, flags=re.M))


def block_names(text: str) -> list[str]:
    """The names of the generated blocks of a page, in order (from their opening markers)."""
    return re.findall(r"^<!-- qpucm tables: (.+?) -->[ \t]*$", text, flags=re.M)


def replace_blocks(text: str, blocks: Mapping[str, str], source: str = "page") -> str:
    """``text`` with the content between the markers of each block in ``blocks`` replaced.

    Each marker is a line of its own; each block's two markers must occur exactly once, the
    opening one first. The new content is written on its own lines between them. Raises
    InvalidArgumentError (naming ``source`` and the markers) otherwise.
    """
    for name, content in blocks.items():
        start, end = _markers(name)
        starts, ends = _lines(text, start), _lines(text, end)
        if len(starts) != 1 or len(ends) != 1:
            raise InvalidArgumentError(
                source, f"the lines '{start}' and '{end}' once each", f"{len(starts)} and {len(ends)}"
            )
        i, j = starts[0].end(), ends[0].start()
        if j < i:
            raise InvalidArgumentError(source, f"'{start}' before '{end}'", "the closing marker first")
        text = text[:i] + "\n" + content.strip("\n") + "\n" + text[j:]
    return text


def check_pages(docs: pathlib.Path, pages: Mapping[str, Sequence[str]]) -> None:
    """Raise InvalidArgumentError unless every page exists under ``docs`` with every named block."""
    for page, names in pages.items():
        path = docs / page
        if not path.is_file():
            raise InvalidArgumentError("--docs", f"a folder holding {page} (the repository's docs/)", str(docs))
        replace_blocks(path.read_text(encoding="utf-8"), {n: "" for n in names}, source=str(path))


def write_blocks(path: pathlib.Path, blocks: Mapping[str, str]) -> None:
    """Replace ``blocks`` in the page ``path`` (atomically: a temporary file, then ``os.replace``)."""
    text = replace_blocks(path.read_text(encoding="utf-8"), blocks, source=str(path))
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    with os.fdopen(fd, "w", encoding="utf-8", newline="") as f:
        f.write(text)
    os.chmod(tmp, path.stat().st_mode)
    os.replace(tmp, path)
