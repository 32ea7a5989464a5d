"""Microseconds per control step: qpucm's backends against Pink and against the floor.

Run ``python benchmarks/bench_step.py`` (about 15 minutes on 2 cores; ``--quick`` for a
smoke run of a few steps). Everything is measured in this one process, one case after
the other, with ``time.perf_counter_ns`` around each call; the table gives the median
and the 99th percentile over ``--steps`` steps after ``--warmup`` steps, and every
median as a ratio to the fastest of Pink's solvers measured in the same run.

- **whole runs**: the mean of ``Controller.step`` over whole closed-loop runs (outside and
  inside phases together: total time over steps) of ``paper-rcm-helix`` and ``paper-ucm-murocs``,
  a user stack of four levels (rcm, an inequality, path following, posture) on the Panda,
  ``paper-ucm-murocs`` with three obstacles and an 8-capsule curved tool (:func:`anatomy`), and
  ``simulate()``'s overhead per step over ``Controller.step``;
- **controller step**: ``Controller.step(state)`` in the inside phase (task evaluation,
  hierarchy solve, limits and checks: what a control loop calls once per period), and
  separately the simulator's integration (``oMe exp6(v dt)`` or ``pin.integrate``);
- **Pink** in its plain use (the reference of every ratio): a ``FrameTask`` on R_e with a
  moving target and a ``PostureTask``, the model's configuration and velocity limits, then
  ``solve_ik`` and ``Configuration.integrate_inplace``, on the same Panda, with quadprog, daqp and
  proxqp; beside it the heavier variant (``Configuration.update(q)`` from the integrated ``q``);
- **floor**: Pinocchio's frame Jacobian and placement of R_e plus one DAQP solve of the
  hierarchical QP the "hqp" backend builds for the Panda in the RCM inside phase;
- scaling with the number of priority levels and of joints; memory over many steps.
"""

from __future__ import annotations

import argparse
import gc
import math
import platform
import sys
import time
import tracemalloc
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

import qpucm
from qpucm import scenarios
from qpucm.controller import Controller
from qpucm.hierarchy import ProjectionHierarchy
from qpucm.hierarchy.backend import HQPBackend
from qpucm.hierarchy.hqp import SOLVERS, HardConstraints
from qpucm.robots import Robot, place_for
from qpucm.robots.robot import TOOL_MOUNT
from qpucm.tasks import TaskRecord

MODES = {"rcm": "paper-rcm-helix", "ucm": "bench-ucm-spiral-straight"}
ROBOTS = ("none", "hexapod", "panda")
PINK_SOLVERS = ("quadprog", "daqp", "proxqp")


@dataclass
class Timing:
    """Per-call times [us] of one case (``None`` entries: the case could not run)."""

    label: str
    step: np.ndarray
    integration: np.ndarray | None = None
    note: str = ""

    @property
    def median(self) -> float:
        return float(np.median(self.step)) if self.step.size else math.nan

    @property
    def p99(self) -> float:
        return float(np.percentile(self.step, 99)) if self.step.size else math.nan


def _backends() -> list[tuple[str, str, str | None, str]]:
    """(label, backend, solver, projector) of every configuration measured."""
    out = [("projection (exact)", "projection", None, "exact"), ("projection (paper)", "projection", None, "paper")]
    out += [(f"hqp {s}", "hqp", s, "exact") for s in SOLVERS]
    return out


def time_controller(
    scenario: str, backend: str, solver: str | None, projector: str, robot: str | Robot | None, steps: int, warmup: int
) -> Timing:
    """Time ``steps`` inside-phase steps of a closed loop (restarted at the path's end)."""
    sc = scenarios.load(scenario)
    ctrl = Controller(sc, backend=backend, solver=solver, robot=robot, projector=projector)  # type: ignore[arg-type]
    model = None if ctrl.robot is None else ctrl.robot.model
    state = ctrl.start_state
    step_t: list[int] = []
    integ_t: list[int] = []
    inside = 0
    budget = 20 * (steps + warmup) + 5000  # steps outside the inside phase included
    clock = time.perf_counter_ns
    for _ in range(budget):
        t0 = clock()
        cmd = ctrl.step(state)
        t1 = clock()
        if cmd.phase == "done":
            ctrl.reset()
            state = ctrl.start_state
            continue
        dx = cmd.velocity * sc.dt
        t2 = clock()
        state = cmd.oMe * pin.exp6(dx) if model is None else pin.integrate(model, state, dx)
        t3 = clock()
        if cmd.phase == "inside":
            inside += 1
            if inside > warmup:
                step_t.append(t1 - t0)
                integ_t.append(t3 - t2)
                if len(step_t) == steps:
                    break
    note = "" if len(step_t) == steps else f"only {len(step_t)} inside steps"
    return Timing("", np.array(step_t) / 1e3, np.array(integ_t) / 1e3, note)


