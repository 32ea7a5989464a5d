"""Closed loop: the outside phase converges at the rates set by lambda and gamma (Fig 12)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import qpucm


def _outside(lam: float, gamma: float) -> qpucm.Trajectory:
    r = qpucm.simulate(qpucm.scenarios.load("paper-outside", lam=lam, gamma=gamma))
    assert r.completed
    return r.trajectory


def _slope(t: np.ndarray, y: np.ndarray, keep: np.ndarray | None = None) -> float:
    """Exponential rate of ``y(t)`` fitted over 0.5 s < t < 4 s (and ``keep``)."""
    sel = (t > 0.5) & (t < 4.0) & (True if keep is None else keep)
    return float(np.polyfit(t[sel], np.log(y[sel]), 1)[0])


@pytest.mark.parametrize("lam,gamma", [(1.0, 1.0), (2.0, 1.0), (2.0, 0.5), (0.5, 0.5)])
def test_errors_decay_exponentially_at_lambda_and_gamma(lam: float, gamma: float) -> None:
    tr = _outside(lam, gamma)
    out = tr.phase == "outside"
    assert np.all(tr.status[out] != "saturated")
    # alignment is the primary task: ||e_rcm|| = sin(angle) decays exactly at lambda
    assert _slope(tr.t[out], np.sin(np.radians(tr.rcm_angle_deg[out]))) == pytest.approx(-lam, rel=0.02)
    # with lambda >= gamma the approach (secondary) is feasible in the null space: rate gamma
    assert _slope(tr.t[out], tr.e_app_mm[out]) == pytest.approx(-gamma, rel=0.02)


def test_a_larger_gamma_approaches_faster_and_keeps_the_alignment_rate() -> None:
    """With gamma > lambda the lateral part of e_app (|V_er| sin(angle)) is tied to the
    alignment, so the approach cannot decay at gamma everywhere; it is still faster."""
    slow, fast = _outside(0.5, 0.5), _outside(0.5, 2.0)
    for tr in (slow, fast):
        out = tr.phase == "outside"
        free = tr.status[out] != "saturated"  # a saturated twist is scaled down as a whole
        assert _slope(tr.t[out], np.sin(np.radians(tr.rcm_angle_deg[out])), free) == pytest.approx(-0.5, rel=0.02)
    t_reach = [tr.t[np.argmax(tr.e_app_mm < 1.0)] for tr in (slow, fast)]
    assert t_reach[1] < 0.9 * t_reach[0]


def test_rcm_task_alone_drives_its_error_down() -> None:
    sc = qpucm.scenarios.load("paper-outside")
    task = qpucm.RCMTask(sc.tool, sc.incision, lam=1.0)
    h = qpucm.ProjectionHierarchy()
    oMe = sc.start
    errors = []
    for _ in range(200):
        rec = task.evaluate(qpucm.Kinematics(oMe))
        errors.append(np.linalg.norm(rec.error))
        oMe = oMe * pin.exp6(h.solve([rec]).velocity * 0.01)
    assert np.all(np.diff(errors) < 0)
    assert errors[-1] == pytest.approx(errors[0] * np.exp(-2.0), rel=0.02)
