"""qpucm.pink: the incision tasks as Pink tasks and barrier, on the Panda.

Finite differences over ``pin.integrate`` against each Jacobian (Pink's convention ``J = de/dq``),
for a straight and a curved tool; the signs of Pink's ``J dq = -gain e`` and of the barrier; the
tasks closed-loop in ``pink.solve_ik``; the optional import.
"""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Callable

import numpy as np
import pinocchio as pin
import pytest

pink = pytest.importorskip("pink")

import qpucm  # noqa: E402
from qpucm.pink import PathFollowingTask, RCMTask, UCMTask, UCMWallBarrier  # noqa: E402
from qpucm.robots import Robot, place_for  # noqa: E402
from qpucm.scenario import aligned_start  # noqa: E402
from qpucm.tasks.task import orthonormal_complement  # noqa: E402

FRAME = "tool_mount"
#: the Panda placed for each scenario: a straight tool (helix), a curved one (μRoCS)
SCENARIOS = {"straight": "paper-rcm-helix", "curved": "paper-ucm-murocs"}
FD_STEP = 1e-6  # [rad] central differences
FD_TOL = 1e-6  # relative, Frobenius norm (the differences reach about 1e-9)
STATES = 8


def _placed(tool: str, depth: float = 10e-3) -> tuple[qpucm.Scenario, Robot, np.ndarray]:
    """The scenario, the Panda placed for it and a configuration with the tip ``depth`` [m] inside."""
    sc = qpucm.scenarios.load(SCENARIOS[tool])
    sc = sc.replace(start=aligned_start(sc.tool, sc.incision, offset=-depth))
    robot, q = place_for("panda", sc)
    return sc, robot, q


def _conf(robot: Robot, q: np.ndarray) -> pink.Configuration:
    return pink.Configuration(robot.model, robot.model.createData(), q)


def _fd(f: Callable[[pink.Configuration], np.ndarray], robot: Robot, q: np.ndarray) -> np.ndarray:
    """Central differences of ``f`` over ``pin.integrate(model, q, +-h e_i)``: column i is d f / d dq_i."""
    cols = []
    for i in range(robot.nv):
        dq = np.zeros(robot.nv)
        dq[i] = FD_STEP
        plus, minus = (_conf(robot, pin.integrate(robot.model, q, s * dq)) for s in (1.0, -1.0))
        cols.append((np.atleast_1d(f(plus)) - np.atleast_1d(f(minus))) / (2 * FD_STEP))
    return np.array(cols).T


def _relative(J: np.ndarray, J_ref: np.ndarray) -> float:
    assert J.shape == J_ref.shape, (J.shape, J_ref.shape)
    return float(np.linalg.norm(J - J_ref) / max(np.linalg.norm(J_ref), 1e-12))


def _states(robot: Robot, q0: np.ndarray, spread: float = 0.01) -> list[np.ndarray]:
    """Configurations around ``q0`` (the tool a few mm and degrees off the incision)."""
    rng = np.random.default_rng(3)
    return [q0 + spread * rng.normal(size=robot.nv) for _ in range(STATES)]


@pytest.fixture(params=list(SCENARIOS))
def tool(request: pytest.FixtureRequest) -> str:
    return str(request.param)


def test_rcm_jacobian_is_the_derivative_of_the_error_in_a_frozen_basis(tool: str) -> None:
    sc, robot, q0 = _placed(tool)
    task = RCMTask(FRAME, sc.tool, sc.incision)
    for q in _states(robot, q0):
        conf = _conf(robot, q)
        B = orthonormal_complement(task.task.geometry(conf.get_transform_frame_to_world(FRAME)).u_er)
        assert np.allclose(B.T @ task.task.error(conf.get_transform_frame_to_world(FRAME)), task.compute_error(conf))

        def frozen(c: pink.Configuration, B: np.ndarray = B) -> np.ndarray:
            return B.T @ task.task.error(c.get_transform_frame_to_world(FRAME))

        assert _relative(task.compute_jacobian(conf), _fd(frozen, robot, q)) < FD_TOL


def test_rcm_jacobian_against_the_error_itself(tool: str) -> None:
    """``compute_error``'s own differences add the turn of the basis, ``O(||e||)`` relative; the rate
    of ``||e||`` has none."""
    sc, robot, q0 = _placed(tool)
    task = RCMTask(FRAME, sc.tool, sc.incision)
    for q in _states(robot, q0):
        conf = _conf(robot, q)
        e, J = task.compute_error(conf), task.compute_jacobian(conf)
        e_norm = float(np.linalg.norm(e))
        assert 1e-3 < e_norm < 0.5  # misaligned: the test is not vacuous
        assert _relative(J, _fd(task.compute_error, robot, q)) < e_norm
        norm_rate = _fd(lambda c: np.array([np.linalg.norm(task.compute_error(c))]), robot, q)
        assert _relative((e @ J / e_norm)[None, :], norm_rate) < FD_TOL