def _pink_setup() -> tuple[pin.Model, np.ndarray, object, list[object], object, pin.SE3, pin.SE3]:
    """Pink on the Panda placed for paper-rcm-helix: ``(model, q, configuration, tasks, frame task,
    start pose of R_e, its moving target)`` (frame task on R_e, posture task, the model's limits)."""
    import pink
    from pink.tasks import FrameTask, PostureTask

    sc = scenarios.load(MODES["rcm"])
    robot, q = place_for("panda", sc)
    model = robot.model
    conf = pink.Configuration(model, model.createData(), q)
    frame = FrameTask(TOOL_MOUNT, position_cost=1.0, orientation_cost=1.0)
    posture = PostureTask(cost=1e-3)
    frame.set_target_from_configuration(conf)
    posture.set_target(q)
    start = conf.get_transform_frame_to_world(TOOL_MOUNT).copy()
    return model, q, conf, [frame, posture], frame, start, start.copy()


def time_pink(solver: str, steps: int, warmup: int) -> Timing:
    """Pink's heavier use: ``Configuration.update(q)`` from the integrated ``q``, then ``solve_ik``."""
    import pink

    dt = scenarios.load(MODES["rcm"]).dt
    model, q, conf, tasks, frame, start, target = _pink_setup()
    out: list[int] = []
    clock = time.perf_counter_ns
    for k in range(steps + warmup):
        angle = 2.0 * math.pi * k * dt / 5.0  # a 2 mm circle in 5 s
        t0 = clock()
        conf.update(q)  # type: ignore[attr-defined]
        target.translation = start.translation + 2e-3 * np.array([math.cos(angle) - 1.0, math.sin(angle), 0.0])
        frame.set_target(target)  # type: ignore[attr-defined]
        v = pink.solve_ik(conf, tasks, dt, solver=solver, safety_break=False)
        t1 = clock()
        q = pin.integrate(model, q, v * dt)
        if k >= warmup:
            out.append(t1 - t0)
    return Timing(f"Pink solve_ik ({solver})", np.array(out) / 1e3)


#: Pink's steps timed between as many of a whole run's (see :func:`time_whole_runs`).
PINK_BLOCK = 100


class PinkPlain:
    """Pink in its plain use, resumable: each step moves the frame task's target (a 2 mm circle in 5 s), then
    ``solve_ik`` and ``integrate_inplace``; :meth:`run` times ``steps`` more of them [ns each]."""

    def __init__(self, solver: str) -> None:
        self.solver = solver
        self.dt = scenarios.load(MODES["rcm"]).dt
        _, _, self.conf, self.tasks, self.frame, self.start, self.target = _pink_setup()
        self.k = 0

    def run(self, steps: int) -> list[int]:
        import pink

        conf, tasks, frame, target, dt = self.conf, self.tasks, self.frame, self.target, self.dt
        out: list[int] = []
        clock = time.perf_counter_ns
        for _ in range(steps):
            angle = 2.0 * math.pi * self.k * dt / 5.0
            target.translation = self.start.translation + 2e-3 * np.array([math.cos(angle) - 1.0, math.sin(angle), 0.0])
            t0 = clock()
            frame.set_target(target)  # type: ignore[attr-defined]
            v = pink.solve_ik(conf, tasks, dt, solver=self.solver, safety_break=False)
            conf.integrate_inplace(v, dt)  # type: ignore[attr-defined]
            out.append(clock() - t0)
            self.k += 1
        return out


def time_pink_plain(solver: str, steps: int, warmup: int) -> Timing:
    """Pink in its plain use: frame and posture tasks, ``solve_ik``, ``integrate_inplace``."""
    pink = PinkPlain(solver)
    pink.run(warmup)
    return Timing(f"Pink plain: solve_ik + integrate_inplace ({solver})", np.array(pink.run(steps)) / 1e3)


