"""Tool design: the member of a tool family whose reachability map covers the most of a target region.

One **evaluation** is one tool's whole map (:mod:`qpucm.reach.map`): every cell of the spec's region
run and judged with that tool in the setup. A cell **counts** for the tool when it is reachable (with
the reach spec's margin of clearance) and, with ``max_insertion``, its run kept at most that arc
length of the tool beyond the incision. A tool is ranked by, in order: the cells it counts (the
reachable share), the smallest clearance over those cells (larger first; compared to 0.01 mm,
:data:`CLEARANCE_RESOLUTION`), its arc length (shorter first); the best is the first of the highest
rank in evaluation order.

The search, in batches (each batch's cells, every tool's, go to the pool or to Dask together):

- ``method = "grid"``: the coarse grid (``grid`` points per varying parameter, the members only),
  then pattern refinement around the best tool: its neighbours at ``h`` on each varying parameter's
  normalised range (the ``3^d - 1`` points of the ``+-h`` lattice for ``d <= 2`` varying parameters,
  else the ``2 d`` axis neighbours), starting at ``h`` = half the coarse spacing; when a batch
  finds a better tool the search moves there, else ``h`` is halved; it stops when the budget is
  spent or ``h`` is below ``min_step`` on every parameter. No randomness.
- ``method = "evolution"``: :func:`scipy.optimize.differential_evolution` with ``seed``, ``popsize``,
  ``maxiter = budget // g - 1`` generations after the first (``g = max(5, popsize x d)`` tools each,
  ``d`` the varying parameters), Latin hypercube initialisation, no polishing, each
  generation one batch; its objective is the rank as a number (the cells, then a fraction for the
  clearance and the length).

The **evaluation count** is exact: every distinct member evaluated once (parameters rounded to 1 um,
:data:`~qpucm.reach.design_spec.PARAM_DIGITS`), never more than ``budget``; a batch that would
exceed it is cut, in its order. Non-members (a curved arc of ``2 pi r`` or more) are not evaluated
and not counted. Deterministic: the same spec gives the same tools in the same order, and, with
``out``, a rerun runs nothing (every cell is recorded in ``out/cells``, keyed by tool and point).

The **Pareto front**: the tools counting at least one cell that no other tool beats on every one of
(reach share: more, min clearance: more, arc length: less) and on one strictly.

::

    DIR/cells/cases/<key>.json   one record per tool and cell (the sweep engine's; sweep.json: the last batch's)
    DIR/tools.csv, tools.md      every evaluated tool, in evaluation order (qpucm design-tool also writes:)
    DIR/design.json              the spec, the best tool, the front, the counts
    DIR/best_reach.csv           the best tool's map (as reach.csv)
    DIR/pareto.png, best_reach.png
"""

from __future__ import annotations

import csv
import io
import itertools
import json
import math
import os
import pathlib
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import InvalidArgumentError
from ..geometry import Tool
from ..sweep import store
from ..sweep.runner import run_cases
from .map import ReachMap, csv_cell
from .point import run_point
from .spec import ReachCase, ReachSpec

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from .design_spec import DesignSpec

__all__ = ["BatchOutcome", "DesignResult", "ToolEvaluation", "design_tool", "evaluate_tools", "pareto_front"]

CELLS = "cells"
TOOLS_CSV, TOOLS_MD, SUMMARY = "tools.csv", "tools.md", "design.json"
BEST_CSV, BEST_PNG, PARETO_PNG = "best_reach.csv", "best_reach.png", "pareto.png"
#: Clearances are compared to this [mm] (a run's clearance varies by microns with the tool: noise beside
#: a cell more or a shorter tool).
CLEARANCE_RESOLUTION = 0.01
#: Differential evolution's energy of a non-member (every member's is below it).
_NOT_A_MEMBER = 1.0


