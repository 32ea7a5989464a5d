"""Tables of a scenario's metrics beside the paper's figures (plain text or Markdown)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from .sim import Result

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
