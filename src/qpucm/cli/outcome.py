"""What a run tells its user: a progress bar over the path, why a run did not reach the end of its path,
the exit code, and the run folder it writes (``run.json`` for ``qpucm view``, metrics, time series, plots)."""

from __future__ import annotations

import json
import pathlib
import sys
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any

import numpy as np
from tqdm import tqdm

from ..metrics import for_mode
from ..scenario import Scenario
from ..sim import Result, simulate
from .options import MM

STALL_S = 1.0  # [s] a run whose path progress stood still this long at its end is reported as stuck


@contextmanager
def path_bar(sc: Scenario, label: str) -> Iterator[Callable[[float, float], None]]:
    """A progress bar (on stderr) over the path's arc length [mm]; yields the callback
    ``progress(s, length)`` [m] of :func:`~qpucm.simulate`."""
    total = round(sc.path.length / MM, 1)
    shown = "{l_bar}{bar}| {n:.1f}/{total:.1f} mm of the path [{elapsed}]"
    with tqdm(desc=label, total=total, file=sys.stderr, mininterval=0.5, bar_format=shown) as bar:

        def progress(s: float, length: float) -> None:
            reached = min(round(s / MM, 1), total)
            if reached > bar.n:
                bar.update(reached - bar.n)

        yield progress


def simulate_with_bar(sc: Scenario, label: str, **options: Any) -> Result:
    """``simulate`` with a progress bar over the path (on stderr)."""
    with path_bar(sc, label) as progress:
        return simulate(sc, progress=progress, **options)


def why_not_done(r: Result) -> str:
    """Why the run ``r`` did not reach the end of its path, in one line: the stop reason its
    metrics give, else the time limit or stop with where the tip was, and what held it there
    (a stall of the path progress, a joint at its limit, the UCM wall, failed steps)."""
    m, sc, tr = r.metrics, r.scenario, r.trajectory
    if m.get("stop_reason"):
        return f"{m.get('outcome', 'stopped')}: {m['stop_reason']}"
    if len(tr) == 0:
        return "no step was run"
    t, s, length = float(tr.t[-1]), float(tr.progress[-1]), sc.path.length
    if str(tr.phase[-1]) == "outside":
        where = f"with the tip still outside, {float(tr.e_app_mm[-1]):.3g} mm from the incision"
    else:
        where = f"at {s / MM:.1f} of {length / MM:.1f} mm of the path ({100.0 * s / length:.0f} %)"
    if t >= sc.duration - 0.5 * sc.dt:
        head = f"time limit {sc.duration:g} s reached {where}"
    else:
        head = f"stopped at t = {t:g} s {where}"
    causes = _causes(r)
    if not causes and t >= sc.duration - 0.5 * sc.dt:
        causes = ["--duration raises the time limit"]
    return head + "".join(f"; {c}" for c in causes)


def _causes(r: Result) -> list[str]:
    """What held the end of run ``r`` back, as short phrases (none if nothing did)."""
    sc, tr, causes = r.scenario, r.trajectory, []
    moved = np.flatnonzero(tr.progress < tr.progress[-1] - 1e-6)  # steps before the last micrometre of progress
    still = float(tr.t[-1] - tr.t[moved[-1] + 1]) if moved.size else float(tr.t[-1] - tr.t[0])
    if str(tr.phase[-1]) != "outside" and still >= STALL_S:
        causes.append(f"stalled: no path progress for the last {still:.3g} s")
    robot = r.robot
    if robot is not None and tr.q.size:
        q = tr.q[-1]
        tol = 1e-3 * (robot.q_max - robot.q_min)
        for j in np.flatnonzero((q <= robot.q_min + tol) | (q >= robot.q_max - tol)):
            side = "lower" if q[j] <= robot.q_min[j] + tol[j] else "upper"
            causes.append(f"joint {robot.model.names[int(j) + 1]} at its {side} limit")
    if sc.mode == "ucm" and str(tr.region[-1]) == "critical":
        causes.append(
            f"the tool against the UCM wall ({float(tr.d_rcm_mm[-1]):.3g} mm >= d_cri {sc.d_cri / MM:.3g} mm)"
        )
    failed = int(r.metrics.get("status_counts", {}).get("failed", 0))
    if failed:
        causes.append(f"{failed} failed steps (zero command)")
    return causes


def exit_code(results: Sequence[Result]) -> int:
    """0 if every run reached the end of its path; 3 if the controller stopped one (stalled, or its
    state lost: ``metrics["outcome"]`` "stalled" or "fault"); else 1."""
    if all(r.completed for r in results):
        return 0
    return 3 if any(r.metrics.get("outcome") in ("stalled", "fault") for r in results) else 1


def explain(results: dict[str, Result]) -> None:
    """One line on stderr for each run that did not reach the end of its path."""
    for label, r in results.items():
        if not r.completed:
            print(f"qpucm: {label} did not reach the end of its path: {why_not_done(r)}", file=sys.stderr)


def write_run(result: Result, folder: pathlib.Path, run: dict[str, Any]) -> list[pathlib.Path]:
    """``run.json`` (for ``qpucm view``), ``metrics.json``, ``timeseries.csv`` and the plots of one run."""
    from ..plots import save_plots

    folder.mkdir(parents=True, exist_ok=True)
    (folder / "run.json").write_text(json.dumps(run, indent=2) + "\n")
    (folder / "metrics.json").write_text(json.dumps(for_mode(result.metrics, result.scenario.mode), indent=2) + "\n")
    result.trajectory.to_csv(folder / "timeseries.csv")
    return [folder / "run.json", folder / "metrics.json", folder / "timeseries.csv", *save_plots(result, folder)]