def test_path_jacobian(tool: str) -> None:
    sc, robot, q0 = _placed(tool)
    task = PathFollowingTask(FRAME, sc.tool, sc.incision, sc.path, sc.v_tis, sc.beta)
    with pytest.raises(pink.exceptions.TargetNotSet):
        task.compute_error(_conf(robot, q0))
    for q in _states(robot, q0):
        conf = _conf(robot, q)
        task.update(conf, sc.dt)
        assert _relative(task.compute_jacobian(conf), _fd(task.compute_error, robot, q)) < FD_TOL


def test_wall_barrier_jacobian(tool: str) -> None:
    sc, robot, q0 = _placed(tool)
    barrier = UCMWallBarrier(FRAME, sc.tool, sc.incision, d_cri=5e-3)
    for q in _states(robot, q0):
        conf = _conf(robot, q)
        assert barrier.distance(conf) > 1e-4  # off the centre line, where the norm is differentiable
        assert _relative(barrier.compute_jacobian(conf), _fd(barrier.compute_barrier, robot, q)) < FD_TOL
        assert barrier.compute_barrier(conf)[0] == pytest.approx(5e-3 - 1e-6 - barrier.distance(conf))


def test_ucm_task_is_the_alignment_weighted_by_alpha_obs() -> None:
    sc, robot, q0 = _placed("curved")
    rcm = RCMTask(FRAME, sc.tool, sc.incision)
    ucm = UCMTask(FRAME, sc.tool, sc.incision, sc.d_min, sc.d_max)
    seen = set()
    for q in _states(robot, q0, spread=0.004):
        conf = _conf(robot, q)
        d = rcm.distances(conf)[0]
        w = ucm.task.weight(d)
        seen.add("free" if w == 0.0 else "full" if w == 1.0 else "between")
        assert np.array_equal(ucm.compute_jacobian(conf), rcm.compute_jacobian(conf))
        H, c = ucm.compute_qp_objective(conf)
        H_rcm, c_rcm = rcm.compute_qp_objective(conf)
        assert np.allclose(H, w**2 * H_rcm) and np.allclose(c, w**2 * c_rcm)
    assert len(seen) >= 2


def test_signs_follow_pinks_convention() -> None:
    """One ``solve_ik`` step: the alignment's error shrinks by about ``gain``; the tip moves by
    ``dt v_t``; a barrier keeps ``h >= (1 - gain dt) h`` to first order."""
    sc, robot, q0 = _placed("straight")
    dt = sc.dt
    conf = _conf(robot, q0 + 0.01 * np.random.default_rng(5).normal(size=robot.nv))
    rcm = RCMTask(FRAME, sc.tool, sc.incision, gain=0.5)
    e0 = np.linalg.norm(rcm.compute_error(conf))
    conf.integrate_inplace(pink.solve_ik(conf, [rcm], dt, solver="quadprog", damping=1e-9), dt)
    assert np.linalg.norm(rcm.compute_error(conf)) == pytest.approx(0.5 * e0, rel=0.05)

    path = PathFollowingTask(FRAME, sc.tool, sc.incision, sc.path, sc.v_tis, sc.beta)
    conf = _conf(robot, q0)
    record = path.update(conf, dt)
    tip0 = path.task.feature(conf.get_transform_frame_to_world(FRAME))
    conf.integrate_inplace(pink.solve_ik(conf, [path], dt, solver="quadprog", damping=1e-12), dt)
    moved = path.task.feature(conf.get_transform_frame_to_world(FRAME)) - tip0
    assert np.allclose(moved, dt * record.target, atol=1e-3 * sc.v_tis * dt)

    # the path pulls the tip sideways (a path 5 mm off to the side): the wall 0.5 mm away holds it
    sc_side, robot, q0 = _placed("straight", depth=5e-3)
    side = qpucm.paths.Line([0.0, 5e-3, 0.0], [5e-3, 5e-3, 0.0])
    conf = _conf(robot, q0)
    pull = PathFollowingTask(FRAME, sc.tool, sc.incision, side, v_tis=5e-3, beta=-50.0)
    wall = UCMWallBarrier(FRAME, sc.tool, sc.incision, d_cri=5e-4, margin=0.0, gain=0.5 / dt)
    h = [wall.compute_barrier(conf)[0]]
    for _ in range(200):
        pull.update(conf, dt)
        v = pink.solve_ik(conf, [pull], dt, solver="quadprog", barriers=[wall], damping=1e-9)
        conf.integrate_inplace(v, dt)
        h.append(wall.compute_barrier(conf)[0])
    # [m]: the first-order bound overshoots by the second order of the step that meets the wall (50 um)
    assert min(h) > -2e-6
    assert h[-1] >= 0.0
    assert min(h) < 0.1 * h[0]  # it did press on the wall


