"""A whole map: every cell of the region a case of the sweep engine, and the gathered :class:`ReachMap`.

::

    DIR/sweep.json            the manifest: kind "reach", the spec, the setup, the region, the options, the keys
    DIR/cases/<key>.json      one record per point (written atomically as its case returns)
    DIR/reach.csv             every cell, in grid order (rewritten at the end)
    DIR/reach.png             the heat map (qpucm reach; :meth:`ReachMap.save_png`)

The engine (:func:`qpucm.sweep.runner.run_cases`) runs the cells on a local process pool or a Dask
cluster, writes each record as it returns and, on a rerun, skips the cells already recorded.
"""

from __future__ import annotations

import csv
import io
import math
import os
import pathlib
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from .._validate import power_text
from ..errors import InvalidArgumentError
from ..sweep import store
from ..sweep.runner import SweepOutcome, run_cases
from .point import FIELDS, run_point
from .region import MAX_CELLS, BoxRegion, Region
from .spec import ReachSpec

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["CSV", "PNG", "ReachMap", "reach_map"]

CSV = "reach.csv"
PNG = "reach.png"


@dataclass
class ReachMap:
    """The records of a map's cells, in grid order (the region's first axis fastest), and what they add up to.

    ``outcome``: what the call of :func:`reach_map` ran (cells run, skipped, failed, seconds).
    A cell whose run raised (``status`` "failed") counts as not reachable; :attr:`failed` says which.
    """

    spec: ReachSpec
    records: list[dict[str, Any]]
    outcome: SweepOutcome | None = None

    @property
    def region(self) -> Region:
        return self.spec.region

    @property
    def shape(self) -> tuple[int, ...]:
        """The grid's array shape: ``(n_v, n_u)`` for a plane, ``(n_z, n_y, n_x)`` for a box."""
        return self.region.shape

    @property
    def axes(self) -> tuple[np.ndarray, ...]:
        """The cell centres along each of the region's axes [mm] (``u``, ``v`` or ``x``, ``y``, ``z``)."""
        return tuple(1e3 * c for c in self.region.centres())

    @property
    def cell_area_mm2(self) -> float:
        """A cell's area [mm^2] (a plane's cell; a box's, in its z slices)."""
        return self.region.cell_area * 1e6

    def field(self, name: str) -> np.ndarray:
        """A record field over the grid (float; NaN where a record lacks it or failed)."""
        values = []
        for r in self.records:
            v = r.get(name)
            values.append(float(v) if isinstance(v, int | float) and r.get("status") == "ok" else math.nan)
        return np.array(values).reshape(self.shape)

    def _flags(self, name: str) -> np.ndarray:
        return np.array([r.get("status") == "ok" and bool(r.get(name)) for r in self.records]).reshape(self.shape)

    @property
    def reachable(self) -> np.ndarray:
        """Which cells are reachable (bool, :attr:`shape`)."""
        return self._flags("reachable")

    @property
    def screened(self) -> np.ndarray:
        """Which cells the screen decided (unreachable without a run)."""
        return self._flags("screened")

    @property
    def failed(self) -> np.ndarray:
        """Which cells' runs raised (recorded with their ``error``)."""
        return np.array([r.get("status") != "ok" for r in self.records]).reshape(self.shape)

    @property
    def reachable_cells(self) -> int:
        return int(np.count_nonzero(self.reachable))

    @property
    def reachable_area_mm2(self) -> float:
        """The reachable area [mm^2]: reachable cells x :attr:`cell_area_mm2` (of a box: the sum over
        its z slices; see :attr:`reachable_volume_mm3`)."""
        return self.reachable_cells * self.cell_area_mm2

    @property
    def reachable_volume_mm3(self) -> float:
        """The reachable volume of a box region [mm^3] (NaN for a plane)."""
        if not isinstance(self.region, BoxRegion):
            return math.nan
        return self.reachable_cells * self.region.cell_volume * 1e9

    def rows(self) -> list[dict[str, Any]]:
        """The CSV's rows: a cell's indices and coordinates on the region's axes [mm], the point in
        R_r [mm], then its record's fields (``wall_s``: its run's wall time)."""
        r = self.region
        idx = r.indices()
        coords = [c[idx[:, i]] for i, c in enumerate(self.axes)]
        out = []
        for n, rec in enumerate(self.records):
            row: dict[str, Any] = {f"i_{a}": int(idx[n, i]) for i, a in enumerate(r.names)}
            if r.kind == "plane":
                row |= {f"{a}_mm": float(coords[i][n]) for i, a in enumerate(r.names)}
            row |= dict(zip(("x_mm", "y_mm", "z_mm"), rec["point_mm"], strict=True))
            ok = rec.get("status") == "ok"
            row |= {"reachable": ok and bool(rec.get("reachable")), "screened": ok and bool(rec.get("screened"))}
            row |= {"status": rec.get("status"), "outcome": rec.get("outcome", "")}
            row |= {name: rec.get(name, math.nan) for name in FIELDS}
            row["wall_s"] = rec.get("run", {}).get("seconds", math.nan)
            row["why"] = "; ".join(rec.get("why") or []) if ok else rec.get("error", "")
            row["key"] = rec["key"]
            out.append(row)
        return out

    def to_csv(self, path: str | os.PathLike[str]) -> pathlib.Path:
        """Write the cells as CSV (one row each, in grid order; floats exact), atomically."""
        rows = self.rows()
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator="\n")
        columns = list(rows[0]) if rows else []
        writer.writerow(columns)
        for row in rows:
            writer.writerow([csv_cell(row[c]) for c in columns])
        target = pathlib.Path(path)
        store.write_atomic(target, buf.getvalue())
        return target

    def figure(self) -> Figure:
        """The heat map (see :func:`qpucm.reach.plot.heat_map`)."""
        from .plot import heat_map

        return heat_map(self)

    def save_png(self, path: str | os.PathLike[str], dpi: int = 120) -> pathlib.Path:
        """Write :meth:`figure` as a PNG."""
        fig = self.figure()
        fig.savefig(path, dpi=dpi)
        fig.clear()
        return pathlib.Path(path)


