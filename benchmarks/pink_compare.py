"""Pink with qpucm's incision tasks (weighted, one QP) against qpucm's ``hqp`` (strict priorities),
on the Panda, ``paper-rcm-helix`` and ``paper-ucm-murocs``.

Both runs are on the same placed Panda. ``hqp`` is ``qpucm.simulate(sc, backend="hqp",
robot="panda")``; Pink starts from the configuration where that run enters the inside phase (the
tip at the incision, the tool aligned) and follows the path with ``pink.solve_ik`` until its end:

- RCM scenario: :class:`qpucm.pink.RCMTask` and :class:`qpucm.pink.PathFollowingTask`;
- UCM scenario: :class:`qpucm.pink.UCMTask` (the alignment weighted by ``alpha_obs``),
  :class:`qpucm.pink.PathFollowingTask` and the barrier :class:`qpucm.pink.UCMWallBarrier` at ``d_cri``;
- both: Pink's ``PostureTask`` toward the start configuration (regularisation), its configuration
  and velocity limits (``solve_ik``'s defaults), period ``sc.dt``.

Gains as the scenario's: the alignment's ``gain = lam dt``, the path task's 1 (the tip at
``v_tis``), the wall barrier's ``0.5 / dt`` (qpucm's ``ucm_wall``). Metrics over the inside phase
(``rcm_angle_deg``, ``ucm_lateral_mm`` = ``||d_rcm||``, ``pf_mm`` = ``||d_pf||``, as
:mod:`qpucm.metrics`); the step time is the mean over the whole run of the controller's work
(``Controller.step`` for hqp; ``PathFollowingTask.update`` + ``solve_ik`` + ``integrate_inplace`` for
Pink), measured in the same process after a warm-up run of each (numba compiles its kernels
at their first call).

Run: ``PYTHONPATH=src python benchmarks/pink_compare.py [--solver quadprog]``
"""

from __future__ import annotations

import argparse
import time
from typing import Any
from unittest import mock

import numpy as np
import pink
from pink.tasks import PostureTask

import qpucm
import qpucm.sim
from qpucm.controller import Controller
from qpucm.metrics import summary
from qpucm.pink import PathFollowingTask, RCMTask, UCMTask, UCMWallBarrier
from qpucm.tasks.registry import WALL_GAIN

SCENARIOS = ("paper-rcm-helix", "paper-ucm-murocs")
FRAME = "tool_mount"
POSTURE_COST = 1e-3  # [cost/rad]: regularisation only, well below the tasks'
POSTURE_GAIN = 0.01
TASK_COST = 1.0  # the alignment [cost per unit of e_rcm] and the path [cost/m]


class _TimedController(Controller):
    """``Controller`` timing each step (wall clock, [s]) into ``STEP_TIMES``."""

    STEP_TIMES: list[float] = []

    def step(self, state: Any) -> qpucm.Command:
        t0 = time.perf_counter()
        cmd = super().step(state)
        self.STEP_TIMES.append(time.perf_counter() - t0)
        return cmd


def run_hqp(sc: qpucm.Scenario) -> tuple[qpucm.Result, float]:
    """``qpucm.simulate(sc, backend="hqp", robot="panda")`` and its mean step time [s]."""
    _TimedController.STEP_TIMES = []
    with mock.patch.object(qpucm.sim, "Controller", _TimedController):
        result = qpucm.simulate(sc, backend="hqp", robot="panda")
    return result, float(np.mean(_TimedController.STEP_TIMES))


