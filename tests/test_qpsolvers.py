"""The cascade through qpsolvers (``qpsolvers:NAME``): names, errors, the backend strings, the
command line, and the interior-point solvers of the dev extra on the random inequality stacks."""

from __future__ import annotations

import numpy as np
import pytest
from test_hqp import INFEASIBLE
from test_hqp_inequality import STACKS, _measures

import qpucm
from qpucm.backend_options import backend_label, parse_backend
from qpucm.cli import build_parser, main
from qpucm.errors import InvalidArgumentError, UnknownNameError
from qpucm.hierarchy.hierarchical_qp import HierarchicalQP
from qpucm.hierarchy.hqp import SOLVERS, Level, solver_names

DEV_EXTRA = ("qpsolvers:clarabel", "qpsolvers:piqp")  # pyproject.toml's dev extra: interior point


def test_the_dev_extra_solvers_are_installed_and_listed_after_the_native_ones() -> None:
    names = solver_names()
    assert names[: len(SOLVERS)] == SOLVERS
    assert set(DEV_EXTRA) <= set(names), "pip install -e .[dev] installs clarabel and piqp"
    assert all(n.startswith("qpsolvers:") for n in names[len(SOLVERS) :])


@pytest.mark.parametrize("name", ["qpsolvers:gurobi", "qpsolvers:", "qpsolvers:Clarabel", "clarabel"])
def test_a_solver_not_installed_is_an_error_listing_the_installed_ones(name: str) -> None:
    with pytest.raises(UnknownNameError) as err:
        HierarchicalQP(name)
    assert err.value.argument == "solver" and err.value.valid == list(solver_names())
    for valid in solver_names():
        assert repr(valid) in str(err.value)


def test_the_backend_strings_take_a_qpsolvers_solver() -> None:
    options = parse_backend("hqp:qpsolvers:clarabel")
    assert options == {"backend": "hqp", "solver": "qpsolvers:clarabel"}
    assert backend_label(options) == "hqp:qpsolvers:clarabel"
    with pytest.raises(InvalidArgumentError, match="hqp:SOLVER with one of .*qpsolvers:piqp") as err:
        parse_backend("hqp:qpsolvers:gurobi", "backends")
    assert err.value.argument == "backends"


@pytest.mark.parametrize("solver", DEV_EXTRA)
def test_the_controller_and_simulate_take_a_qpsolvers_solver(solver: str) -> None:
    sc = qpucm.scenarios.load("paper-rcm-helix")
    ctrl = qpucm.Controller(sc, backend="hqp", solver=solver)
    assert ctrl.backend.solver == solver
    r = qpucm.simulate(sc.replace(duration=0.3), backend="hqp", solver=solver)
    ref = qpucm.simulate(sc.replace(duration=0.3), backend="hqp")
    assert r.solver == solver and len(r.trajectory) == len(ref.trajectory)
    np.testing.assert_allclose(r.trajectory.e_app_mm, ref.trajectory.e_app_mm, rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize("solver", DEV_EXTRA)
def test_interior_point_solvers_agree_with_daqp_hierarchical_on_random_stacks(solver: str) -> None:
    """The 80 random stacks of inequality and equality levels under an often active box (where
    the ProxQP cascade may fail a few): every one solved, residuals, violations and ``x`` 1e-6
    relative to DAQP's hierarchical mode (1e-9 was measured)."""
    daqp, qp = HierarchicalQP("daqp-hierarchical"), HierarchicalQP(solver)
    for levels, hard in STACKS:
        a, b = daqp.solve(levels, hard), qp.solve(levels, hard)
        assert a.ok and b.ok, b.message
        for lv, ma, mb in zip(levels, _measures(levels, a.x), _measures(levels, b.x), strict=True):
            assert np.linalg.norm(ma - mb) <= 1e-6 * (1.0 + np.linalg.norm(lv.target) + np.linalg.norm(mb)), lv.name
        assert np.linalg.norm(a.x - b.x) <= 1e-6 * (1.0 + np.linalg.norm(b.x))


@pytest.mark.parametrize("case", sorted(INFEASIBLE))
@pytest.mark.parametrize("solver", DEV_EXTRA)
def test_infeasible_hard_constraints_are_reported_infeasible(solver: str, case: str) -> None:
    rng = np.random.default_rng(3)
    levels = [Level("a", rng.normal(size=(2, 6)), rng.normal(size=2))]
    res = HierarchicalQP(solver).solve(levels, INFEASIBLE[case])
    assert res.status == "infeasible" and "(the hard constraints are infeasible)" in res.message, res.message


def test_qpucm_solvers_lists_every_installed_solver(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["solvers"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == list(solver_names())
    assert lines[0].startswith("daqp-hierarchical") and "(the default)" in lines[0]
    assert sum("(the default)" in line for line in lines) == 1
    clarabel = next(line for line in lines if line.startswith("qpsolvers:clarabel"))
    assert "clarabel through qpsolvers (qpucm's tolerances)" in clarabel


def test_the_solver_option_takes_a_qpsolvers_solver_and_lists_the_installed_ones(
    capsys: pytest.CaptureFixture[str],
) -> None:
    for command in ("run", "drive"):
        args = build_parser().parse_args([command, "paper-rcm-helix", "--solver", "qpsolvers:piqp"])
        assert args.solver == "qpsolvers:piqp"
    with pytest.raises(SystemExit) as exit_:
        main(["run", "--solver", "qpsolvers:clarbel"])
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert "invalid choice: 'qpsolvers:clarbel'" in err and "qpsolvers:piqp" in err
    assert "did you mean qpsolvers:clarabel?" in err