class AbovePlane(qpucm.Task):
    """A user's inequality task (as tests/test_extension.py): the tool tip stays above a plane,
    ``d/dt h >= -gain h`` with ``h = n . (O_t - p0)`` [m] in the world."""

    name = "above_plane"
    has_equality_rows = False
    has_inequality_rows = True

    def __init__(self, sc: qpucm.Scenario, depth: float, gain: float = 5.0) -> None:
        self.tip = np.asarray(sc.tool.tip, dtype=float)
        self.point = sc.incision.act(np.array([0.0, depth, 0.0]))
        self.normal = -sc.incision.rotation[:, 1]
        self.gain = gain

    def evaluate(self, k: qpucm.Kinematics) -> qpucm.TaskRecord:
        G = (self.normal @ k.oMe.rotation) @ np.hstack((np.eye(3), -pin.skew(self.tip)))
        h = float(self.normal @ (k.oMe.act(self.tip) - self.point))
        bounds = qpucm.Bounds(G[None, :], np.array([-self.gain * h]), np.array([np.inf]))
        return qpucm.TaskRecord(self.name, np.array([h]), np.zeros((0, 6)), np.zeros(0), bounds=bounds)


def user_stack(sc: qpucm.Scenario) -> tuple[qpucm.Scenario, dict[str, qpucm.Task]]:
    """``sc`` with a user stack of four levels inside: rcm, an inequality, path following, posture."""
    stack = qpucm.Stack(inside=(("rcm",), ("above_plane",), ("path_following",), ("posture",)), on_robot=())
    return sc.replace(stack=stack), {"above_plane": AbovePlane(sc, depth=40e-3)}


def anatomy() -> qpucm.Scenario:
    """``paper-ucm-murocs`` with three obstacles beside the path (a vessel, a nodule, a membrane under it) and a
    curved tool of radius 25 mm and arc 25 mm, whose 1 mm body is 8 capsules (issue 12's speed case)."""
    base = scenarios.load("paper-ucm-murocs")
    tool = qpucm.CurvedTool(0.025, 0.025)
    obstacles = (
        qpucm.obstacles.Capsule(1e-3, (-0.01, 0.008, 0.004), (0.01, 0.008, 0.004), name="vessel"),
        qpucm.obstacles.Sphere(2e-3, (0.006, 0.012, -0.004), name="nodule"),
        qpucm.obstacles.Box((0.012, 0.002, 0.012), (0.0, 0.018, 0.0), name="membrane"),
    )
    sc = base.replace(tool=tool, start=qpucm.aligned_start(tool, base.incision), obstacles=obstacles)
    return sc.replace(name="paper-ucm-murocs + 3 obstacles, 8-capsule curved tool")


def time_whole_runs(
    scenario: str | qpucm.Scenario,
    backend: str,
    solver: str | None,
    robot: str | None,
    steps: int,
    user: bool = False,
    pink: PinkPlain | None = None,
) -> tuple[float, int, float, float]:
    """``(mean us per Controller.step, steps timed, simulate() overhead us per step, Pink's mean us)`` over
    whole closed-loop runs (repeated until at least ``steps`` steps), after one untimed run; with ``pink``,
    as many of its steps, :data:`PINK_BLOCK` after each as many of the runs' (interleaved: the machine's
    speed drifts), else NaN."""
    sc = scenario if isinstance(scenario, qpucm.Scenario) else scenarios.load(scenario)
    tasks: dict[str, qpucm.Task] | None = None
    if user:
        sc, tasks = user_stack(sc)
    ctrl = Controller(sc, backend=backend, solver=solver, robot=robot, tasks=tasks)  # type: ignore[arg-type]
    model = None if ctrl.robot is None else ctrl.robot.model
    clock = time.perf_counter_ns
    total = count = pink_total = 0
    for run in range(1000):
        ctrl.reset()
        state = ctrl.start_state
        for _ in range(int(sc.duration / sc.dt) + 1):
            t0 = clock()
            cmd = ctrl.step(state)
            t1 = clock()
            if run:
                total += t1 - t0
                count += 1
                if pink is not None and count % PINK_BLOCK == 0:
                    pink_total += sum(pink.run(PINK_BLOCK))
            if cmd.phase == "done" or cmd.status == "stalled":  # as simulate() stops a stalled run
                break
            dx = cmd.velocity * sc.dt
            state = cmd.oMe * pin.exp6(dx) if model is None else pin.integrate(model, state, dx)
        if run and count >= steps:
            break
    if pink is not None:
        pink_total += sum(pink.run(count % PINK_BLOCK))
    mean = total / count / 1e3
    pink_mean = pink_total / count / 1e3 if pink is not None else math.nan
    # simulate(): the same runs with the integration, the trajectory's rows and the metrics, less the
    # controller's construction (the robot's placement and inverse kinematics), timed on its own
    sim_total = sim_steps = builds = build_total = 0
    while sim_steps < min(steps, count):
        t0 = clock()
        Controller(sc, backend=backend, solver=solver, robot=robot, tasks=tasks)  # type: ignore[arg-type]
        t1 = clock()
        res = qpucm.simulate(sc, backend=backend, solver=solver, robot=robot, tasks=tasks)  # type: ignore[arg-type]
        sim_total += clock() - t1
        build_total += t1 - t0
        builds += 1
        sim_steps += len(res.trajectory)
    return mean, count, (sim_total - build_total) / sim_steps / 1e3 - mean, pink_mean