def run_pink(sc: qpucm.Scenario, robot: qpucm.robots.Robot, q0: np.ndarray, solver: str) -> dict[str, Any]:
    """Pink from ``q0`` along ``sc.path`` to its end (or ``sc.duration``): the per-step errors
    (``rcm_angle_deg``, ``d_rcm_mm``, ``d_pf_mm``), the mean step time [s] and whether it ended."""
    dt = sc.dt
    configuration = pink.Configuration(robot.model, robot.model.createData(), q0)
    path = PathFollowingTask(FRAME, sc.tool, sc.incision, sc.path, sc.v_tis, sc.beta, sc.path_window, cost=TASK_COST)
    align: RCMTask
    barriers: list[UCMWallBarrier] = []
    if sc.mode == "ucm":
        align = UCMTask(FRAME, sc.tool, sc.incision, sc.d_min, sc.d_max, sc.ucm_weight, TASK_COST, sc.lam * dt)
        barriers.append(UCMWallBarrier(FRAME, sc.tool, sc.incision, sc.d_cri, gain=WALL_GAIN / dt))
    else:
        align = RCMTask(FRAME, sc.tool, sc.incision, TASK_COST, sc.lam * dt)
    posture = PostureTask(cost=POSTURE_COST, gain=POSTURE_GAIN)
    posture.set_target(q0)
    tasks = [align, path, posture]
    rows: list[tuple[float, float, float]] = []
    times: list[float] = []
    for _ in range(int(np.ceil(sc.duration / dt))):
        t0 = time.perf_counter()
        record = path.update(configuration, dt)
        if path.at_end:
            break
        v = pink.solve_ik(configuration, tasks, dt, solver=solver, barriers=barriers, safety_break=False)
        d_rcm, angle = align.distances(configuration)  # at the state the command was computed from
        configuration.integrate_inplace(v, dt)
        times.append(time.perf_counter() - t0)
        rows.append((np.degrees(angle), 1e3 * d_rcm, 1e3 * float(np.linalg.norm(record.error))))
    errors = np.array(rows)
    return {
        "rcm_angle_deg": errors[:, 0],
        "d_rcm_mm": errors[:, 1],
        "d_pf_mm": errors[:, 2],
        "step_s": float(np.mean(times)),
        "done": path.at_end,
        "limit_violation": robot.limit_violation(configuration.q),
    }


def compare(name: str, solver: str) -> list[dict[str, Any]]:
    """The two rows of ``name``'s table: hqp, then Pink."""
    sc = qpucm.scenarios.load(name)
    run_hqp(sc)  # a whole warm-up run: numba compiles each kernel at its first call, in every phase
    result, hqp_step = run_hqp(sc)
    traj = result.trajectory
    inside = traj.phase == "inside"
    q_inside = traj.q[int(np.argmax(inside))]
    assert result.robot is not None
    hqp = {
        "rcm_angle_deg": traj.rcm_angle_deg[inside],
        "d_rcm_mm": traj.d_rcm_mm[inside],
        "d_pf_mm": traj.d_pf_mm[inside],
        "step_s": hqp_step,
        "done": result.completed,
        "limit_violation": result.metrics["joint_limit_violation"],
    }
    run_pink(sc.replace(duration=0.5), result.robot, q_inside, solver)  # warm-up
    pink_run = run_pink(sc, result.robot, q_inside, solver)
    return [
        {"scenario": name, "controller": "qpucm hqp (strict priorities)", **hqp},
        {"scenario": name, "controller": f"Pink + qpucm.pink ({solver}, one weighted QP)", **pink_run},
    ]


def table(rows: list[dict[str, Any]], scenarios: dict[str, qpucm.Scenario]) -> str:
    """The Markdown table of ``rows``."""
    out = [
        "| scenario | controller | steps | done | rcm_angle_deg median / max | ucm_lateral_mm median / max "
        "| wall: max ‖d_rcm‖ vs d_cri | pf_mm median | step mean |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        sc = scenarios[r["scenario"]]
        a, d, p = summary(r["rcm_angle_deg"]), summary(r["d_rcm_mm"]), summary(r["d_pf_mm"])
        if sc.mode == "ucm":
            d_cri = 1e3 * sc.d_cri
            wall = f"{d['max']:.3f} <= {d_cri:.3f} mm: {'respected' if d['max'] <= d_cri else 'CROSSED'}"
        else:
            wall = "- (RCM)"
        out.append(
            f"| {r['scenario']} | {r['controller']} | {len(r['d_pf_mm'])} | {'yes' if r['done'] else 'no'} "
            f"| {a['median']:.4f} / {a['max']:.4f} | {d['median']:.4f} / {d['max']:.4f} | {wall} "
            f"| {p['median']:.4f} | {1e6 * r['step_s']:.0f} us |"
        )
    return "\n".join(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--solver", default="quadprog", help="Pink's QP solver (qpsolvers name)")
    parser.add_argument("--scenario", action="append", choices=SCENARIOS, help="default: both")
    args = parser.parse_args()
    names = args.scenario or list(SCENARIOS)
    rows = [row for name in names for row in compare(name, args.solver)]
    print(table(rows, {name: qpucm.scenarios.load(name) for name in names}))
    violations = {f"{r['scenario']} / {r['controller']}": r["limit_violation"] for r in rows}
    print("\njoint limit violation [rad]: " + ", ".join(f"{k}: {v:.2g}" for k, v in violations.items()))


if __name__ == "__main__":
    main()