def _follow(
    sc: qpucm.Scenario, robot: Robot, q: np.ndarray, align: RCMTask, barriers: list[UCMWallBarrier]
) -> tuple[bool, np.ndarray, pink.Configuration]:
    """Pink along ``sc.path`` from ``q``: the alignment, the path and a posture task in ``solve_ik``
    with its configuration and velocity limits. Returns (the end reached, the per-step
    ``(RCM angle [deg], ||d_rcm|| [mm], ||d_pf|| [mm])``, the final configuration)."""
    conf = _conf(robot, q)
    path = PathFollowingTask(FRAME, sc.tool, sc.incision, sc.path, sc.v_tis, sc.beta)
    posture = pink.tasks.PostureTask(cost=1e-3, gain=0.01)
    posture.set_target(q)
    rows = []
    for _ in range(int(sc.duration / sc.dt)):
        record = path.update(conf, sc.dt)
        if path.at_end:
            break
        d_rcm, angle = align.distances(conf)
        rows.append((np.degrees(angle), 1e3 * d_rcm, 1e3 * np.linalg.norm(record.error)))
        v = pink.solve_ik(conf, [align, path, posture], sc.dt, solver="quadprog", barriers=barriers)
        conf.integrate_inplace(v, sc.dt)
    return path.at_end, np.array(rows), conf


def test_closed_loop_rcm_helix() -> None:
    """The tip from 2 mm before the incision along paper-rcm-helix's path, the RCM held."""
    sc = qpucm.scenarios.load("paper-rcm-helix")
    robot, q = place_for("panda", sc)
    rcm = RCMTask(FRAME, sc.tool, sc.incision, gain=sc.lam * sc.dt)
    done, errors, conf = _follow(sc, robot, q, rcm, [])
    assert done and len(errors) > 1000
    angle, _, d_pf = errors.T
    assert angle.max() < 1e-3  # [deg]
    assert np.median(d_pf[100:]) < 0.01 and d_pf[100:].max() < 0.05  # [mm], once on the path
    assert robot.within_limits(conf.q)


def test_closed_loop_ucm_murocs_with_the_wall() -> None:
    """paper-ucm-murocs with the UCM alignment and the wall barrier: the wall is never crossed; without
    the alignment, a wall moved in to 0.8 mm binds and holds."""
    sc = qpucm.scenarios.load("paper-ucm-murocs")
    robot, q = place_for("panda", sc)
    ucm = UCMTask(FRAME, sc.tool, sc.incision, sc.d_min, sc.d_max, gain=sc.lam * sc.dt)
    wall = UCMWallBarrier(FRAME, sc.tool, sc.incision, sc.d_cri, gain=0.5 / sc.dt)
    done, errors, _ = _follow(sc, robot, q, ucm, [wall])
    assert done
    assert errors[:, 1].max() < 1e3 * sc.d_cri
    assert np.median(errors[100:, 2]) < 0.02  # [mm]

    # no alignment (its spring's free region covers everything) and the wall at 0.8 mm: the wall binds
    sc = sc.replace(duration=20.0)
    free = UCMTask(FRAME, sc.tool, sc.incision, d_min=1.0, d_max=2.0)
    wall = UCMWallBarrier(FRAME, sc.tool, sc.incision, 0.8e-3, gain=0.5 / sc.dt)
    _, errors, _ = _follow(sc, robot, q, free, [wall])
    assert 0.75 < errors[:, 1].max() <= 0.8  # [mm]
    assert np.median(errors[100:, 2]) < 0.02  # the path still followed


def _python(code: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in ("src", os.environ.get("PYTHONPATH", "")) if p)}
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)


def test_import_qpucm_does_not_import_pink() -> None:
    out = _python("import sys, qpucm; print('pink' in sys.modules)")
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"


def test_import_without_pink_names_the_extra() -> None:
    out = _python("import sys; sys.modules['pink'] = None\nimport qpucm.pink")  # None: as if not installed
    assert out.returncode != 0
    assert "ImportError" in out.stderr and "pip install 'qpucm[pink]'" in out.stderr
