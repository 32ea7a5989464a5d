"""The paper's simulation tables, reproduced with stated tolerances (README shows them side by side).

Tolerances (issue 2): Table II with projector="exact": RCM angle mean <= 0.001 deg and path
error median <= 0.01 mm for every lam; Table III: lateral error never above d_cri = 1.5 mm and
path error median <= 0.05 mm for every lam.
"""

from __future__ import annotations

import pytest

import qpucm


@pytest.mark.parametrize("lam", [0.1, 1.0, 10.0])
def test_table_ii_rcm_helix(lam: float) -> None:
    r = qpucm.simulate(qpucm.scenarios.load("paper-rcm-helix", lam=lam))
    m = r.metrics
    assert r.completed
    assert m["rcm_angle_deg"]["mean"] <= 0.001
    assert m["pf_mm"]["median"] <= 0.01
    paper = r.scenario.paper
    assert paper is not None
    # as good as the paper's simulation or better (it prints 3 decimals: 0 means < 0.0005)
    assert m["rcm_angle_deg"]["mean"] <= paper.by_variant[lam]["rcm_angle_deg.mean"] + 0.0005
    assert m["pf_mm"]["median"] < paper.by_variant[lam]["pf_mm.median"]


@pytest.mark.parametrize("lam", [0.1, 1.0, 10.0])
def test_table_iii_ucm_murocs(lam: float) -> None:
    sc = qpucm.scenarios.load("paper-ucm-murocs", lam=lam)
    r = qpucm.simulate(sc)
    m = r.metrics
    assert r.completed
    inside = r.trajectory.phase == "inside"
    assert r.trajectory.d_rcm_mm[inside].max() <= 1e3 * sc.d_cri
    assert m["pf_mm"]["median"] <= 0.05
    # the tool does use the hole: it leaves the free region
    assert m["ucm_lateral_mm"]["max"] > 1e3 * sc.d_min


@pytest.mark.parametrize("name", ["bench-rcm-spiral", "bench-ucm-spiral-straight", "bench-ucm-spiral-curved"])
def test_bench_scenarios_run_to_the_end_of_their_path(name: str) -> None:
    sc = qpucm.scenarios.load(name)
    r = qpucm.simulate(sc)
    assert r.completed
    assert r.trajectory.progress[-1] == pytest.approx(sc.path.length, abs=1e-9)
    if sc.mode == "ucm":
        inside = r.trajectory.phase == "inside"
        assert r.trajectory.d_rcm_mm[inside].max() <= 1e3 * sc.d_cri
