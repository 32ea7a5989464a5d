"""A sweep's report: a summary table, each metric against each swept parameter, and heat maps.

Metrics are read from the records (``Result.metrics``, mm and deg as their names say). Figures
are drawn on Agg canvases as :mod:`qpucm.plots` does; one PNG per swept parameter
(``vs_<param>.png``, a panel per metric, a series per backend and robot: every case as a dot,
the mean over the other parameters as a line for grid parameters) and, for a two-parameter
grid, ``heatmap_<p1>_<p2>.png`` (the mean of each metric per grid cell, per backend and robot).
A parameter swept over a decade or more is drawn on a log axis; no axis uses offset notation.
An RCM sweep reports no ``ucm_lateral_mm``.
"""

from __future__ import annotations

import math
import pathlib
from collections import defaultdict
from collections.abc import Sequence
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.axis import Axis
from matplotlib.colors import LogNorm
from matplotlib.figure import Figure
from matplotlib.ticker import ScalarFormatter

from .. import scenarios
from ..errors import InvalidArgumentError, QpucmError
from ..metrics import MODE_METRICS, SUMMARISED
from ..plots import auto_scale, new_figure
from ..tables import format_number
from . import store

__all__ = ["METRICS", "Sweep", "heatmap", "load_sweep", "metric_vs_parameter", "summary", "write_report"]

#: The metrics reported, as "metric.statistic" keys; those with no finite non-zero value are left out.
METRICS = ("rcm_angle_deg.mean", "ucm_lateral_mm.max", "pf_mm.median", "pf_mm.max", "joint_limit_violation")
REPORT = "report"
_DECADE = 10.0  # a parameter whose positive values span this ratio or more is drawn on a log axis


class Sweep:
    """A sweep folder's manifest and the records of its cases (in the manifest's order)."""

    def __init__(self, manifest: dict[str, Any], records: list[dict[str, Any]]) -> None:
        self.manifest = manifest
        self.records = records
        # a one-value grid field only sets that field for every case: not a swept parameter
        varied = {p for p in manifest.get("grid", []) if len({repr(r["params"][p]) for r in records}) > 1}
        self.grid: list[str] = [p for p in manifest.get("grid", []) if p in varied]
        self.parameters: list[str] = self.grid + list(manifest.get("random", []))
        ok = [r for r in records if r.get("status") == "ok"]
        mode = _mode(manifest)
        foreign = set(SUMMARISED) - set(MODE_METRICS[mode]) if mode is not None else set()
        reported = [m for m in METRICS if m.split(".")[0] not in foreign]
        self.metrics = [m for m in reported if any(_finite_nonzero(value(r, m)) for r in ok)]

    def series(self) -> dict[str, list[dict[str, Any]]]:
        """The ok records by "backend, robot" label."""
        out: dict[str, list[dict[str, Any]]] = defaultdict(list)
        for r in self.records:
            if r.get("status") == "ok":
                out[_label(r)].append(r)
        return dict(out)


def _mode(manifest: dict[str, Any]) -> str | None:
    """The mode ("rcm" | "ucm") of the sweep's scenario, if it can be known (None if not)."""
    name = manifest.get("scenario")
    if name in scenarios.names():
        return scenarios.load(name).mode
    from .cases import load_base
    from .spec import load_spec

    try:  # a scenario file: through the spec, if it is still where it was
        return load_base(load_spec(manifest["spec"])).mode
    except (QpucmError, OSError, KeyError, TypeError):
        return None


def _plain(axis: Axis) -> None:
    """Tick labels as plain numbers: no offset (``+1e-3``) and no multiplier above the axis."""
    if axis.get_scale() == "linear":
        formatter = ScalarFormatter(useOffset=False)
        formatter.set_scientific(False)
        axis.set_major_formatter(formatter)


def _plain_axes(ax: Axes) -> None:
    _plain(ax.xaxis)
    _plain(ax.yaxis)


def _label(r: dict[str, Any]) -> str:
    return f"{r['backend']}, {r['robot']}" if r["robot"] != "none" else str(r["backend"])


def _finite_nonzero(x: float) -> bool:
    return math.isfinite(x) and x != 0.0