def time_floor(steps: int, warmup: int) -> Timing:
    """Frame Jacobian + placement of R_e and one DAQP solve of the Panda's RCM hierarchy (the problem DAQP's
    path builds for the levels of an inside step; the backend's closed form needs no solve there)."""
    from qpucm.hierarchy import hqp, qp_daqp
    from qpucm.hierarchy.backend import HQPBackend
    from qpucm.hierarchy.hierarchical_qp import HierarchicalQP

    steps_seen: list[tuple[list[qpucm.TaskRecord], hqp.HardConstraints]] = []
    solve = HQPBackend.solve

    def levels_of(self: HQPBackend, levels: list[qpucm.TaskRecord], hard: hqp.HardConstraints) -> object:
        steps_seen.append((list(levels), hard))
        return solve(self, levels, hard)

    HQPBackend.solve = levels_of  # type: ignore[method-assign,assignment]
    try:
        time_controller(MODES["rcm"], "hqp", "daqp-hierarchical", "exact", "panda", 1, 50)
    finally:
        HQPBackend.solve = solve  # type: ignore[method-assign]
    records, hard = steps_seen[-1]
    captured: list[qp_daqp.DaqpProblem] = []
    original = qp_daqp.Workspace.solve

    def capture(self: qp_daqp.Workspace, stack: qp_daqp.DaqpProblem) -> tuple[int, np.ndarray | None]:
        captured.append(stack)
        return original(self, stack)

    qp_daqp.Workspace.solve = capture  # type: ignore[method-assign]
    try:
        HierarchicalQP("daqp-hierarchical").solve(
            [hqp.Level(r.name, r.jacobian, r.target, r.weight, r.damping) for r in records], hard
        )
    finally:
        qp_daqp.Workspace.solve = original  # type: ignore[method-assign]
    stack = captured[0]
    sc = scenarios.load(MODES["rcm"])
    robot, q = place_for("panda", sc)
    model, data = robot.model, robot.model.createData()
    ws = qp_daqp.Workspace(qp_daqp.require("daqp", "daqp", "floor"))
    ws.solve(stack)
    model_qp = ws._model
    A = stack.A
    out: list[int] = []
    clock = time.perf_counter_ns
    for k in range(steps + warmup):
        # new data each step, as in a control loop: the targets and bounds breathe by 1 %
        scale = 1.0 + 0.01 * math.sin(0.1 * k)
        bu, bl = stack.bupper * scale, stack.blower * scale
        t0 = clock()
        J = pin.computeFrameJacobian(model, data, q, robot.frame_id, pin.LOCAL)
        pin.updateFramePlacement(model, data, robot.frame_id)
        model_qp.update(A=A, bupper=bu, blower=bl)
        model_qp.solve()
        t1 = clock()
        q = q + 1e-6 * J[0, 0]  # a new configuration each step
        if k >= warmup:
            out.append(t1 - t0)
    return Timing(f"floor: frame Jacobian + one DAQP solve ({A.shape[0]}x{A.shape[1]})", np.array(out) / 1e3)


