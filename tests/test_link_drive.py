"""``qpucm drive`` against ``qpucm serve-sim`` over loopback: the same metrics as in-process ``simulate``.

Lock-step mode (the server integrates one control period per command, exactly as ``simulate``
does) must agree within 1 %; real-time mode (1 kHz integration, states at 200 Hz, the controller
on its own 100 Hz clock) within a looser, stated tolerance (5x, and Table II's bounds).
"""

from __future__ import annotations

import json
import math
import pathlib
import subprocess
from collections.abc import Iterator
from typing import Any

import pytest
from link_support import COMMAND, ServerProcess

import qpucm

CAMERA = ["--camera-rate", "20", "--camera-noise-mm", "0.05", "--camera-noise-deg", "0.05", "--camera-latency", "0.05"]
# with 0.05 mm of noise the measured tip is never within the default 10 um of the incision
TOLERANCES = {"approach_tolerance": 3e-4, "angle_tolerance": math.radians(0.5)}
COMPARED = [(m, s) for m in ("rcm_angle_deg", "pf_mm") for s in ("median", "mean", "max")]


@pytest.fixture(scope="module")
def lockstep(tmp_path_factory: pytest.TempPathFactory) -> Iterator[ServerProcess]:
    srv = ServerProcess(tmp_path_factory.mktemp("lockstep") / "serve.log", "--lockstep")
    yield srv
    assert srv.stop() == 0


def _drive(port: int, out: pathlib.Path, *args: str) -> tuple[int, dict[str, Any], str]:
    p = subprocess.run(
        [*COMMAND, "drive", *args, "--port", str(port), "--out", str(out)], capture_output=True, text=True, timeout=300
    )
    metrics = json.loads((out / "metrics.json").read_text()) if (out / "metrics.json").exists() else {}
    return p.returncode, metrics, p.stdout + p.stderr


def _close(a: dict[str, Any], b: dict[str, Any], rel: float) -> None:
    for m, s in COMPARED:
        assert a[m][s] == pytest.approx(b[m][s], rel=rel, abs=1e-12), (m, s, a[m][s], b[m][s])


def test_lockstep_drive_gives_the_metrics_of_simulate(lockstep: ServerProcess, tmp_path: pathlib.Path) -> None:
    code, metrics, out = _drive(lockstep.port, tmp_path, "paper-rcm-helix")
    assert code == 0, out
    assert "over the link: ours / paper" in out
    ref = qpucm.simulate(qpucm.scenarios.load("paper-rcm-helix")).metrics
    assert metrics["completed"] and metrics["steps"] == ref["steps"]
    _close(metrics, ref, rel=0.01)
    for name in ("run.json", "timeseries.csv", "path_3d.png", "errors.png"):
        assert (tmp_path / name).stat().st_size > 50


def test_camera_feedback_over_the_link_is_the_in_process_sensor(
    lockstep: ServerProcess, tmp_path: pathlib.Path
) -> None:
    code, metrics, out = _drive(
        lockstep.port, tmp_path, "paper-rcm-helix", *CAMERA, "--approach-tolerance", "0.3", "--angle-tolerance", "0.5",
    )  # fmt: skip
    assert code == 0, out
    sensor = qpucm.PoseSensor(20.0, 0.05e-3, math.radians(0.05), 0.05, seed=0)
    ref = qpucm.simulate(qpucm.scenarios.load("paper-rcm-helix", **TOLERANCES), sensor=sensor).metrics
    assert metrics["steps"] == ref["steps"]
    _close(metrics, ref, rel=0.01)


def test_lockstep_on_the_hexapod_with_the_hqp_backend(lockstep: ServerProcess, tmp_path: pathlib.Path) -> None:
    srv = ServerProcess(tmp_path / "hexapod.log", "--lockstep", "--robot", "hexapod")
    try:
        args = ("paper-rcm-helix", "--robot", "hexapod", "--backend", "hqp", "--duration", "12")
        code, metrics, out = _drive(srv.port, tmp_path, *args)
        assert code == 1, out  # 12 s do not reach the end of the path
        sc = qpucm.scenarios.load("paper-rcm-helix", duration=12)
        ref = qpucm.simulate(sc, backend="hqp", robot="hexapod").metrics
        assert metrics["steps"] == ref["steps"] and metrics["inside_steps"] == ref["inside_steps"] > 100
        _close(metrics, ref, rel=0.01)
        assert metrics["joint_limit_violation"] == 0.0
    finally:
        srv.stop()


def test_real_time_drive_reaches_the_end_with_the_accuracy_of_simulate(tmp_path: pathlib.Path) -> None:
    # 1 kHz, states at 200 Hz; a 0.2 s watchdog and 20-period deadlines ride out the scheduling hiccups of a
    # loaded 2-core machine (the fault tests check the default watchdog)
    srv = ServerProcess(tmp_path / "rt.log", "--watchdog", "0.2")
    try:
        code, metrics, out = _drive(srv.port, tmp_path, "paper-rcm-helix", "--deadline-periods", "20")
    finally:
        srv.stop()
    assert code == 0, out
    ref = qpucm.simulate(qpucm.scenarios.load("paper-rcm-helix")).metrics
    # the state is up to one state period old and commands land between control ticks: the typical
    # errors grow (1.6x measured on a quiet machine, 3x with two CPU hogs beside) but stay within 5x and
    # within the README's Table II bounds; a scheduling hiccup shows in the maxima only (bounded: no divergence)
    for m in ("rcm_angle_deg", "pf_mm"):
        for s in ("median", "mean"):
            assert metrics[m][s] <= 5 * ref[m][s] + 1e-9, (m, s, metrics[m][s], ref[m][s])
    assert metrics["rcm_angle_deg"]["mean"] <= 0.001 and metrics["pf_mm"]["median"] <= 0.01
    assert metrics["rcm_angle_deg"]["max"] <= 0.01 and metrics["pf_mm"]["max"] <= 0.05
    assert abs(metrics["steps"] - ref["steps"]) <= 0.05 * ref["steps"]