def value(record: dict[str, Any], key: str) -> float:
    """A metric of a record by its dotted key (NaN if absent)."""
    m: Any = record.get("metrics") or {}
    for part in key.split("."):
        m = m.get(part) if isinstance(m, dict) else None
    return float(m) if isinstance(m, int | float) else math.nan


def load_sweep(out: str | pathlib.Path) -> Sweep:
    """The :class:`Sweep` in folder ``out`` (written by ``qpucm sweep``)."""
    folder = pathlib.Path(out)
    try:
        manifest = store.read_manifest(folder)
    except (OSError, ValueError):
        raise InvalidArgumentError(
            "--report", "a folder written by 'qpucm sweep' (with sweep.json)", str(out)
        ) from None
    if manifest.get("kind", "sweep") != "sweep":  # another engine's folder: a reach map's (qpucm reach)
        expected = "a folder written by 'qpucm sweep' (with sweep.json)"
        raise InvalidArgumentError("--report", f"{expected}, not by 'qpucm {manifest['kind']}'", str(out))
    records = store.read_records(folder, manifest["cases"])
    return Sweep(manifest, [records[k] for k in manifest["cases"] if k in records])


def _mean(xs: Sequence[float]) -> float:
    finite = [x for x in xs if math.isfinite(x)]
    return float(np.mean(finite)) if finite else math.nan


def _cell(xs: Sequence[float]) -> str:
    finite = [x for x in xs if math.isfinite(x)]
    if len(finite) <= 1:
        return format_number(finite[0] if finite else math.nan)
    return f"{format_number(float(np.mean(finite)))} ± {format_number(float(np.std(finite)))}"