def serial_chain(n: int) -> Robot:
    """A synthetic ``n``-joint revolute chain (axes z, y, x in turn, 0.6 m long) with R_e at its end."""
    model = pin.Model()
    parent = 0
    link = 0.6 / n
    axes = (pin.JointModelRZ, pin.JointModelRY, pin.JointModelRX)
    for i in range(n):
        placement = pin.SE3(np.eye(3), np.array([0.0, 0.0, link if i else 0.1]))
        parent = model.addJoint(parent, axes[i % 3](), placement, f"j{i}")
        inertia = pin.Inertia.FromBox(0.5, 0.05, 0.05, link)
        model.appendBodyToJoint(parent, inertia, pin.SE3.Identity())
    mount = pin.SE3(pin.exp3(np.array([-math.pi / 2, 0.0, 0.0])), np.array([0.0, 0.0, link]))
    model.addFrame(pin.Frame(TOOL_MOUNT, parent, 0, mount, pin.FrameType.OP_FRAME))
    model.lowerPositionLimit = np.full(n, -2.9)
    model.upperPositionLimit = np.full(n, 2.9)
    model.velocityLimit = np.full(n, 2.0)
    q_nominal = np.array([0.3 * (-1) ** i for i in range(n)])
    return Robot(
        name=f"chain-{n}",
        model=model,
        frame_id=model.getFrameId(TOOL_MOUNT),
        q_min=model.lowerPositionLimit,
        q_max=model.upperPositionLimit,
        v_max=model.velocityLimit,
        q_nominal=q_nominal,
    )


def time_levels(count: int, backend: str, steps: int, warmup: int, n: int = 18) -> Timing:
    """One hierarchy solve of ``count`` random 3-row levels over ``n`` variables, box bounds only."""
    rng = np.random.default_rng(count)
    recs = [TaskRecord(f"level{i}", np.zeros(3), rng.normal(size=(3, n)), rng.normal(size=3)) for i in range(count)]
    box = HardConstraints(np.full(n, -100.0), np.full(n, 100.0))
    solve: Callable[[], object]
    if backend == "projection":
        h = ProjectionHierarchy()
        solve = lambda: h.solve(recs, n)  # noqa: E731
    else:
        b = HQPBackend(backend)
        solve = lambda: b.solve(recs, box)  # noqa: E731
    out: list[int] = []
    clock = time.perf_counter_ns
    for k in range(steps + warmup):
        t0 = clock()
        solve()
        t1 = clock()
        if k >= warmup:
            out.append(t1 - t0)
    return Timing(f"{count} levels", np.array(out) / 1e3)


