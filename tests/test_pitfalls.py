"""docs/design.md's numerical pitfalls: each test fails without its remedy."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import qpucm
from qpucm.hierarchy import Damping, ProjectionHierarchy
from qpucm.paths import Line, Polyline, concat
from qpucm.tasks import TaskRecord, UCMWeight

PLAIN = Damping(rcond=1e-15, atol=0.0, threshold=0.0, max_damping=0.0)
INCISION = pin.SE3.Identity()


def _curved_states(n: int = 5) -> list[pin.SE3]:
    rng = np.random.default_rng(0)
    tool = qpucm.CurvedTool(0.025, 0.04)
    start = qpucm.aligned_start(tool, INCISION, offset=-5e-3)
    return [start * pin.exp6(rng.normal(size=6) * np.r_[1e-4, 1e-4, 1e-4, 1e-3, 1e-3, 1e-3]) for _ in range(n)]


def test_alignment_rows_are_reduced_to_the_two_well_posed_ones() -> None:
    tool = qpucm.CurvedTool(0.025, 0.04)
    rcm = qpucm.RCMTask(tool, INCISION)
    pf = qpucm.PathFollowingTask(tool, INCISION, Line([0, 0, 0], [0, 0.02, 0]))
    for oMe in _curved_states():
        L, e = rcm.jacobian(oMe), rcm.error(oMe)
        s = np.linalg.svd(L, compute_uv=False)
        assert 0 < s[2] < 1e-2 * s[0]  # the tiny but non-zero third singular value
        pf_rec = pf.evaluate(qpucm.Kinematics(oMe))
        # without the remedy: three rows, plain pseudo-inverse -> the secondary solve explodes
        v_full = ProjectionHierarchy("exact", PLAIN).solve([TaskRecord("rcm", e, L, -e), pf_rec]).velocity
        assert np.linalg.norm(v_full[:3]) > 1.0  # metres per second
        # with it: bounded, and the path task is met exactly
        rec = rcm.evaluate(qpucm.Kinematics(oMe))
        assert rec.rows == 2
        v = ProjectionHierarchy("exact", PLAIN).solve([rec, pf_rec]).velocity
        assert np.linalg.norm(v[:3]) < 0.05
        np.testing.assert_allclose(pf_rec.jacobian @ v, pf_rec.target, atol=1e-12)
        np.testing.assert_allclose(rec.jacobian @ v, rec.target, atol=1e-12)


def _tip_at_incision(depth: float) -> tuple[qpucm.Scenario, pin.SE3]:
    tool = qpucm.StraightTool(0.1)
    # a path that starts sideways, with no straight insertion first
    path = Line([0, 0, 0], [2e-3, 2e-3, 0])
    sc = qpucm.Scenario(tool=tool, incision=INCISION, path=path, start=qpucm.aligned_start(tool, INCISION))
    return sc, qpucm.aligned_start(tool, INCISION, offset=-depth)


def test_tip_at_the_incision_is_damped_not_a_jump() -> None:
    sc, oMe = _tip_at_incision(1e-5)
    ctrl = qpucm.Controller(sc)
    ctrl.phase = "inside"
    rec_rcm = ctrl.rcm.evaluate(qpucm.Kinematics(oMe))
    rec_pf = ctrl.path_following.evaluate(qpucm.Kinematics(oMe))
    # without damping the first inside step asks for a huge rotation
    v_plain = ProjectionHierarchy("exact", PLAIN).solve([rec_rcm, rec_pf]).velocity
    assert np.linalg.norm(v_plain[3:]) > 50.0  # rad/s
    v = ProjectionHierarchy("exact").solve([rec_rcm, rec_pf]).velocity
    assert np.linalg.norm(v[3:]) < 2.0
    cmd = ctrl.step(oMe)
    assert cmd.status in ("damped", "saturated") and any("damped" in n for n in cmd.notes)


def test_a_path_that_starts_sideways_is_survived() -> None:
    sc, _ = _tip_at_incision(0.0)
    r = qpucm.simulate(sc.replace(duration=20.0))
    assert r.completed
    assert np.all(np.isfinite(r.trajectory.twist))
    assert np.abs(r.trajectory.twist[:, :3]).max() <= sc.max_linear_speed + 1e-12
    assert r.metrics["rcm_angle_deg"]["max"] < 0.05


def test_sharp_corners_are_handed_over_not_stalled_at() -> None:
    tool = qpucm.StraightTool(0.1)
    depth = 13e-3
    square = Polyline(
        [[0, depth, 0], [1e-3, depth, 0], [1e-3, depth, 1e-3], [-1e-3, depth, 1e-3], [-1e-3, depth, -1e-3]]
    )
    path = concat(Line([0, 0, 0], [0, depth, 0]), square)
    sc = qpucm.Scenario(tool=tool, incision=INCISION, path=path, start=qpucm.aligned_start(tool, INCISION))
    r = qpucm.simulate(sc.replace(duration=30.0))
    assert r.completed
    # it reached the end in about the time the length takes at v_tis (no stall)
    inside_time = r.metrics["inside_steps"] * sc.dt
    assert inside_time < 1.1 * path.length / sc.v_tis
    assert r.metrics["pf_mm"]["max"] < 0.1


def test_ucm_weight_is_continuous_at_d_min_and_d_max() -> None:
    w = UCMWeight(1e-3, 1.25e-3)
    for d in (1e-3, 1.25e-3):
        assert abs(w(d + 1e-12) - w(d - 1e-12)) < 1e-9
    paper = UCMWeight(1e-3, 1.25e-3, kind="paper", sigma_step=-4000.0)
    assert abs(paper(1.25e-3 - 1e-12) - paper(1.25e-3 + 1e-12)) > 0.1  # the printed eq 43 jumps


def test_ucm_command_is_continuous_and_free_in_the_free_region() -> None:
    sc = qpucm.scenarios.load("bench-ucm-spiral-straight")
    ctrl = qpucm.Controller(sc)
    ctrl.phase = "inside"
    aligned = qpucm.aligned_start(sc.tool, sc.incision, offset=-5e-3)

    # translate the tool sideways: ||d_rcm|| equal to the given distance
    def at(d: float) -> pin.SE3:
        return pin.SE3(np.eye(3), np.array([d, 0.0, 0.0])) * aligned

    twists = {}
    for d in (sc.d_min - 1e-9, sc.d_min + 1e-9, sc.d_max - 1e-9, sc.d_max + 1e-9):
        ctrl.path_following.reset()
        twists[d] = ctrl.step(at(d)).velocity
    keys = list(twists)
    assert np.linalg.norm(twists[keys[0]] - twists[keys[1]]) < 1e-6
    assert np.linalg.norm(twists[keys[2]] - twists[keys[3]]) < 1e-6
    # in the free region the tool is free: the command is the path task's alone
    ctrl.path_following.reset()
    oMe = at(0.5 * sc.d_min)
    pf = ctrl.path_following.evaluate(qpucm.Kinematics(oMe))
    ctrl.path_following.reset()
    v = ctrl.step(oMe).velocity
    np.testing.assert_allclose(v, ProjectionHierarchy("exact").solve([pf]).velocity, atol=1e-15)


@pytest.mark.parametrize("name", ["paper-rcm-helix"])
def test_paper_projector_stalls_where_the_exact_one_does_not(name: str) -> None:
    sc = qpucm.scenarios.load(name, duration=40.0)
    exact = qpucm.simulate(sc)
    paper = qpucm.simulate(sc, projector="paper")
    assert exact.completed and exact.metrics["pf_mm"]["median"] < 0.01
    assert paper.metrics["pf_mm"]["median"] > 0.1  # the tip sits off the path (docs/design.md)