@dataclass
class ToolEvaluation:
    """One tool's map and what it adds up to.

    Attributes:
        x: the tool's parameters [m] (rounded to 1 um), in the family's order.
        label: e.g. ``curved r=16 L=25`` (mm).
        key: the tool's identity (16 hex digits; its cells' setup identity ends with it).
        params_mm: the parameters by name [mm].
        length_mm: the tool's arc length [mm].
        batch: the batch it was evaluated in (0: the first).
        map: its reach map (None if its runs could not be set up: ``error`` says why).
        cells: the cells it counts (reachable, and within ``max_insertion``).
        total: the region's cells.
        area_mm2: the counted cells' area [mm^2] (a box: summed over its z slices).
        min_clearance_mm: the smallest clearance of the counted cells' runs (NaN: no counted cell, or
            no obstacles).
        max_insertion_mm: the most tool beyond the incision over the counted cells' runs (NaN: none).
        failed: cells whose run raised.
        error: why the tool has no map (None: it has one).
    """

    x: tuple[float, ...]
    label: str
    key: str
    params_mm: dict[str, float]
    length_mm: float
    batch: int
    map: ReachMap | None
    cells: int
    total: int
    area_mm2: float
    min_clearance_mm: float
    max_insertion_mm: float
    failed: int = 0
    error: str | None = None

    @property
    def share(self) -> float:
        """The reachable share of the region: counted cells / cells."""
        return self.cells / self.total if self.total else 0.0

    @property
    def rank(self) -> tuple[float, float, float]:
        """What the search maximises: (cells, clearance rounded to :data:`CLEARANCE_RESOLUTION` (none:
        -inf), -arc length)."""
        c = self.min_clearance_mm
        clearance = round(c / CLEARANCE_RESOLUTION) * CLEARANCE_RESOLUTION + 0.0 if math.isfinite(c) else -math.inf
        return (float(self.cells), clearance, -self.length_mm)

    def row(self) -> dict[str, Any]:
        """The table's row (without ``pareto`` and ``best``)."""
        return {
            "tool": self.label,
            "batch": self.batch,
            **self.params_mm,
            "length_mm": self.length_mm,
            "cells": self.cells,
            "of": self.total,
            "share": self.share,
            "area_mm2": self.area_mm2,
            "min_clearance_mm": self.min_clearance_mm,
            "max_insertion_mm": self.max_insertion_mm,
            "failed": self.failed,
            "key": self.key,
            "error": self.error or "",
        }


@dataclass
class BatchOutcome:
    """What one batch did: its tools, and its cells run now, already recorded, failed; wall time [s]."""

    tools: int
    cells: int
    ran: int
    skipped: int
    failed: int
    seconds: float


def _tally(spec: DesignSpec, m: ReachMap) -> dict[str, Any]:
    """A tool's counts from its map (see :class:`ToolEvaluation`)."""
    counted = m.reachable.copy()
    insertion = m.field("insertion_mm")
    if spec.max_insertion is not None:
        counted &= insertion <= spec.max_insertion / 1e-3
    clearance = m.field("min_clearance_mm")[counted]
    clearance = clearance[np.isfinite(clearance)]
    inserted = insertion[counted]
    inserted = inserted[np.isfinite(inserted)]
    n = int(np.count_nonzero(counted))
    return {
        "cells": n,
        "total": m.region.count,
        "area_mm2": n * m.cell_area_mm2,
        "min_clearance_mm": float(clearance.min()) if clearance.size else math.nan,
        "max_insertion_mm": float(inserted.max()) if inserted.size else math.nan,
        "failed": int(np.count_nonzero(m.failed)),
    }


def run_design_point(case: ReachCase, specs: dict[str, ReachSpec]) -> dict[str, Any]:
    """The sweep engine's job for a design's cell: :func:`~qpucm.reach.point.run_point` with its
    tool's reach spec (``specs``: the batch's, by setup identity)."""
    return run_point(case, specs[case.setup])


def _folder(out: str | os.PathLike[str]) -> pathlib.Path:
    folder = pathlib.Path(out)
    if folder.exists() and not folder.is_dir():
        raise InvalidArgumentError(
            "--out", "a folder for the design (new or an earlier one), not a file", os.fspath(out)
        )
    return folder


