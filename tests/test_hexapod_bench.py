"""The paper's experiments (sec. 7.2-7.3) on the paper's robot: the three ``bench-*`` scenarios on the
hexapod model, with both backends, run to the end of their path within the data-sheet travel, without
and with the 20 Hz camera (issue 14, item 2; the geometry is chosen in ``qpucm.scenarios``).

The camera is that of ``scripts/camera_report.py``: 20 Hz, 0.05 mm and 0.05 deg of noise (std per
axis), 50 ms of latency; the inside phase starts when the measured tip is within 0.3 mm of the
incision and the measured angle below 0.5 deg (the defaults lie below the noise).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

import qpucm
from qpucm import PoseSensor

BENCH = ["bench-rcm-spiral", "bench-ucm-spiral-straight", "bench-ucm-spiral-curved"]
BACKENDS = ["projection", "hqp"]
CAMERA = {"rate": 20.0, "position_noise": 0.05e-3, "orientation_noise": math.radians(0.05), "latency": 0.05}
TOLERANCES = {"approach_tolerance": 3e-4, "angle_tolerance": math.radians(0.5)}


def _check(r: qpucm.Result) -> None:
    m = r.metrics
    assert r.completed and m["outcome"] == "completed", m["stop_reason"]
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


def test_the_curved_tools_insertion_is_a_slide_through_the_incision_without_rotation() -> None:
    sc = qpucm.scenarios.load("bench-ucm-spiral-curved")
    tool, rMe = sc.tool, sc.incision.inverse() * sc.start
    assert np.linalg.norm(rMe.act(tool.tip)) < 1e-12  # the start: the tip at O_r
    L, arc = tool.length, qpucm.scenarios.BENCH_CURVED_INSERTION
    for u in np.linspace(0.0, arc, 7):
        tip = sc.path.point(u)  # the slide's points are spaced by arc length u along the tool
        moved = pin.SE3(rMe.rotation, rMe.translation + tip)  # the start pose translated by the tip's motion
        assert np.linalg.norm(moved.act(tool.point(L - u))) < 1e-6  # O_r on the tool, at arc length L - u
