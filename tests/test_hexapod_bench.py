"""The paper's experiments (sec. 7.2-7.3) on the paper's robot: the three ``bench-*`` scenarios on the
hexapod model, with both backends, run to the end of their path within the data-sheet travel, without
and with the 20 Hz camera (issue 14, item 2; the geometry is chosen in ``qpucm.scenarios``).

The camera is that of ``scripts/camera_report.py``: 20 Hz, 0.05 mm and 0.05 deg of noise (std per
axis), 50 ms of latency; the inside phase starts when the measured tip is within 0.3 mm of the
incision and the measured angle below 0.5 deg (the defaults lie below the noise).
"""

from __future__ import annotations

import math

import pytest

import qpucm
from qpucm import PoseSensor

BENCH = ["bench-rcm-spiral", "bench-ucm-spiral-straight", "bench-ucm-spiral-curved"]
BACKENDS = ["projection", "hqp"]
CAMERA = {"rate": 20.0, "position_noise": 0.05e-3, "orientation_noise": math.radians(0.05), "latency": 0.05}
TOLERANCES = {"approach_tolerance": 3e-4, "angle_tolerance": math.radians(0.5)}


def _check(r: qpucm.Result) -> None:
    m = r.metrics
    assert r.completed and m["status"] == "completed", m["stop_reason"]
    assert r.trajectory.progress[-1] == pytest.approx(r.scenario.path.length, abs=1e-9)
    assert m["joint_limit_violation"] == 0.0


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("name", BENCH)
def test_bench_scenario_on_the_hexapod_reaches_its_end_within_the_travel(name: str, backend: str) -> None:
    sc = qpucm.scenarios.load(name)
    r = qpucm.simulate(sc, backend=backend, robot="hexapod")  # type: ignore[arg-type]
    _check(r)
    if sc.mode == "ucm":
        inside = r.trajectory.phase == "inside"
        assert r.trajectory.d_rcm_mm[inside].max() <= 1e3 * sc.d_cri


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("name", BENCH)
def test_bench_scenario_on_the_hexapod_with_the_camera(name: str, backend: str) -> None:
    sc = qpucm.scenarios.load(name, **TOLERANCES)
    r = qpucm.simulate(sc, backend=backend, robot="hexapod", sensor=PoseSensor(**CAMERA, seed=1))  # type: ignore[arg-type]
    _check(r)
    if sc.mode == "ucm" and backend == "hqp":  # its wall is a hard constraint (on the measured pose)
        inside = r.trajectory.phase == "inside"
        assert r.trajectory.d_rcm_mm[inside].max() <= 1e3 * sc.d_cri
