"""The sweep report: summary table, metric-vs-parameter plots and the heat map, from records written here."""

from __future__ import annotations

import json
import math
import pathlib
from typing import Any

import numpy as np
from sweep_helpers import qpucm

from qpucm.sweep import loads_spec
from qpucm.sweep.cases import expand
from qpucm.sweep.report import heatmap, load_sweep, metric_vs_parameter, summary
from qpucm.sweep.runner import _manifest
from qpucm.sweep.store import write_manifest, write_record

SPEC = """\
scenario = "paper-rcm-helix"
backends = ["projection", "hqp:daqp"]
replicates = 2
[grid]
lam = [0.1, 1.0, 10.0]
v_tis = [0.001, 0.002]
duration = [6.0]
"""


def _fake(case: Any) -> dict[str, Any]:
    """A record with made-up metrics that depend on the parameters, so the report's numbers are known."""
    lam, v = case.params["lam"], case.params["v_tis"]
    rcm = 1e-3 / lam * (2.0 if case.backend == "hqp:daqp" else 1.0) * (1 + case.replicate)
    pf = 1e3 * v
    stats = {"median": rcm, "mean": rcm, "std": 0.0, "max": 2 * rcm}
    return {
        "key": case.key,
        "seed": case.seed,
        **case.identity(),
        "status": "failed" if (lam == 10.0 and case.replicate == 1) else "ok",
        "error": None,
        "completed": True,
        "metrics": {
            "rcm_angle_deg": stats,
            "ucm_lateral_mm": {k: math.nan for k in stats},
            "pf_mm": {"median": pf, "mean": pf, "std": 0.0, "max": pf},
            "joint_limit_violation": 0.0,
        },
        "versions": {},
        "run": {},
    }


def _sweep(out: pathlib.Path) -> None:
    spec = loads_spec(SPEC)
    cases = expand(spec)
    write_manifest(out, _manifest(spec, cases))
    for c in cases:
        write_record(out, _fake(c))


def test_summary_groups_by_backend_and_grid_point(tmp_path: pathlib.Path) -> None:
    _sweep(tmp_path)
    sweep = load_sweep(tmp_path)
    assert sweep.grid == ["lam", "v_tis"]  # duration has one value: not swept
    assert sweep.metrics == ["rcm_angle_deg.mean", "pf_mm.median", "pf_mm.max"]  # all-NaN and all-zero left out
    lines = summary(sweep).splitlines()
    assert lines[0].split() == ["backend", "robot", "lam", "v_tis", "cases", "failed", "done", *sweep.metrics]
    assert len(lines) == 1 + 2 * 3 * 2
    row = lines[1].split()  # projection, lam 0.1, v_tis 0.001: replicates 1e-2 and 2e-2
    assert row[:7] == ["projection:exact", "none", "0.1", "0.001", "2", "0", "2"]
    assert row[7:10] == ["0.015", "±", "0.005"]
    failed = [line.split() for line in lines[1:] if line.split()[2] == "10"]
    assert all(r[4:7] == ["2", "1", "1"] for r in failed)  # the failed replicate is counted, not averaged


def test_metric_against_a_grid_parameter_draws_the_mean_per_value(tmp_path: pathlib.Path) -> None:
    _sweep(tmp_path)
    fig = metric_vs_parameter(load_sweep(tmp_path), "lam")
    ax = fig.axes[0]  # rcm_angle_deg.mean
    assert ax.get_xscale() == "log" and ax.get_ylabel() == "rcm_angle_deg.mean"
    means = [line for line in ax.get_lines() if line.get_linestyle() == "-"]
    x, y = means[0].get_data()  # projection: mean over v_tis and the ok replicates
    assert list(x) == [0.1, 1.0, 10.0]
    np.testing.assert_allclose(y, [1.5e-2, 1.5e-3, 1e-4])


def test_heatmap_holds_the_cell_means(tmp_path: pathlib.Path) -> None:
    _sweep(tmp_path)
    fig = heatmap(load_sweep(tmp_path), "lam", "v_tis")
    images = [ax.get_images()[0] for ax in fig.axes if ax.get_images()]
    assert len(images) == 3 * 2  # metrics x backends
    z = np.asarray(images[0].get_array())  # rcm_angle_deg.mean, projection; rows v_tis, columns lam
    np.testing.assert_allclose(z, [[1.5e-2, 1.5e-3, 1e-4], [1.5e-2, 1.5e-3, 1e-4]])


def test_cli_report_prints_the_table_and_writes_the_plots(tmp_path: pathlib.Path) -> None:
    _sweep(tmp_path)
    out = qpucm("sweep", "--report", str(tmp_path))
    assert out.returncode == 0, out.stderr
    assert "rcm_angle_deg.mean" in out.stdout and "hqp:daqp" in out.stdout
    for name in ("vs_lam.png", "vs_v_tis.png", "heatmap_lam_v_tis.png"):
        assert (tmp_path / "report" / name).stat().st_size > 10_000, name
    assert not (tmp_path / "report" / "vs_duration.png").exists()
    assert (tmp_path / "report" / "summary.md").read_text().startswith("| backend | robot | lam | v_tis |")
    out = qpucm("sweep", "--report", str(tmp_path), "--out", str(tmp_path))
    assert out.returncode == 2 and "--report: expected no SPEC, --out" in out.stderr
    assert json.loads((tmp_path / "sweep.json").read_text())["grid"] == ["lam", "v_tis", "duration"]


DECADE = """\
scenario = "paper-rcm-helix"
backends = ["projection"]
[grid]
lam = [0.5, 1.0, 2.0, 5.0]
v_tis = [0.002, 0.00201]
"""


def test_a_decade_is_a_log_axis_and_no_axis_has_offset_notation(tmp_path: pathlib.Path) -> None:
    spec = loads_spec(DECADE)
    cases = expand(spec)
    write_manifest(tmp_path, _manifest(spec, cases))
    for c in cases:
        record = _fake(c)
        record["metrics"]["pf_mm"] = {k: 10.0 + 1e3 * (c.params["v_tis"] - 0.002) for k in record["metrics"]["pf_mm"]}
        write_record(tmp_path, record)
    sweep = load_sweep(tmp_path)
    assert metric_vs_parameter(sweep, "lam").axes[-1].get_xscale() == "log"  # 0.5 to 5: one decade
    for fig in (metric_vs_parameter(sweep, "v_tis"), heatmap(sweep, "lam", "v_tis")):
        fig.canvas.draw()
        for ax in fig.axes:
            for axis in (ax.xaxis, ax.yaxis):
                assert axis.get_offset_text().get_text() == "", (ax.get_ylabel(), axis.get_offset_text().get_text())


def test_an_rcm_sweep_reports_no_lateral_error(tmp_path: pathlib.Path) -> None:
    spec = loads_spec(SPEC)
    cases = expand(spec)
    write_manifest(tmp_path, _manifest(spec, cases))
    for c in cases:
        record = _fake(c)
        record["metrics"]["ucm_lateral_mm"] = {k: 0.3 for k in record["metrics"]["ucm_lateral_mm"]}  # as on main
        write_record(tmp_path, record)
    sweep = load_sweep(tmp_path)
    assert "ucm_lateral_mm.max" not in sweep.metrics and "ucm_lateral_mm" not in summary(sweep)