def summary(sweep: Sweep, markdown: bool = False) -> str:
    """One row per backend, robot and grid point: cases, failed, done (reached the path's end), and
    each metric's mean (± std over the random draws and replicates, if more than one)."""
    groups: dict[tuple[Any, ...], list[dict[str, Any]]] = defaultdict(list)
    for r in sweep.records:
        key = (r["backend"], r["robot"], *[r["params"][p] for p in sweep.grid])
        groups[key].append(r)
    header = ["backend", "robot", *sweep.grid, "cases", "failed", "done", *sweep.metrics]
    body = []
    for key, rs in groups.items():
        ok = [r for r in rs if r.get("status") == "ok"]
        cells = [str(key[0]), str(key[1]), *(f"{v:g}" if isinstance(v, float) else str(v) for v in key[2:])]
        cells += [str(len(rs)), str(len(rs) - len(ok)), str(sum(bool(r.get("completed")) for r in ok))]
        cells += [_cell([value(r, m) for r in ok]) for m in sweep.metrics]
        body.append(cells)
    if markdown:
        lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        return "\n".join(lines + ["| " + " | ".join(c) + " |" for c in body])
    widths = [max(len(row[i]) for row in [header, *body]) for i in range(len(header))]
    return "\n".join("  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)) for row in [header, *body])


def _log_axis(values: Sequence[float]) -> bool:
    pos = [v for v in values if math.isfinite(v) and v > 0]
    return len(pos) == len(values) and bool(pos) and max(pos) / min(pos) >= _DECADE


def metric_vs_parameter(sweep: Sweep, parameter: str) -> Figure:
    """Each metric against ``parameter``: a panel per metric, a colour per backend and robot."""
    metrics = sweep.metrics or ["pf_mm.median"]
    fig = new_figure((7.5, 2.2 * len(metrics) + 0.8))
    axes = fig.subplots(len(metrics), 1, sharex=True, squeeze=False)[:, 0]
    xs_all = [float(r["params"][parameter]) for r in sweep.records]
    for i, (label, rs) in enumerate(sweep.series().items()):
        x = np.array([float(r["params"][parameter]) for r in rs])
        for ax, m in zip(axes, metrics, strict=True):
            y = np.array([value(r, m) for r in rs])
            grid = parameter in sweep.grid
            ax.plot(x, y, "o", color=f"C{i}", ms=3 if grid else 2.5, alpha=0.35 if grid else 0.6, label=label)
            if grid:
                xv = sorted(set(x.tolist()))
                ax.plot(xv, [_mean(y[x == v].tolist()) for v in xv], "-", color=f"C{i}", lw=1.4)
    for ax, m in zip(axes, metrics, strict=True):
        ax.set_ylabel(m, fontsize=8)
        auto_scale(ax, [np.array([value(r, m) for r in sweep.records])])
        ax.grid(True, alpha=0.4)
    if _log_axis(xs_all):
        axes[-1].set_xscale("log")
    for ax in axes:
        _plain_axes(ax)
    axes[0].legend(fontsize=8, loc="best")
    axes[-1].set_xlabel(f"{parameter} (SI units)")
    kind = "grid: dots are cases, lines their mean" if parameter in sweep.grid else "random draws"
    fig.suptitle(f"{sweep.manifest.get('scenario', '')}: metrics against {parameter} ({kind})", fontsize=10)
    return fig


def heatmap(sweep: Sweep, p1: str, p2: str) -> Figure:
    """The mean of each metric over the cells of the ``p1`` x ``p2`` grid: a row per metric, a column
    per backend and robot. The colour scale is logarithmic where the values span > 2 decades."""
    series = sweep.series()
    metrics = sweep.metrics or ["pf_mm.median"]
    v1 = sorted({r["params"][p1] for r in sweep.records})
    v2 = sorted({r["params"][p2] for r in sweep.records})
    fig = new_figure((3.6 * len(series) + 1.0, 2.8 * len(metrics) + 0.6))
    axes = fig.subplots(len(metrics), len(series), squeeze=False)
    for j, (label, rs) in enumerate(series.items()):
        for i, m in enumerate(metrics):
            z = np.full((len(v2), len(v1)), np.nan)
            for a, x1 in enumerate(v1):
                for b, x2 in enumerate(v2):
                    z[b, a] = _mean([value(r, m) for r in rs if r["params"][p1] == x1 and r["params"][p2] == x2])
            ax = axes[i, j]
            finite = z[np.isfinite(z)]
            log = finite.size > 0 and finite.min() > 0 and finite.max() / finite.min() > 100.0
            img = ax.imshow(z, origin="lower", aspect="auto", cmap="viridis", norm=LogNorm() if log else None)
            bar = fig.colorbar(img, ax=ax, shrink=0.9)
            _plain(bar.ax.yaxis)
            for a in range(len(v1)):
                for b in range(len(v2)):
                    ax.text(a, b, format_number(z[b, a]), ha="center", va="center", fontsize=7, color="w")
            ax.set_xticks(range(len(v1)), [f"{v:g}" if isinstance(v, float) else str(v) for v in v1], fontsize=7)
            ax.set_yticks(range(len(v2)), [f"{v:g}" if isinstance(v, float) else str(v) for v in v2], fontsize=7)
            ax.set_xlabel(p1, fontsize=8)
            ax.set_ylabel(p2, fontsize=8)
            ax.set_title(f"{m}\n{label}", fontsize=8)
    fig.suptitle(f"{sweep.manifest.get('scenario', '')}: mean over each ({p1}, {p2}) cell", fontsize=10)
    return fig


def write_report(out: str | pathlib.Path) -> tuple[str, list[pathlib.Path]]:
    """The summary table (text) and the figures written to ``out/report/`` (dpi 120)."""
    sweep = load_sweep(out)
    folder = pathlib.Path(out) / REPORT
    folder.mkdir(parents=True, exist_ok=True)
    figures: list[tuple[str, Figure]] = []
    if sweep.series():
        figures += [(f"vs_{p}.png", metric_vs_parameter(sweep, p)) for p in sweep.parameters if _numeric(sweep, p)]
        if len(sweep.grid) == 2:
            figures.append((f"heatmap_{sweep.grid[0]}_{sweep.grid[1]}.png", heatmap(sweep, *sweep.grid)))
    written = []
    for name, fig in figures:
        fig.savefig(folder / name, dpi=120)
        fig.clear()
        written.append(folder / name)
    (folder / "summary.md").write_text(summary(sweep, markdown=True) + "\n", encoding="utf-8")
    return summary(sweep), [folder / "summary.md", *written]


def _numeric(sweep: Sweep, parameter: str) -> bool:
    return all(isinstance(r["params"][parameter], int | float) for r in sweep.records)