def evaluate_tools(
    spec: DesignSpec,
    xs: Sequence[Sequence[float]],
    out: str | os.PathLike[str],
    workers: int | None = 1,
    dask: str | None = None,
    batch: int = 0,
    progress: bool = False,
) -> tuple[list[ToolEvaluation], BatchOutcome]:
    """Evaluate the members ``xs`` of ``spec``'s family as one batch: every cell of every tool's map a
    case of the sweep engine in ``out/cells`` (recorded cells are not run again). Their evaluations in
    the order of ``xs`` (repeats once) and what the batch did. A tool whose runs cannot be set up (its
    :meth:`DesignSpec.tool_spec` raises) gets no map and counts nothing."""
    family = spec.family
    chosen: dict[str, tuple[float, ...]] = {}
    for x in xs:
        rx = family.rounded(x)
        if not family.valid(rx):
            raise InvalidArgumentError("xs", f"members of the {family.kind} family", tuple(x))
        chosen.setdefault(family.key(rx), rx)
    specs: dict[str, ReachSpec] = {}
    errors: dict[str, str] = {}
    cases: dict[str, list[ReachCase]] = {}
    for key, x in chosen.items():
        try:
            s = spec.tool_spec(x)
        except InvalidArgumentError as e:
            errors[key] = str(e)
            continue
        specs[str(s.setup_id)] = s
        cases[key] = s.cases()
    every = [c for cs in cases.values() for c in cs]
    folder = _folder(out) / CELLS
    gathered: dict[str, dict[str, Any]] = {}

    def table(_folder: pathlib.Path, records: list[dict[str, Any]]) -> None:
        gathered.update((r["key"], r) for r in records)

    manifest = {
        "kind": "design",
        "spec": spec.source,
        "batch": batch,
        "tools": {key: family.label(x) for key, x in chosen.items()},
        "cases": [c.key for c in every],
    }
    if dask is not None and workers == 1:  # the default: the cluster has its own
        workers = None
    t0 = time.perf_counter()
    outcome = run_cases(
        every,
        folder,
        run_design_point,
        lambda: specs,
        manifest,
        table=table,
        workers=workers,
        dask=dask,
        progress=progress,
        unit="cell",
    )
    result = []
    for key, x in chosen.items():
        tool = family.build(x)
        common: dict[str, Any] = {
            "x": x,
            "label": family.label(x),
            "key": key,
            "params_mm": family.params_mm(x),
            "length_mm": tool.length / 1e-3,
            "batch": batch,
        }
        if key in errors:
            nothing: dict[str, Any] = {"cells": 0, "total": spec.reach.region.count, "area_mm2": 0.0}
            nothing |= {"min_clearance_mm": math.nan, "max_insertion_mm": math.nan}
            result.append(ToolEvaluation(**common, map=None, **nothing, error=errors[key]))
            continue
        if not all(c.key in gathered for c in cases[key]):  # a record removed while it ran
            raise InvalidArgumentError("out", "a folder whose records stay while the design runs", os.fspath(out))
        m = ReachMap(specs[cases[key][0].setup], [gathered[c.key] for c in cases[key]])
        result.append(ToolEvaluation(**common, map=m, **_tally(spec, m)))
    seconds = time.perf_counter() - t0
    return result, BatchOutcome(len(chosen), len(every), outcome.ran, outcome.skipped, outcome.failed, seconds)


def pareto_front(evaluations: Sequence[ToolEvaluation]) -> list[ToolEvaluation]:
    """The tools counting a cell that no other beats on (share, min clearance, -arc length) in every
    one and strictly in one; in the order given (no clearance counts as the least)."""
    scored = [e for e in evaluations if e.cells > 0]

    def beats(a: ToolEvaluation, b: ToolEvaluation) -> bool:
        ra, rb = a.rank, b.rank
        return all(p >= q for p, q in zip(ra, rb, strict=True)) and ra != rb

    return [e for e in scored if not any(beats(o, e) for o in scored)]