def csv_cell(v: Any) -> str:
    """A record's value as a CSV cell: "" for None, 1/0 for a flag, ``repr`` for a float (round-trips), "nan"."""
    if v is None:
        return ""
    if isinstance(v, bool):
        return "1" if v else "0"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else repr(v)
    return str(v)


def _manifest(spec: ReachSpec, keys: list[str]) -> dict[str, Any]:
    return {
        "kind": "reach",
        "spec": spec.source,
        "setup": spec.setup_id,
        "scenario": spec.setup.name,
        "mode": spec.setup.mode,
        "region": spec.region.describe(),
        "options": spec.options(),
        "cases": keys,
    }


def reach_map(
    spec: ReachSpec,
    out: str | os.PathLike[str] | None = None,
    workers: int | None = 1,
    dask: str | None = None,
    max_cases: int = MAX_CELLS,
    retry_failed: bool = False,
    progress: bool = False,
    on_record: Callable[[dict[str, Any]], None] | None = None,
) -> ReachMap:
    """Run every cell of ``spec``'s region not yet recorded in ``out`` and return the whole map.

    Each cell is a case of the sweep engine: ``workers`` processes of a local pool (None: every
    core; 0: one by one in this process), or the Dask scheduler at ``dask`` (then ``workers`` stays
    at its default). With ``out``, the
    records, ``reach.csv`` and the manifest are written there and a rerun resumes (``retry_failed``
    also reruns the cells whose run raised); without, in a temporary folder removed at the end.
    More than ``max_cases`` cells is refused before anything runs. ``progress``: a bar on stderr.
    As :func:`qpucm.sweep.run_sweep`, the local pool spawns its processes: guard a script's entry point.
    """
    if isinstance(max_cases, bool) or not isinstance(max_cases, int) or max_cases < 1:
        raise InvalidArgumentError("max_cases", "an integer >= 1", max_cases)
    if not isinstance(spec, ReachSpec):
        raise InvalidArgumentError("spec", "a qpucm.reach.ReachSpec", spec)
    count = spec.region.count
    if count > max_cases:
        shown = " x ".join(map(str, spec.region.cells))
        raise InvalidArgumentError("max_cases", f"at most {power_text(max_cases)} cells, not {shown}", count)
    if dask is not None and workers == 1:  # the default: the cluster has its own
        workers = None
    if out is None:
        with tempfile.TemporaryDirectory(prefix="qpucm-reach-") as tmp:
            return reach_map(spec, tmp, workers, dask, max_cases, retry_failed, progress, on_record)
    cases = spec.cases()
    gathered: list[ReachMap] = []

    def table(folder: pathlib.Path, records: list[dict[str, Any]]) -> pathlib.Path:
        m = ReachMap(spec, records)
        gathered.append(m)
        return m.to_csv(folder / CSV)

    outcome = run_cases(
        cases,
        out,
        run_point,
        lambda: spec,
        _manifest(spec, [c.key for c in cases]),
        table=table,
        workers=workers,
        dask=dask,
        retry_failed=retry_failed,
        progress=progress,
        on_record=on_record,
        unit="cell",
    )
    result = gathered[0]
    if len(result.records) != len(cases):  # a record removed while it ran: not a whole map
        raise InvalidArgumentError("out", "a folder whose records stay while the map runs", os.fspath(out))
    result.outcome = outcome
    return result
