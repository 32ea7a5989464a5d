"""Bad input raises a ValueError naming the argument, before any computation."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import qpucm
from qpucm.paths import Line, Polyline


def _scenario(**overrides: object) -> qpucm.Scenario:
    return qpucm.scenarios.load("paper-rcm-helix", **overrides)


@pytest.mark.parametrize(
    "make,argument",
    [
        (lambda: qpucm.StraightTool(0.0), "length"),
        (lambda: qpucm.StraightTool(-0.1), "length"),
        (lambda: qpucm.CurvedTool(-0.01, 0.02), "radius"),
        (lambda: qpucm.CurvedTool(0.0, 0.02), "radius"),
        (lambda: qpucm.CurvedTool(0.01, 0.0), "arc_length"),
        (lambda: qpucm.CurvedTool(0.01, 1.0), "arc_length"),
        (lambda: qpucm.SplineTool([[0, 0, 0], [0, 0, 0]]), "points"),
        (lambda: _scenario(d_min=1.3e-3), "d_max"),
        (lambda: _scenario(d_min=1e-3, d_max=1e-3), "d_max"),
        (lambda: _scenario(d_cri=1e-3), "d_cri"),
        (lambda: _scenario(v_tis=0.0), "v_tis"),
        (lambda: _scenario(v_tis=-1e-3), "v_tis"),
        (lambda: _scenario(beta=0.0), "beta"),
        (lambda: _scenario(beta=3.0), "beta"),
        (lambda: _scenario(lam=0.0), "lam"),
        (lambda: _scenario(dt=float("nan")), "dt"),
        (lambda: _scenario(mode="both"), "mode"),
        (lambda: _scenario(gains=1.0), "gains"),
        (lambda: Polyline([[0, 0, 0], [0, 0, 0]]), "points"),
        (lambda: Line([0, 0, 0], [0, 0, 0]), "end"),
        (lambda: Polyline([[0, 0, 0], [np.nan, 0, 0]]), "points"),
        (lambda: _scenario(start=pin.SE3(np.eye(3), np.array([np.nan, 0.0, 0.0]))), "start"),
        (lambda: _scenario(incision=np.full((4, 4), np.nan)), "incision"),
        (lambda: qpucm.RCMTask(qpucm.StraightTool(0.1), [0.0, np.inf, 0.0]), "incision_point"),
        (lambda: qpucm.scenarios.load("no-such-scenario"), "name"),
        (lambda: qpucm.Controller(_scenario(), backend="magic"), "backend"),
        (lambda: qpucm.Controller(_scenario(), projector="fast"), "projector"),
        (lambda: qpucm.Controller(_scenario(), robot="kuka"), "robot"),
        (lambda: qpucm.Controller(_scenario(), backend="hqp", solver="cplex"), "solver"),
        (lambda: qpucm.Controller(_scenario(), backend="hqp", projector="paper"), "projector"),
        (lambda: qpucm.Controller(_scenario(), solver="daqp"), "solver"),
    ],
)
def test_bad_input_raises_a_value_error_naming_the_argument(make: object, argument: str) -> None:
    with pytest.raises(ValueError, match=rf"^{argument}: expected") as info:
        make()  # type: ignore[operator]
    assert isinstance(info.value, qpucm.QpucmError)


def test_nan_in_the_state_is_refused_by_step() -> None:
    ctrl = qpucm.Controller(_scenario())
    bad = pin.SE3(np.eye(3), np.array([0.0, np.nan, 0.0]))
    with pytest.raises(ValueError, match="^state: expected"):
        ctrl.step(bad)


def test_unknown_backend_lists_the_valid_ones() -> None:
    with pytest.raises(qpucm.UnknownNameError) as info:
        qpucm.simulate(_scenario(), backend="hqp-typo")  # type: ignore[arg-type]
    assert "projection" in str(info.value)
    assert info.value.valid == list(qpucm.BACKENDS)