@dataclass
class DesignResult:
    """Every tool a design evaluated (in evaluation order), the best, the Pareto front, the batches."""

    spec: DesignSpec
    evaluations: list[ToolEvaluation]
    batches: list[BatchOutcome] = field(default_factory=list)
    seconds: float = 0.0

    @property
    def best(self) -> ToolEvaluation:
        """The first tool of the highest :attr:`ToolEvaluation.rank`."""
        return max(self.evaluations, key=lambda e: e.rank)

    @property
    def best_tool(self) -> Tool:
        return self.spec.family.build(self.best.x)

    @property
    def pareto(self) -> list[ToolEvaluation]:
        return pareto_front(self.evaluations)

    @property
    def count(self) -> int:
        """Tools evaluated (distinct members; at most the budget)."""
        return len(self.evaluations)

    @property
    def ran(self) -> int:
        """Cells run in this call (the rest were recorded already)."""
        return sum(b.ran for b in self.batches)

    def rows(self) -> list[dict[str, Any]]:
        """The table: one row per tool, in evaluation order, with ``pareto`` and ``best`` flags."""
        front = {e.key for e in self.pareto}
        best = self.best.key
        return [e.row() | {"pareto": e.key in front, "best": e.key == best} for e in self.evaluations]

    def to_csv(self, path: str | os.PathLike[str]) -> pathlib.Path:
        """Write :meth:`rows` as CSV (floats exact), atomically."""
        rows = self.rows()
        columns = list(dict.fromkeys(c for r in rows for c in r))
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator="\n")
        writer.writerow(columns)
        for r in rows:
            writer.writerow([csv_cell(r.get(c)) for c in columns])
        target = pathlib.Path(path)
        store.write_atomic(target, buf.getvalue())
        return target

    def markdown(self) -> str:
        """The table as Markdown: the tool, its parameters, reach, clearance, insertion; best and front marked."""
        names = list(self.spec.family.names)
        head = ["#", "tool", *[f"{n} [mm]" for n in names], "arc [mm]", "reach", "area [mm^2]"]
        head += ["min clearance [mm]", "max insertion [mm]", "front"]
        lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        best = self.best.key
        front = {e.key for e in self.pareto}
        for i, e in enumerate(self.evaluations):
            mark = " **best**" if e.key == best else ""
            cells = [str(i + 1), f"{e.label}{mark}", *[f"{v:g}" for v in e.params_mm.values()], f"{e.length_mm:.4g}"]
            cells += [f"{e.cells}/{e.total} ({100 * e.share:.0f}%)", f"{e.area_mm2:.4g}"]
            cells += [_num(e.min_clearance_mm), _num(e.max_insertion_mm), "yes" if e.key in front else ""]
            if e.error:
                cells[1] += f" (no map: {e.error})"
            lines.append("| " + " | ".join(cells) + " |")
        return "\n".join(lines) + "\n"

    def summary(self) -> dict[str, Any]:
        """What ``design.json`` holds: the spec, the counts, the best tool, the front."""

        def brief(e: ToolEvaluation) -> dict[str, Any]:
            keys = ("label", "key", "params_mm", "length_mm", "cells", "total", "area_mm2", "min_clearance_mm")
            return {k: getattr(e, k) for k in keys} | {"share": e.share, "max_insertion_mm": e.max_insertion_mm}

        return {
            "kind": "design",
            "spec": self.spec.describe(),
            "evaluations": self.count,
            "budget": self.spec.budget,
            "batches": [b.__dict__ for b in self.batches],
            "seconds": self.seconds,
            "best": brief(self.best),
            "pareto": [brief(e) for e in self.pareto],
        }

    def write(self, out: str | os.PathLike[str]) -> list[pathlib.Path]:
        """Write ``tools.csv``, ``tools.md``, ``design.json`` and ``best_reach.csv`` into ``out``."""
        folder = pathlib.Path(out)
        folder.mkdir(parents=True, exist_ok=True)
        paths = [self.to_csv(folder / TOOLS_CSV)]
        store.write_atomic(folder / TOOLS_MD, self.markdown())
        store.write_atomic(folder / SUMMARY, json.dumps(self.summary(), indent=1, default=_json) + "\n")
        paths += [folder / TOOLS_MD, folder / SUMMARY]
        if self.best.map is not None:
            paths.append(self.best.map.to_csv(folder / BEST_CSV))
        return paths

    def pareto_figure(self) -> Figure:
        """Reach share against min clearance, coloured by arc length, the front marked (:mod:`.design_plot`)."""
        from .design_plot import pareto_figure

        return pareto_figure(self)

    def save_plots(self, out: str | os.PathLike[str], dpi: int = 120) -> list[pathlib.Path]:
        """Write ``pareto.png`` and the best tool's heat map ``best_reach.png`` into ``out``."""
        folder = pathlib.Path(out)
        folder.mkdir(parents=True, exist_ok=True)
        fig = self.pareto_figure()
        fig.savefig(folder / PARETO_PNG, dpi=dpi)
        fig.clear()
        paths = [folder / PARETO_PNG]
        if self.best.map is not None:
            paths.append(self.best.map.save_png(folder / BEST_PNG, dpi=dpi))
        return paths