def memory(backend: str, solver: str | None, robot: str | None, steps: int) -> list[tuple[int, float]]:
    """Traced memory [KiB] after each tenth of ``steps`` closed-loop steps (restarted at the end)."""
    sc = scenarios.load(MODES["rcm"])
    ctrl = Controller(sc, backend=backend, solver=solver, robot=robot)  # type: ignore[arg-type]
    model = None if ctrl.robot is None else ctrl.robot.model
    state = ctrl.start_state
    marks = []
    gc.collect()
    tracemalloc.start()
    for k in range(1, steps + 1):
        cmd = ctrl.step(state)
        if cmd.phase == "done":
            ctrl.reset()
            state = ctrl.start_state
        else:
            dx = cmd.velocity * sc.dt
            state = cmd.oMe * pin.exp6(dx) if model is None else pin.integrate(model, state, dx)
        if k % (steps // 10) == 0:
            gc.collect()
            marks.append((k, tracemalloc.get_traced_memory()[0] / 1024))
    tracemalloc.stop()
    return marks


def _ratio(x: float, ref: float) -> str:
    return f"{x / ref:.2f}" if math.isfinite(ref) and ref > 0 else "n/a"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--steps", type=int, default=10_000, help="timed steps per case (default 10000)")
    p.add_argument("--warmup", type=int, default=500, help="untimed steps first (default 500)")
    p.add_argument("--memory-steps", type=int, default=100_000, help="steps of the memory run (default 100000)")
    p.add_argument("--quick", action="store_true", help="a smoke run: few steps, every table")
    args = p.parse_args(argv)
    steps, warmup, mem_steps = args.steps, args.warmup, args.memory_steps
    if args.quick:
        steps, warmup, mem_steps = 20, 5, 100
    scale_steps = max(steps // 5, 10)

    print(f"# qpucm {qpucm.__version__} control-step benchmark\n")
    print(f"Python {platform.python_version()}, numpy {np.__version__}, Pinocchio {pin.__version__}, ", end="")
    print(f"{platform.machine()} {platform.processor() or ''}, {_cpus()} CPUs; command: `python {' '.join(sys.argv)}`")
    print(f"{steps} timed steps per case after {warmup} warm-up steps; times in microseconds.")
    print(f"Load average at the start: {_load()}.\n")

    pink_rows, heavy_rows = [], []
    try:
        for solver in PINK_SOLVERS:
            pink_rows.append(time_pink_plain(solver, steps, warmup))
        for solver in PINK_SOLVERS:
            heavy_rows.append(time_pink(solver, steps, warmup))
    except ImportError:
        print("Pink is not installed (`pip install qpucm[bench]`): ratios are left out.\n")
    ref = min((t.median for t in pink_rows), default=math.nan)
    ref_mean = min((float(np.mean(t.step)) for t in pink_rows), default=math.nan)
    floor = time_floor(steps, warmup)

    print("## Anchors\n")
    print("Ratios: to the fastest of Pink's plain use (its median here, its mean in the whole-run table).\n")
    print("| anchor | median | mean | p99 | / Pink |")
    print("|---|---:|---:|---:|---:|")
    for t in [*pink_rows, *heavy_rows, floor]:
        mean = float(np.mean(t.step)) if t.step.size else math.nan
        print(f"| {t.label} | {t.median:.1f} | {mean:.1f} | {t.p99:.1f} | {_ratio(t.median, ref)} |")

    print("\n## Whole closed-loop runs\n")
    print("`Controller.step` mean over whole runs (outside and inside phases: total time over steps), after one")
    print(
        "untimed run; `simulate()` overhead: its time per step (less the controller's construction, timed on its own)"
    )
    print("minus that mean: the integration, the trajectory's rows and the metrics. `/ Pink interleaved`: to the")
    print("mean of Pink's plain use (daqp) timed in blocks of 100 steps after each 100 of the row's, as many in all")
    print("(the machine's speed drifts by 10-40 % within seconds; this ratio is the one to read).\n")
    print("| run | backend | robot | steps | step mean | / Pink mean | / Pink interleaved | simulate() overhead |")
    print("|---|---|---|---:|---:|---:|---:|---:|")
    whole_steps = max(steps, 50) if not args.quick else 50
    interleaved = None
    if pink_rows:
        interleaved = PinkPlain("daqp")
        interleaved.run(warmup)
    for scenario, backend, solver, robot, user in (
        (MODES["rcm"], "hqp", "daqp-hierarchical", "panda", False),
        ("paper-ucm-murocs", "hqp", "daqp-hierarchical", "panda", False),
        (MODES["rcm"], "projection", None, None, False),
        ("paper-ucm-murocs", "projection", None, None, False),
        (MODES["rcm"], "hqp", "daqp-hierarchical", None, False),
        ("paper-ucm-murocs", "hqp", "daqp-hierarchical", None, False),
        (MODES["rcm"], "hqp", "daqp-hierarchical", "panda", True),
        (anatomy(), "hqp", "daqp-hierarchical", "panda", False),
        (anatomy(), "hqp", "daqp-hierarchical", None, False),
        (anatomy(), "projection", None, None, False),
    ):
        mean, count, overhead, pink_mean = time_whole_runs(
            scenario, backend, solver, robot, whole_steps, user, interleaved
        )
        name_of = scenario.name if isinstance(scenario, qpucm.Scenario) else scenario
        label = f"{name_of}" + (" (user stack: rcm, plane, path, posture)" if user else "")
        name = f"{backend} {solver or ''}".strip()
        print(
            f"| {label} | {name} | {robot or 'none'} | {count} | {mean:.1f} | {_ratio(mean, ref_mean)} | "
            f"{_ratio(mean, pink_mean)} | {overhead:.1f} |",
            flush=True,
        )

    print("\n## Controller step, inside phase\n")
    print("`step` is `Controller.step` (tasks + hierarchy + limits); `integr.` the simulator's integration.\n")
    print("| mode | robot | backend | step median | step p99 | / Pink | integr. median |")
    print("|---|---|---|---:|---:|---:|---:|")
    for mode, scenario in MODES.items():
        for robot in ROBOTS:
            for label, backend, solver, projector in _backends():
                if backend == "projection" and projector == "paper" and robot != "none":
                    continue  # the literal projector is a twist-level reference
                t = time_controller(
                    scenario, backend, solver, projector, None if robot == "none" else robot, steps, warmup
                )
                integ = (
                    float(np.median(t.integration)) if t.integration is not None and t.integration.size else math.nan
                )
                note = f" ({t.note})" if t.note else ""
                print(
                    f"| {mode} | {robot} | {label}{note} | {t.median:.1f} | {t.p99:.1f} | "
                    f"{_ratio(t.median, ref)} | {integ:.1f} |",
                    flush=True,
                )

    print("\n## Scaling with the number of priority levels\n")
    print(f"One hierarchy solve of k random 3-row levels over 18 variables, box bounds; {scale_steps} solves.\n")
    print("| levels | projection median | hqp daqp-hierarchical median | hqp daqp (cascade) median |")
    print("|---:|---:|---:|---:|")
    for count in range(2, 7):
        cells = [time_levels(count, b, scale_steps, warmup // 5) for b in ("projection", "daqp-hierarchical", "daqp")]
        print(f"| {count} | " + " | ".join(f"{c.median:.1f}" for c in cells) + " |", flush=True)

    print("\n## Scaling with the number of joints\n")
    print(f"paper-rcm-helix, inside phase, {scale_steps} steps; 12 and 24: synthetic revolute chains.\n")
    print("| joints | robot | projection median | hqp daqp-hierarchical median | hqp daqp-hierarchical p99 |")
    print("|---:|---|---:|---:|---:|")
    sc = scenarios.load(MODES["rcm"])
    for robot in ("hexapod", "panda", 12, 24):
        r = place_for(serial_chain(robot) if isinstance(robot, int) else robot, sc)[0]
        proj = time_controller(MODES["rcm"], "projection", None, "exact", r, scale_steps, warmup // 5)
        hqp = time_controller(MODES["rcm"], "hqp", "daqp-hierarchical", "exact", r, scale_steps, warmup // 5)
        print(f"| {r.nv} | {r.name} | {proj.median:.1f} | {hqp.median:.1f} | {hqp.p99:.1f} |", flush=True)

    print("\n## Memory (tracemalloc, traced KiB after each tenth of the run)\n")
    for backend, solver, robot in (("projection", None, None), ("hqp", "daqp-hierarchical", "panda")):
        marks = memory(backend, solver, robot, mem_steps)
        growth = marks[-1][1] - marks[0][1]
        cells = ", ".join(f"{kib:.0f}" for _, kib in marks)
        print(f"- {backend} {solver or ''} robot={robot}, {mem_steps} steps: {cells} (last - first: {growth:+.1f} KiB)")

    print("\n## Whole scenario (simulation included)\n")
    print("| scenario | backend | robot | steps | wall [s] | steps/s |")
    print("|---|---|---|---:|---:|---:|")
    for backend, robot in (("projection", None), ("hqp", None), ("hqp", "panda")):
        sc = scenarios.load(MODES["rcm"])
        if args.quick:
            sc = scenarios.load(MODES["rcm"], duration=0.2)
        t0 = time.perf_counter()
        res = qpucm.simulate(sc, backend=backend, robot=robot)  # type: ignore[arg-type]
        wall = time.perf_counter() - t0
        n = len(res.trajectory)
        print(f"| {MODES['rcm']} | {backend} | {robot or 'none'} | {n} | {wall:.2f} | {n / wall:.0f} |")
    print(f"\nLoad average at the end: {_load()}.")
    return 0


def _load() -> str:
    import os

    return ", ".join(f"{x:.2f}" for x in os.getloadavg()) + " (1, 5, 15 min)"


def _cpus() -> int:
    import os

    return os.cpu_count() or 1


if __name__ == "__main__":
    raise SystemExit(main())
