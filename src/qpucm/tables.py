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

from . import scenarios
from .errors import InvalidArgumentError
from .geometry import CurvedTool
from .hierarchy.backend import BackendName
from .sim import Result, simulate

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


#: The Fig. 3 table's block in REPRODUCTION_PAGE, named after its scenario (the one whose paper source
#: is Fig. 3): the curved and the straight tool behind the organ, then ``ucm-vessel``, on both backends.
FIG3_BLOCK = "fig3-behind-obstacle"
#: The Fig. 3 table's backends, side by side: the guarantee (the damper), then the soft repulsion.
ANATOMY_BACKENDS: tuple[BackendName, ...] = ("hqp", "projection")
#: Per backend, the Fig. 3 table's columns: their headings.
ANATOMY_COLUMNS = ("outcome", "clearance min [mm]", "collision steps", "path error median [mm]", "UCM lateral max [mm]")


def anatomy_runs(robot: str | None = None) -> list[dict[str, Result]]:
    """The Fig. 3 table's runs, each scenario's by backend: ``fig3-behind-obstacle`` with the curved
    tool, then with the straight one, then ``ucm-vessel`` (on ``robot``, default none)."""
    cases = [
        scenarios.fig3_behind_obstacle("curved"),
        scenarios.fig3_behind_obstacle("straight"),
        scenarios.load("ucm-vessel"),
    ]
    return [{b: simulate(sc, backend=b, robot=robot) for b in ANATOMY_BACKENDS} for sc in cases]


def outcome_cell(result: Result) -> str:
    """How a run ended: "completed", or its outcome and where on the path, e.g. "stalled at 16.3 of 28 mm"."""
    if result.completed:
        return "completed"
    reached = 1e3 * float(result.trajectory.progress[-1]) if len(result.trajectory) else 0.0
    length = 1e3 * result.scenario.path.length
    return f"{result.metrics['outcome']} at {reached:.1f} of {length:.0f} mm"


def anatomy_cells(result: Result) -> list[str]:
    """The :data:`ANATOMY_COLUMNS` of one run (the incision error: the lateral error's max in UCM mode,
    the RCM angle's max [deg] in RCM mode)."""
    m = result.metrics
    incision = "ucm_lateral_mm.max" if result.scenario.mode == "ucm" else "rcm_angle_deg.max"
    return [
        outcome_cell(result),
        format_number(float(m["clearance_mm"]["min"])),
        str(int(m["collision_steps"])),
        format_number(metric(result, "pf_mm.median")),
        format_number(metric(result, incision)) + ("" if result.scenario.mode == "ucm" else " deg"),
    ]


def _tool_text(result: Result) -> str:
    tool, (base, tip) = result.scenario.tool, result.scenario.tool_body.diameters
    body = f"{1e3 * base:g} mm" if base == tip else f"{1e3 * base:g} -> {1e3 * tip:g} mm"
    if isinstance(tool, CurvedTool):
        return f"curved r {1e3 * tool.radius:g} mm, {1e3 * tool.length:g} mm, {body}"
    return f"{type(tool).__name__.removesuffix('Tool').lower()} {1e3 * tool.length:g} mm, {body}"


def anatomy_table(runs: Sequence[Mapping[str, Result]], markdown: bool = True) -> str:
    """One row per scenario (its runs by backend), :data:`ANATOMY_COLUMNS` per backend side by side."""
    if not runs:
        return ""
    backends = list(runs[0])
    header = ["scenario", "tool"]
    header += [f"{b}: {c}" if i == 0 else c for b in backends for i, c in enumerate(ANATOMY_COLUMNS)]
    body = []
    for by_backend in runs:
        first = next(iter(by_backend.values()))
        cells = [first.scenario.name, _tool_text(first)]
        for b in backends:
            cells += anatomy_cells(by_backend[b])
        body.append(cells)
    if markdown:
        lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        return "\n".join(lines + ["| " + " | ".join(cells) + " |" for cells in body])
    widths = [max(len(r[i]) for r in [header, *body]) for i in range(len(header))]
    line = "  ".join(f"{{:<{w}}}" for w in widths)
    return "\n".join(line.format(*r) for r in [header, *body])


def fig3_block(runs: Sequence[Mapping[str, Result]] | None = None) -> str:
    """The Fig. 3 block of REPRODUCTION_PAGE: a heading and :func:`anatomy_table` (of :func:`anatomy_runs`)."""
    runs = anatomy_runs() if runs is None else runs
    heading = f"**{FIG3_BLOCK}** — Fig. 3 (a drawing: the comparison, no figures), and `ucm-vessel`"
    if runs:
        sc = next(iter(runs[0].values())).scenario
        heading += f"; kinematic simulation, UCM, d_cri {1e3 * sc.d_cri:g} mm, d_safety {1e3 * sc.d_safety:g} mm"
    return heading + "\n\n" + anatomy_table(runs, markdown=True)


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