def _num(v: float) -> str:
    return "-" if not math.isfinite(v) else f"{v:.3g}"


def _json(v: Any) -> Any:
    if isinstance(v, np.integer | np.floating):
        return v.item()
    return str(v)


# -- the search -----------------------------------------------------------------------------------


class _Evaluator:
    """The evaluations so far, by tool key, and the budget left; one batch per call."""

    def __init__(self, spec: DesignSpec, out: pathlib.Path, workers: int | None, dask: str | None, progress: bool):
        self.spec, self.out, self.workers, self.dask, self.progress = spec, out, workers, dask, progress
        self.done: dict[str, ToolEvaluation] = {}
        self.batches: list[BatchOutcome] = []

    @property
    def left(self) -> int:
        return self.spec.budget - len(self.done)

    def new(self, xs: Sequence[Sequence[float]]) -> list[tuple[float, ...]]:
        """The members of ``xs`` not evaluated yet, once each, in order, cut to the budget left."""
        family = self.spec.family
        out: dict[str, tuple[float, ...]] = {}
        for x in xs:
            rx = family.rounded(x)
            key = family.key(rx)
            if family.valid(rx) and key not in self.done and key not in out:
                out[key] = rx
        return list(out.values())[: max(0, self.left)]

    def __call__(self, xs: Sequence[Sequence[float]]) -> list[ToolEvaluation]:
        todo = self.new(xs)
        if not todo:
            return []
        n = len(self.batches)
        if self.progress:
            print(f"design: batch {n}: {len(todo)} tools x {self.spec.reach.region.count} cells", file=sys.stderr)
        evaluations, outcome = evaluate_tools(self.spec, todo, self.out, self.workers, self.dask, n, self.progress)
        self.batches.append(outcome)
        for e in evaluations:
            self.done[e.key] = e
        return evaluations

    def best(self) -> ToolEvaluation:
        return max(self.done.values(), key=lambda e: e.rank)


def _grid(spec: DesignSpec, evaluate: _Evaluator) -> None:
    """The coarse grid, then pattern refinement (see the module docstring)."""
    family = spec.family
    bounds = family.bounds
    active = [i for i, (lo, hi) in enumerate(bounds) if hi > lo]
    evaluate(spec.coarse_grid())
    if not evaluate.done or not active:
        return

    def normalised(x: Sequence[float]) -> np.ndarray:
        return np.array([(x[i] - bounds[i][0]) / (bounds[i][1] - bounds[i][0]) for i in active])

    def point(z: np.ndarray) -> tuple[float, ...]:
        x = [lo for lo, _ in bounds]
        for j, i in enumerate(active):
            lo, hi = bounds[i]
            x[i] = lo + float(z[j]) * (hi - lo)
        return tuple(x)

    d = len(active)
    if d <= 2:
        moves = [np.array(m, dtype=float) for m in itertools.product((-1, 0, 1), repeat=d) if any(m)]
    else:
        moves = [s * np.eye(d)[j] for j in range(d) for s in (-1.0, 1.0)]
    widths = np.array([bounds[i][1] - bounds[i][0] for i in active])
    incumbent = evaluate.best()
    h = 0.5 / (spec.grid - 1)
    while evaluate.left > 0 and np.any(h * widths >= spec.min_step):
        z = normalised(incumbent.x)
        candidates = [z + h * m for m in moves]
        evaluate([point(c) for c in candidates if np.all(c >= -1e-12) and np.all(c <= 1 + 1e-12)])
        best = evaluate.best()
        if best.rank > incumbent.rank:
            incumbent = best
        else:
            h /= 2.0


