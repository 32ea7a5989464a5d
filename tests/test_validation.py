"""Bad input raises a ValueError naming the argument, before any computation."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import qpucm
from qpucm.paths import Helix, Line, Path, Polyline, Spiral, concat, text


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
        (lambda: _scenario(d_min=1.3e-3), "d_min"),  # the value changed is blamed, not the one kept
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


# (id, make, the argument named, fragments of the message): plausibility ceilings and budgets, refused
# before any work with the unit, and a hint where the value reads as another unit
IMPLAUSIBLE = [
    ("dt-tiny", lambda: _scenario(dt=1e-12), "dt", ["a control period in [1e-05, 1] s"]),
    ("dt-in-ms", lambda: _scenario(dt=10.0), "dt", ["in [1e-05, 1] s", "is 10 in ms? that is 0.01 s"]),
    ("steps", lambda: _scenario(duration=200.0).replace(dt=1e-5), "dt", ["duration / 10^7 = 2e-05 s"]),
    ("steps-both", lambda: _scenario(dt=1e-5, duration=1e3, lam=2.0).replace(duration=1e4), "duration", ["10^7"]),
    ("v_tis-in-mm/s", lambda: _scenario(v_tis=1.5), "v_tis", ["<= 0.1 m/s", "is 1.5 in mm/s? that is 0.0015 m/s"]),
    ("v_tis-2", lambda: _scenario(v_tis=2.0), "v_tis", ["a tissue speed <= 0.1 m/s"]),
    ("lam-huge", lambda: _scenario(lam=1e308), "lam", ["an alignment gain <= 1000 1/s"]),
    ("gamma-huge", lambda: _scenario(gamma=1e308), "gamma", ["<= 1000 1/s"]),
    ("beta-huge", lambda: _scenario(beta=-1e308), "beta", [">= -1000 1/s"]),
    ("speed-huge", lambda: _scenario(max_linear_speed=1e308), "max_linear_speed", ["<= 1 m/s"]),
    ("angular-in-deg", lambda: _scenario(max_angular_speed=90.0), "max_angular_speed", ["is 90 in deg/s?"]),
    ("d_min-in-mm", lambda: _scenario(d_min=1.0), "d_min", ["a UCM radius <= 0.05 m", "is 1 in mm?"]),
    ("d_min>d_max", lambda: _scenario(d_min=2e-3), "d_min", ["a distance < d_max = 0.00125 m"]),
    ("d_max>d_cri", lambda: _scenario(d_max=2e-3), "d_max", ["a distance <= d_cri = 0.0015 m"]),
    ("int-overflow", lambda: _scenario(lam=10**400), "lam", ["a finite real number"]),
    ("helix-radius", lambda: Helix(radius=1e308, pitch=0.0, turns=1), "radius", ["a radius <= 1000 m"]),
    ("helix-turns", lambda: Helix(radius=2e-3, pitch=0.0, turns=1e9), "turns", ["a number of turns <= 10000"]),
    ("helix-vertices", lambda: Helix(radius=2e-3, pitch=0.0, turns=1e4), "turns", ["at most 10^6 vertices"]),
    ("spiral-turns", lambda: Spiral(radius=2e-3, turns=1e5), "turns", ["a number of turns <= 10000"]),
    ("resampled", lambda: Line([0, 0, 0], [1, 0, 0], ds=1e-9), "ds", ["at most 10^6 vertices"]),
    ("points", lambda: Path(np.zeros((10**6 + 1, 3))), "points", ["at most 10^6 points"]),
    ("far-points", lambda: Path([[0, 0, 0], [1e300, 0, 0]]), "points", ["within 1000 m"]),
    ("concat", lambda: concat(*[Line([0, 0, 0], [1, 0, 0], ds=2.5e-6)] * 3), "paths", ["10^6 vertices"]),
    ("text-long", lambda: text("a" * 101, 2e-3), "word", ["at most 100 characters"]),
    ("text-huge", lambda: text("H", 1e3), "height", ["at most 10^6 vertices"]),
]


@pytest.mark.parametrize(
    ("make", "argument", "fragments"),
    [c[1:] for c in IMPLAUSIBLE],
    ids=[c[0] for c in IMPLAUSIBLE],
)
def test_implausible_values_and_budgets_are_refused_naming_the_argument_and_the_unit(
    make: object, argument: str, fragments: list[str]
) -> None:
    with pytest.raises(ValueError, match=rf"^{argument}: expected") as info:
        make()  # type: ignore[operator]
    assert isinstance(info.value, qpucm.QpucmError)
    for fragment in fragments:
        assert fragment in str(info.value), str(info.value)


def test_a_spiral_of_almost_no_turns_is_a_radial_line_without_overflow() -> None:
    s = Spiral(radius=2e-3, turns=1e-300)
    assert s.length == pytest.approx(2e-3) and np.all(np.isfinite(s.points))


def test_every_builtin_scenario_is_within_the_limits() -> None:
    for name in qpucm.scenarios.names():
        sc = qpucm.scenarios.load(name)
        assert sc.duration / sc.dt <= qpucm.scenario.MAX_STEPS and len(sc.path.points) <= 10**6


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--v-tis", "1500"], "--v-tis: expected a tissue speed <= 0.1 m/s, got 1500 mm/s"),
        (["--d-min", "1000"], "--d-min: expected a UCM radius <= 0.05 m, got 1000 mm"),
        (["--d-min", "2"], "--d-min: expected a distance < d_max = 0.00125 m, got 2 mm"),
        (["--dt", "1e-12"], "--dt: expected a control period in [1e-05, 1] s, got 1e-12 s"),
    ],
    ids=["v_tis-1.5m/s", "d_min-1m", "d_min>d_max", "dt-tiny"],
)
def test_cli_run_refuses_an_implausible_option_naming_it(
    capsys: pytest.CaptureFixture[str], args: list[str], message: str
) -> None:
    """The options are in mm, mm/s (``--v-tis 2`` is 2 mm/s); a value beyond the plausible range names the
    option, the range and the unit it was typed in (``--d-min 1``, meant as mm, blamed d_max before)."""
    from qpucm.cli import main

    assert main(["run", "paper-ucm-murocs", *args]) == 2
    assert capsys.readouterr().err.strip() == f"qpucm: error: {message}"