def _energy(e: ToolEvaluation) -> float:
    """Differential evolution's energy (less is better): ``-(cells + bonus - malus)``, the clearance's
    bonus ``c / (c + 1 mm)`` and the length's malus ``L / (L + 100 mm)`` a quarter each at most, so a
    cell more always wins."""
    c, length = e.min_clearance_mm, e.length_mm
    bonus = 0.25 * (c / (1.0 + c)) if math.isfinite(c) and c > 0 else 0.0
    return -(e.cells + bonus - 0.25 * length / (length + 100.0))


def _evolution(spec: DesignSpec, evaluate: _Evaluator) -> None:
    """scipy's differential evolution over the varying parameters, a generation per batch."""
    from scipy.optimize import differential_evolution

    family = spec.family
    bounds = family.bounds
    active = [i for i, (lo, hi) in enumerate(bounds) if hi > lo]
    if not active:
        evaluate([tuple(lo for lo, _ in bounds)])
        return

    def full(z: Sequence[float] | np.ndarray) -> tuple[float, ...]:
        x = [lo for lo, _ in bounds]
        for j, i in enumerate(active):
            x[i] = float(z[j])
        return family.rounded(x)

    def energy(z: np.ndarray) -> float:
        x = full(z)
        e = evaluate.done.get(family.key(x))
        if e is None:  # a non-member (or beyond the budget)
            return _NOT_A_MEMBER
        return _energy(e)

    def batch(func: Callable[[np.ndarray], float], population: Any) -> list[float]:
        zs = list(population)
        evaluate([full(z) for z in zs])
        return [func(z) for z in zs]

    maxiter = spec.budget // spec.generation - 1
    differential_evolution(
        energy,
        [bounds[i] for i in active],
        seed=spec.seed,
        popsize=spec.popsize,
        maxiter=maxiter,
        polish=False,
        updating="deferred",
        workers=batch,
        tol=0.0,
        atol=0.0,
        init="latinhypercube",
    )


def design_tool(
    spec: DesignSpec,
    out: str | os.PathLike[str] | None = None,
    workers: int | None = 1,
    dask: str | None = None,
    progress: bool = False,
) -> DesignResult:
    """Search ``spec``'s family for the tool that reaches the most of its region (see the module docstring).

    ``workers``: processes of a local pool (None: every core; 0: in this process), or the Dask
    scheduler at ``dask``; each batch's cells, of all its tools, go together. With ``out``, every cell's
    record is kept in ``out/cells`` (a rerun resumes and runs nothing it has) and the tables are
    written there (:meth:`DesignResult.write`); without, in a temporary folder removed at the end.
    As :func:`~qpucm.reach.reach_map`, the local pool spawns its processes: guard a script's entry point.
    """
    from .design_spec import DesignSpec

    if not isinstance(spec, DesignSpec):
        raise InvalidArgumentError("spec", "a qpucm.reach.DesignSpec", spec)
    if out is None:
        with tempfile.TemporaryDirectory(prefix="qpucm-design-") as tmp:
            return _design(spec, pathlib.Path(tmp), workers, dask, progress, write=False)
    return _design(spec, _folder(out), workers, dask, progress, write=True)


def _design(
    spec: DesignSpec, out: pathlib.Path, workers: int | None, dask: str | None, progress: bool, write: bool
) -> DesignResult:
    t0 = time.perf_counter()
    evaluate = _Evaluator(spec, out, workers, dask, progress)
    (_grid if spec.method == "grid" else _evolution)(spec, evaluate)
    if not evaluate.done:
        expected = "a family the search finds members of (every tool it drew was none: widen the ranges)"
        raise InvalidArgumentError("family", expected, spec.family)
    result = DesignResult(spec, list(evaluate.done.values()), evaluate.batches, time.perf_counter() - t0)
    if write:
        result.write(out)
    return result
