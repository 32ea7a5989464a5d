"""Command line: ``qpucm list | solvers | run | compare | view | tables | sweep | reach | design-tool |
serve-sim | drive``.

Exit codes: 0 success, 2 bad usage or bad input, 1 a run that failed (did not reach
the end of its path, or raised; for a sweep: a case raised), 130 an interrupted sweep.
Errors are one line (argparse's: one line and a hint); ``--debug`` adds the traceback; a run
that did not reach the end of its path says why in one line. The scenario overrides take the
units of the scenario files: mm, mm/s, deg (:data:`OVERRIDES`).
"""

from __future__ import annotations

import argparse
import difflib
import json
import logging
import math
import os
import pathlib
import re
import signal
import sys
import traceback
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any, NoReturn

import numpy as np
from tqdm import tqdm

from . import __version__, scenarios
from ._validate import non_negative
from .backend_options import parse_backends
from .errors import InvalidArgumentError, QpucmError, UnknownNameError
from .hierarchy import BACKENDS, PROJECTORS, Projector
from .hierarchy.hqp import QPSOLVERS_PREFIX, SOLVER_TEXT, check_solver, solver_names
from .hierarchy.qpsolvers_level import describe as describe_qpsolvers
from .metrics import for_mode
from .reach import cli as reach_cli
from .reach import design_cli
from .replay import run_record
from .robots import ROBOTS, Robot, UrdfArm, place_for
from .scenario import Scenario
from .scenario_file import RunOptions, ScenarioFileError, load_any
from .sensor import PoseSensor
from .sim import Result, simulate
from .tables import (
    FIG3_BLOCK,
    MATRIX_BLOCK,
    MATRIX_PAGE,
    MATRIX_ROBOTS,
    REPRODUCTION_PAGE,
    check_pages,
    fig3_block,
    format_number,
    metric,
    rows_for,
    table,
    write_blocks,
)

MM, DEG = 1e-3, math.pi / 180.0  # a millimetre and a degree in SI units

#: Scenario fields a user may override from the command line: (unit, its value in SI, help). The
#: units are the scenario files' (``v_tis_mm_s``, ``d_min_mm``, ...) and the tables' (mm, deg).
OVERRIDES: dict[str, tuple[str, float, str]] = {
    "lam": ("1/s", 1.0, "alignment gain lambda"),
    "gamma": ("1/s", 1.0, "approach gain gamma"),
    "v_tis": ("mm/s", MM, "tissue speed"),
    "beta": ("1/s", 1.0, "return gain beta, < 0"),
    "d_min": ("mm", MM, "UCM free radius"),
    "d_max": ("mm", MM, "UCM safe radius"),
    "d_cri": ("mm", MM, "UCM critical radius (the wall)"),
    "dt": ("s", 1.0, "control period"),
    "duration": ("s", 1.0, "time limit"),
    "approach_tolerance": ("mm", MM, "the inside phase starts when the tip is this close to the incision"),
    "angle_tolerance": ("deg", DEG, "... and the RCM angle below this"),
    "stall_time": ("s", 1.0, "a run without progress for this long stops, stalled (exit 3)"),
    "lost_distance": ("mm", MM, "inside, ||d_rcm|| beyond this is a lost state: a fault step, zero command"),
}
STALL_S = 1.0  # [s] a run whose path progress stood still this long at its end is reported as stuck


class _Parser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are one line and a hint, not the usage text."""

    commands: dict[str, argparse.ArgumentParser] = {}  # the subcommands' parsers, by name

    def error(self, message: str) -> NoReturn:
        hint = f"'{self.prog} --help' lists the options"
        unknown = [w for w in message.partition("unrecognized arguments: ")[2].split() if w.startswith("--")]
        choice = re.search(r"invalid choice: '([^']*)' \(choose from (.*)\)", message)
        if unknown:
            options = [o for a in self._actions for o in a.option_strings if o.startswith("--")]
            close = difflib.get_close_matches(unknown[0].split("=")[0], options, n=1)
        elif choice:
            close = difflib.get_close_matches(choice[1], re.findall(r"[\w:.-]+", choice[2]), n=1)
        else:
            close = []
        if close:
            hint = f"did you mean {close[0]}? " + hint
        self.exit(2, f"{self.prog}: error: {message}\nhint: {hint}\n")


def _add_overrides(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("scenario overrides, in the units of the scenario files (mm, mm/s, deg)")
    for name, (unit, _, text) in OVERRIDES.items():
        g.add_argument(
            f"--{name.replace('_', '-')}", dest=name, type=float, metavar=unit.upper(), help=f"{text} [{unit}]"
        )


def _overrides(args: argparse.Namespace) -> dict[str, float]:
    """The overridden scenario fields, in SI units."""
    return {k: getattr(args, k) * OVERRIDES[k][1] for k in OVERRIDES if getattr(args, k) is not None}


def _load(scenario: str, args: argparse.Namespace) -> tuple[Scenario, RunOptions, dict[str, float]]:
    """``load_any`` with the command line's overrides (also returned, in SI); an override the scenario
    refuses is blamed on its option, with the value the user typed in its unit."""
    overrides = _overrides(args)
    try:
        sc, defaults = load_any(scenario, overrides)
    except InvalidArgumentError as exc:
        if exc.argument not in overrides or isinstance(exc, ScenarioFileError):
            raise
        option, unit, typed = (
            f"--{exc.argument.replace('_', '-')}",
            OVERRIDES[exc.argument][0],
            getattr(args, exc.argument),
        )
        expected = re.sub(r" \(is [^()]*\)$", "", exc.expected)  # a unit hint for SI: the option has its own unit
        blamed = InvalidArgumentError(option, expected, typed)
        blamed.args = (f"{option}: expected {expected}, got {typed:g} {unit}",)
        raise blamed from None
    return sc, defaults, overrides


def _add_camera(p: argparse.ArgumentParser) -> None:
    """The camera-feedback options (a :class:`~qpucm.sensor.PoseSensor`), shared by run and drive."""
    g = p.add_argument_group(
        "camera feedback (drive: without a robot only): the controller sees a held, noisy, late pose"
    )
    g.add_argument(
        "--camera-rate", type=float, metavar="HZ", help="frame rate [Hz] (e.g. 20, as in the paper); off if not given"
    )
    g.add_argument("--camera-noise-mm", type=float, default=0.0, metavar="MM", help="position noise, std per axis [mm]")
    g.add_argument(
        "--camera-noise-deg", type=float, default=0.0, metavar="DEG", help="orientation noise, std per axis [deg]"
    )
    g.add_argument("--camera-latency", type=float, default=0.0, metavar="S", help="capture to availability [s]")
    g.add_argument("--camera-seed", type=int, default=0, metavar="N", help="seed of the noise")


def _robot_name(value: str) -> str:
    """``--robot``: "none", a robot name, or a URDF file (``.urdf``)."""
    if value == "none" or value in ROBOTS or value.endswith(".urdf"):
        return value
    raise argparse.ArgumentTypeError(f"expected none, one of {', '.join(ROBOTS)}, or a FILE.urdf; got {value!r}")


def _add_robot(p: argparse.ArgumentParser, what: str) -> None:
    """``--robot NAME`` or ``--robot FILE.urdf --mount-frame F [...]``, shared by run, compare and drive."""
    g = p.add_argument_group("robot")
    g.add_argument(
        "--robot", type=_robot_name, metavar="NAME|FILE.urdf", help=f"{what}: none, {', '.join(ROBOTS)}, or a URDF"
    )
    g.add_argument("--mount-frame", metavar="F", help="with --robot FILE.urdf: the frame (link) the tool is mounted on")
    g.add_argument("--mount-offset-mm", type=float, nargs=3, metavar=("X", "Y", "Z"), help="R_e's origin in F [mm]")
    g.add_argument(
        "--mount-rpy-deg", type=float, nargs=3, metavar=("R", "P", "Y"), help="R_e's roll, pitch, yaw in F [deg]"
    )
    g.add_argument("--lock-joint", action="append", default=[], metavar="J", help="a joint held fixed (repeatable)")
    g.add_argument(
        "--package-dir",
        action="append",
        default=[],
        metavar="DIR",
        help="with --robot FILE.urdf: a directory holding its package:// meshes (repeatable)",
    )


def _robot_option(args: argparse.Namespace, defaults: RunOptions, sc: Scenario) -> str | Robot | None:
    """The robot of a run (:func:`_robot_choice`); a URDF arm placed for ``sc``."""
    robot = _robot_choice(args, defaults)
    return place_for(robot, sc)[0] if isinstance(robot, UrdfArm) else robot


def _robot_choice(args: argparse.Namespace, defaults: RunOptions) -> str | UrdfArm | None:
    """The robot of a run as given: the command line's, else the scenario file's (a name, a URDF arm or None)."""
    urdf_only = {"--mount-frame": args.mount_frame, "--mount-offset-mm": args.mount_offset_mm,
                 "--mount-rpy-deg": args.mount_rpy_deg, "--lock-joint": args.lock_joint or None,
                 "--package-dir": args.package_dir or None}  # fmt: skip
    robot: str | UrdfArm | None = args.robot or defaults.robot
    if isinstance(robot, str) and robot.endswith(".urdf"):
        if args.mount_frame is None:
            raise InvalidArgumentError("--mount-frame", "a frame of the URDF with --robot FILE.urdf", None)
        robot = UrdfArm(
            robot,
            args.mount_frame,
            tuple(args.mount_offset_mm or (0.0, 0.0, 0.0)),
            tuple(args.mount_rpy_deg or (0.0, 0.0, 0.0)),
            tuple(args.lock_joint),
            tuple(args.package_dir),
        )
    else:
        for option, value in urdf_only.items():
            if value is not None:
                raise InvalidArgumentError(option, "only with --robot FILE.urdf", value)
    return None if robot == "none" else robot


def _sensor(args: argparse.Namespace) -> PoseSensor | None:
    if args.camera_rate is None:
        return None
    return PoseSensor(
        rate=args.camera_rate,
        position_noise=1e-3 * non_negative("--camera-noise-mm", args.camera_noise_mm),
        orientation_noise=math.radians(non_negative("--camera-noise-deg", args.camera_noise_deg)),
        latency=non_negative("--camera-latency", args.camera_latency),
        seed=args.camera_seed,
    )


def _secret(path: pathlib.Path | None) -> bytes | None:
    """The shared secret: the file's content (stripped), else $QPUCM_LINK_SECRET, else None."""
    if path is not None:
        try:
            secret = path.read_bytes().strip()
        except OSError as exc:
            raise InvalidArgumentError("--secret-file", "a readable file", str(path)) from exc
        if not secret:
            raise InvalidArgumentError("--secret-file", "a file holding a non-empty secret", str(path))
        return secret
    env = os.environ.get("QPUCM_LINK_SECRET")
    return env.encode() if env else None


def _solver(text: str) -> str:
    """``--solver``: one of :func:`~qpucm.hierarchy.hqp.solver_names` (argparse's message for a bad one)."""
    try:
        return check_solver(text)
    except UnknownNameError as e:
        raise argparse.ArgumentTypeError(f"invalid choice: '{text}' (choose from {', '.join(e.valid)})") from None


def _solvers(args: argparse.Namespace) -> int:
    """``qpucm solvers``: every solver name of the hqp backend installed here, and what it is."""
    for name in solver_names():
        text = SOLVER_TEXT.get(name) or describe_qpsolvers(name.removeprefix(QPSOLVERS_PREFIX))
        print(f"{name:24s} {text}")
    return 0


def _parser() -> _Parser:
    p = _Parser(prog="qpucm", description="Constrained motion (RCM/UCM) of surgical tools.")
    p.add_argument("--version", action="version", version=f"qpucm {__version__}")
    p.add_argument("--debug", action="store_true", help="show the traceback of an error")
    sub = p.add_subparsers(dest="command", required=True)
    sub.add_parser("list", help="list the built-in scenarios")
    sub.add_parser("solvers", help="list the QP solvers of the hqp backend installed here")

    run = sub.add_parser("run", help="simulate a scenario, print its metrics beside the paper's, write files")
    run.add_argument(
        "scenario",
        nargs="?",
        default=scenarios.DEFAULT,
        help=f"a built-in scenario name or a scenario file (.toml); default {scenarios.DEFAULT}",
    )
    run.add_argument("--backend", choices=BACKENDS, help="hierarchy backend (default projection)")
    run.add_argument(
        "--solver", type=_solver, help="QP solver of the hqp backend (default daqp-hierarchical; see 'qpucm solvers')"
    )
    run.add_argument("--projector", choices=PROJECTORS, help="projector of the projection backend (default exact)")
    run.add_argument("--out", default="out", type=pathlib.Path, help="output folder (default ./out)")
    run.add_argument("--single", action="store_true", help="only the scenario's defaults, not the paper's sweep")
    _add_overrides(run)
    _add_robot(run, "robot model (default none: the twist is the command)")
    _add_camera(run)

    serve = sub.add_parser("serve-sim", help="a simulated robot behind the TCP link (one controller at a time)")
    serve.add_argument("--robot", choices=("none", *ROBOTS), default="none", help="robot model (default none)")
    serve.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1, loopback only)")
    serve.add_argument("--port", type=int, default=5555, help="TCP port (default 5555; 0: any free port)")
    serve.add_argument("--rate", type=float, default=1000.0, help="integration rate [Hz] (default 1000)")
    serve.add_argument("--state-rate", type=float, default=200.0, help="published state rate [Hz] (default 200)")
    serve.add_argument(
        "--watchdog",
        type=float,
        help="stop after this long without a valid command [s] (default 3 control periods of the client)",
    )
    serve.add_argument("--lockstep", action="store_true", help="integrate one control period per command")
    serve.add_argument(
        "--secret-file",
        type=pathlib.Path,
        help="require the HMAC of the hello with this secret (or set QPUCM_LINK_SECRET)",
    )
    serve.add_argument("--max-linear-speed", type=float, default=0.05, help="no robot: largest |v| [m/s]")
    serve.add_argument("--max-angular-speed", type=float, default=1.0, help="no robot: largest |omega| [rad/s]")

    drive = sub.add_parser("drive", help="run a scenario's controller against a robot server over TCP")
    drive.add_argument("scenario", help="a built-in scenario name or a scenario file (.toml)")
    drive.add_argument("--host", default="127.0.0.1", help="the server (default 127.0.0.1)")
    drive.add_argument("--port", type=int, default=5555, help="its port (default 5555)")
    drive.add_argument("--backend", choices=BACKENDS, help="hierarchy backend (default projection)")
    drive.add_argument("--solver", type=_solver, help="QP solver of the hqp backend (see 'qpucm solvers')")
    drive.add_argument("--projector", choices=PROJECTORS, help="projector of the projection backend")
    drive.add_argument("--out", default="out/drive", type=pathlib.Path, help="output folder (default out/drive)")
    drive.add_argument("--secret-file", type=pathlib.Path, help="shared secret for the hello's HMAC")
    drive.add_argument(
        "--deadline-periods",
        type=float,
        default=5.0,
        help="a command is void this many control periods after its state (default 5)",
    )
    drive.add_argument("--reconnect-timeout", type=float, default=10.0, help="give up reconnecting after [s]")
    _add_overrides(drive)
    _add_robot(drive, "robot model (must match the server's)")
    _add_camera(drive)

    compare = sub.add_parser("compare", help="run one scenario with several backends: one table, overlaid plots")
    compare.add_argument("scenario", help="a built-in scenario name or a scenario file (.toml)")
    compare.add_argument(
        "--backends",
        default="projection,hqp:daqp-hierarchical",
        help="comma-separated: projection, projection:paper, hqp, hqp:SOLVER (default: %(default)s)",
    )
    compare.add_argument("--out", default="out/compare", type=pathlib.Path, help="output folder")
    _add_robot(compare, "robot model (default none)")

    view = sub.add_parser(
        "view",
        help="replay a run folder in 3D (Meshcat); --html exports a self-contained file",
        description="Replay a run in 3D. Without --html, a live viewer serves the replay until Enter or Ctrl-C.",
    )
    view.add_argument(
        "run_dir", type=pathlib.Path, help="a folder written by 'qpucm run' or 'drive', or a folder holding one"
    )
    view.add_argument("--html", type=pathlib.Path, help="write the animated scene to this HTML file (and exit)")
    view.add_argument("--open", action="store_true", help="serve the live viewer and open it in a browser")

    sweep = sub.add_parser(
        "sweep",
        help="run a parameter study (a sweep spec) on a local pool or a Dask cluster; --report summarises one",
        description="Run every case of a sweep spec not yet recorded in --out (a rerun resumes), "
        "or, with --report DIR, print the summary table and write the plots of a sweep folder.",
    )
    sweep.add_argument("spec", nargs="?", type=pathlib.Path, help="a sweep spec (.toml); see examples/sweep_lam.toml")
    sweep.add_argument("--out", type=pathlib.Path, help="the sweep folder: one record per case, results.csv")
    sweep.add_argument("--workers", type=int, help="processes of the local pool (default: every core)")
    sweep.add_argument("--dask", metavar="ADDRESS", help="run on the Dask scheduler at ADDRESS (tcp://host:8786)")
    sweep.add_argument("--retry-failed", action="store_true", help="also rerun the cases recorded as failed")
    sweep.add_argument("--report", type=pathlib.Path, metavar="DIR", help="summarise the sweep folder DIR instead")
    sweep.add_argument("--max-cases", type=int, metavar="N", help="refuse a spec of more than N cases (default 10^6)")

    reach_cli.add_parser(sub)
    design_cli.add_parser(sub)

    tables = sub.add_parser(
        "tables",
        help="print (or --write into docs/) the reproduction tables (Markdown) of every paper scenario",
        description="Run the paper scenarios and print their tables beside the paper's figures. With --write, "
        "replace the blocks between '<!-- qpucm tables: NAME -->' and '<!-- /qpucm tables: NAME -->' in "
        f"DOCS/{REPRODUCTION_PAGE} (NAME: the scenario) or, with --matrix, DOCS/{MATRIX_PAGE} "
        f"(NAME: {MATRIX_BLOCK}) instead of printing.",
    )
    tables.add_argument("--projector", action="append", choices=PROJECTORS, help="projector(s) (default both)")
    tables.add_argument("--matrix", action="store_true", help="instead: every scenario on every robot, both backends")
    tables.add_argument("--scenario", action="append", choices=scenarios.names(), help="only these scenario(s)")
    tables.add_argument("--write", action="store_true", help="write the tables into the docs pages, not stdout")
    tables.add_argument("--docs", type=pathlib.Path, default=pathlib.Path("docs"), help="docs folder (default: docs)")
    p.commands = dict(sub.choices)
    return p


@contextmanager
def _path_bar(sc: Scenario, label: str) -> Iterator[Callable[[float, float], None]]:
    """A progress bar (on stderr) over the path's arc length [mm]; yields the callback
    ``progress(s, length)`` [m] of :func:`~qpucm.simulate`."""
    total = round(sc.path.length / MM, 1)
    shown = "{l_bar}{bar}| {n:.1f}/{total:.1f} mm of the path [{elapsed}]"
    with tqdm(desc=label, total=total, file=sys.stderr, mininterval=0.5, bar_format=shown) as bar:

        def progress(s: float, length: float) -> None:
            reached = min(round(s / MM, 1), total)
            if reached > bar.n:
                bar.update(reached - bar.n)

        yield progress


def _simulate(sc: Scenario, label: str, **options: Any) -> Result:
    """``simulate`` with a progress bar over the path (on stderr)."""
    with _path_bar(sc, label) as progress:
        return simulate(sc, progress=progress, **options)


def why_not_done(r: Result) -> str:
    """Why the run ``r`` did not reach the end of its path, in one line: the stop reason its
    metrics give, else the time limit or stop with where the tip was, and what held it there
    (a stall of the path progress, a joint at its limit, the UCM wall, failed steps)."""
    m, sc, tr = r.metrics, r.scenario, r.trajectory
    if m.get("stop_reason"):
        return f"{m.get('outcome', 'stopped')}: {m['stop_reason']}"
    if len(tr) == 0:
        return "no step was run"
    t, s, length = float(tr.t[-1]), float(tr.progress[-1]), sc.path.length
    if str(tr.phase[-1]) == "outside":
        where = f"with the tip still outside, {float(tr.e_app_mm[-1]):.3g} mm from the incision"
    else:
        where = f"at {s / MM:.1f} of {length / MM:.1f} mm of the path ({100.0 * s / length:.0f} %)"
    if t >= sc.duration - 0.5 * sc.dt:
        head = f"time limit {sc.duration:g} s reached {where}"
    else:
        head = f"stopped at t = {t:g} s {where}"
    causes = _causes(r)
    if not causes and t >= sc.duration - 0.5 * sc.dt:
        causes = ["--duration raises the time limit"]
    return head + "".join(f"; {c}" for c in causes)


def _causes(r: Result) -> list[str]:
    """What held the end of run ``r`` back, as short phrases (none if nothing did)."""
    sc, tr, causes = r.scenario, r.trajectory, []
    moved = np.flatnonzero(tr.progress < tr.progress[-1] - 1e-6)  # steps before the last micrometre of progress
    still = float(tr.t[-1] - tr.t[moved[-1] + 1]) if moved.size else float(tr.t[-1] - tr.t[0])
    if str(tr.phase[-1]) != "outside" and still >= STALL_S:
        causes.append(f"stalled: no path progress for the last {still:.3g} s")
    robot = r.robot
    if robot is not None and tr.q.size:
        q = tr.q[-1]
        tol = 1e-3 * (robot.q_max - robot.q_min)
        for j in np.flatnonzero((q <= robot.q_min + tol) | (q >= robot.q_max - tol)):
            side = "lower" if q[j] <= robot.q_min[j] + tol[j] else "upper"
            causes.append(f"joint {robot.model.names[int(j) + 1]} at its {side} limit")
    if sc.mode == "ucm" and str(tr.region[-1]) == "critical":
        causes.append(
            f"the tool against the UCM wall ({float(tr.d_rcm_mm[-1]):.3g} mm >= d_cri {sc.d_cri / MM:.3g} mm)"
        )
    failed = int(r.metrics.get("status_counts", {}).get("failed", 0))
    if failed:
        causes.append(f"{failed} failed steps (zero command)")
    return causes


def _exit_code(results: Sequence[Result]) -> int:
    """0 if every run reached the end of its path; 3 if the controller stopped one (stalled, or its
    state lost: ``metrics["outcome"]`` "stalled" or "fault"); else 1."""
    if all(r.completed for r in results):
        return 0
    return 3 if any(r.metrics.get("outcome") in ("stalled", "fault") for r in results) else 1


def _explain(results: dict[str, Result]) -> None:
    """One line on stderr for each run that did not reach the end of its path."""
    for label, r in results.items():
        if not r.completed:
            print(f"qpucm: {label} did not reach the end of its path: {why_not_done(r)}", file=sys.stderr)


def _write(result: Result, folder: pathlib.Path, run: dict[str, Any]) -> list[pathlib.Path]:
    """``run.json`` (for ``qpucm view``), ``metrics.json``, ``timeseries.csv`` and the plots of one run."""
    from .plots import save_plots

    folder.mkdir(parents=True, exist_ok=True)
    (folder / "run.json").write_text(json.dumps(run, indent=2) + "\n")
    (folder / "metrics.json").write_text(json.dumps(for_mode(result.metrics, result.scenario.mode), indent=2) + "\n")
    result.trajectory.to_csv(folder / "timeseries.csv")
    return [folder / "run.json", folder / "metrics.json", folder / "timeseries.csv", *save_plots(result, folder)]


def _simulate_options(args: argparse.Namespace, defaults: RunOptions, sc: Scenario) -> dict[str, Any]:
    """backend, solver, robot and projector: the command line's, else the scenario file's (a URDF
    robot placed for ``sc``, see :func:`_robot_option`)."""
    return {
        "backend": args.backend or defaults.backend,
        "solver": args.solver or defaults.solver,
        "robot": _robot_option(args, defaults, sc),
        "projector": args.projector or defaults.projector,
    }


def _robot_record(args: argparse.Namespace, defaults: RunOptions) -> str | dict[str, object] | None:
    """The run's robot as ``run.json`` records it: its name, or a URDF arm's ``[robot]`` table."""
    robot = _robot_choice(args, defaults)
    return robot.table() if isinstance(robot, UrdfArm) else robot


def _run(args: argparse.Namespace) -> int:
    base, defaults, overrides = _load(args.scenario, args)
    options = {**_simulate_options(args, defaults, base), "sensor": _sensor(args)}
    swept = base.paper.parameter if base.paper is not None else ""
    values = base.variants.get(swept, ()) if swept and swept not in overrides and not args.single else ()
    runs = [(base.replace(**{swept: v}), {swept: v}) for v in values] or [(base, {})]
    results: dict[str, Result] = {}
    written = []
    for sc, variant in runs:
        label = sc.name + "".join(f" {k}={v:g}" for k, v in variant.items())
        r = results[label] = _simulate(sc, label, **options)
        record = run_record(args.scenario, {**overrides, **variant}, options["backend"], _robot_record(args, defaults))
        written += _write(r, args.out.joinpath(*(f"{k}={v:g}" for k, v in variant.items())), record)
    paper = base.paper
    print(f"\n{base.name}: ours / paper ({paper.source if paper else 'no paper figures'})")
    print(table(rows_for(list(results.values()))))
    print("\nwrote " + ", ".join(str(p) for p in written))
    _explain(results)
    return _exit_code(list(results.values()))


def _serve_sim(args: argparse.Namespace) -> int:
    from .link.server import SimServer

    if not 0 <= args.port <= 65535:
        raise InvalidArgumentError("--port", "an integer in 0 .. 65535", args.port)
    logging.basicConfig(level=logging.INFO, stream=sys.stderr, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    secret = _secret(args.secret_file)
    if args.host not in ("127.0.0.1", "localhost", "::1") and secret is None:
        logging.getLogger("qpucm.serve-sim").warning("binding %s without a shared secret", args.host)
    server = SimServer(
        args.robot,
        host=args.host,
        port=args.port,
        rate=args.rate,
        state_rate=args.state_rate,
        watchdog=args.watchdog,
        lockstep=args.lockstep,
        secret=secret,
        max_linear_speed=args.max_linear_speed,
        max_angular_speed=args.max_angular_speed,
    )
    signal.signal(signal.SIGTERM, lambda *_: server.stop_serving())
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        server.close()
    return 0


def _drive(args: argparse.Namespace) -> int:
    from .link.client import drive

    logging.basicConfig(level=logging.INFO, stream=sys.stderr, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    sc, defaults, overrides = _load(args.scenario, args)
    options = _simulate_options(args, defaults, sc)
    sensor, secret = _sensor(args), _secret(args.secret_file)
    with _path_bar(sc, f"{sc.name} over {args.host}:{args.port}") as progress:
        r = drive(
            sc,
            args.host,
            args.port,
            sensor=sensor,
            secret=secret,
            deadline_periods=args.deadline_periods,
            reconnect_timeout=args.reconnect_timeout,
            progress=progress,
            **options,
        )
    record = run_record(args.scenario, overrides, options["backend"], _robot_record(args, defaults))
    written = _write(r, args.out, record)
    paper = sc.paper
    print(f"\n{sc.name} over the link: ours / paper ({paper.source if paper else 'no paper figures'})")
    print(table(rows_for([r])))
    print("\nwrote " + ", ".join(str(p) for p in written))
    _explain({f"{sc.name} over the link": r})
    return _exit_code([r])


def _compare(args: argparse.Namespace) -> int:
    sc, defaults = load_any(args.scenario)
    robot = _robot_option(args, defaults, sc)
    results: dict[str, Result] = {}
    for options in parse_backends(args.backends):
        label = options["backend"] + ":" + str(options.get("solver") or options.get("projector") or "")
        results[label.rstrip(":")] = _simulate(sc, label, robot=robot, **options)
    print(f"\n{sc.name}: backends side by side (ours / paper where the paper has a figure)")
    print(table(rows_for(list(results.values()))))
    from .plots import compare_errors

    args.out.mkdir(parents=True, exist_ok=True)
    fig = compare_errors(results)
    fig.savefig(args.out / "compare_errors.png", dpi=120)
    summary = {label: for_mode(r.metrics, r.scenario.mode) for label, r in results.items()}
    (args.out / "compare.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(f"\nwrote {args.out / 'compare_errors.png'}, {args.out / 'compare.json'}")
    _explain({f"{sc.name} with {label}": r for label, r in results.items()})
    return _exit_code(list(results.values()))


def _sweep(args: argparse.Namespace) -> int:
    from .sweep import SweepInterrupted, load_spec, run_sweep

    if args.report is not None:
        names = ("SPEC", "--out", "--workers", "--dask", "--max-cases")
        given = [name for name in names if getattr(args, name.strip("-").lower().replace("-", "_")) is not None]
        if given:
            raise InvalidArgumentError(
                "--report", "no SPEC, --out, --workers, --dask or --max-cases beside it", " ".join(given)
            )
        from .sweep.report import write_report

        text, written = write_report(args.report)
        print(text)
        print("\nwrote " + ", ".join(str(p) for p in written))
        return 0
    if args.spec is None or args.out is None:
        raise InvalidArgumentError("sweep", "SPEC --out DIR (run a sweep) or --report DIR", None)
    spec = load_spec(args.spec) if args.max_cases is None else load_spec(args.spec, args.max_cases)
    try:
        outcome = run_sweep(spec, args.out, workers=args.workers, dask=args.dask, retry_failed=args.retry_failed)
    except SweepInterrupted as e:
        print(f"qpucm: {e}", file=sys.stderr)
        return 130
    rate = f", {outcome.rate:.2f} cases/s" if outcome.ran else ""
    print(
        f"{outcome.total} cases: {outcome.ran} run now, {outcome.skipped} already recorded (skipped), "
        f"{outcome.failed} failed{rate}"
    )
    if outcome.failed:
        from .sweep.store import read_records

        for r in read_records(args.out, outcome.failed_keys[:5]).values():
            print(f"  failed {r['key']} ({r['backend']}, {r['robot']}, {r['params']}): {r['error']}")
    print(f"wrote {outcome.table} (qpucm sweep --report {args.out} for the summary and plots)")
    return 1 if outcome.failed else 0


def run_dirs(folder: pathlib.Path) -> list[pathlib.Path]:
    """The run folders (holding ``run.json``) that ``folder`` is or holds, sorted."""
    if (folder / "run.json").is_file():
        return [folder]
    return sorted(p.parent for p in folder.rglob("run.json")) if folder.is_dir() else []


def _view(args: argparse.Namespace) -> int:
    from .replay import replay

    found = run_dirs(args.run_dir)
    if not found:
        raise InvalidArgumentError(
            "RUN_DIR",
            "a folder written by 'qpucm run' or 'qpucm drive' (with run.json), or one above it",
            str(args.run_dir),
        )
    if len(found) > 1:
        shown = ", ".join(str(p) for p in found[:8]) + (", ..." if len(found) > 8 else "")
        raise InvalidArgumentError("RUN_DIR", f"one run folder ({args.run_dir} holds {len(found)}: give one)", shown)
    (run_dir,) = found
    live = args.open or args.html is None
    vis = replay(run_dir, html=args.html, open_browser=args.open)
    if args.html is not None:
        print(f"wrote {args.html}: the replay of {run_dir}, a self-contained file to open in a browser")
    if live:  # the viewer's server lives as long as this process: say where it is only while it serves
        print(f"live replay of {run_dir} at {vis.url()} (press Enter or Ctrl-C to stop it)", flush=True)
        _serve_until_stopped()
    return 0


def _serve_until_stopped() -> None:
    """Wait for Enter on a terminal, else for Ctrl-C or SIGTERM."""
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    try:
        if sys.stdin is not None and sys.stdin.isatty():
            input()
        else:
            signal.pause() if hasattr(signal, "pause") else input()
    except (KeyboardInterrupt, EOFError):
        pass


def _matrix(names: Sequence[str]) -> Iterator[str]:
    """Every scenario at its defaults, on robot None and ``MATRIX_ROBOTS``, with projection and hqp (DAQP):
    the lines of one Markdown table, each as soon as its runs are done."""
    cols = ("rcm_angle_deg.mean", "ucm_lateral_mm.max", "pf_mm.median", "joint_limit_violation", "completed")
    yield "| scenario | robot | backend | " + " | ".join(cols) + " | paper |"
    yield "|" + "---|" * (len(cols) + 4)
    for name in names:
        sc = scenarios.load(name)
        paper = sc.paper.by_variant.get(sc.lam, sc.paper.values) if sc.paper else {}
        ref = ", ".join(f"{k} {v:g}" for k, v in paper.items() if k.endswith(("mean", "median")))
        for robot in (None, *MATRIX_ROBOTS):
            for backend in BACKENDS:
                r = simulate(sc, backend=backend, robot=robot)
                cells = [
                    format_number(metric(r, "rcm_angle_deg.mean")),
                    format_number(metric(r, "ucm_lateral_mm.max")) if sc.mode == "ucm" else "-",
                    format_number(metric(r, "pf_mm.median")),
                    format_number(float(r.metrics["joint_limit_violation"])),
                    "yes" if r.completed else "no",
                ]
                yield f"| {name} | {robot or 'none'} | {backend} | " + " | ".join(cells) + f" | {ref or '-'} |"


def _reproduction(names: Sequence[str], projectors: Sequence[Projector]) -> Iterator[tuple[str, str]]:
    """``(scenario, block)``: each paper scenario's heading and table, ours beside the paper's figures."""
    for name in names:
        sc = scenarios.load(name)
        if sc.paper is None:
            continue
        if name == FIG3_BLOCK:  # its own table: both tools and backends (and ucm-vessel), not ours / paper
            yield name, fig3_block()
            continue
        variants = sc.variants.get(sc.paper.parameter, ()) if sc.paper.parameter else ()
        runs = [
            simulate(sc.replace(**{sc.paper.parameter: v}) if variants else sc, projector=proj)
            for proj in projectors
            for v in (variants or (None,))
        ]
        yield name, f"**{name}** — ours / paper, {sc.paper.source}\n\n" + table(rows_for(runs), markdown=True)


def _tables(args: argparse.Namespace) -> int:
    names = args.scenario or scenarios.names()
    projectors = args.projector or PROJECTORS
    if not args.write:
        if args.matrix:
            for line in _matrix(names):
                print(line, flush=True)
            return 0
        for _, block in _reproduction(names, projectors):
            print(f"\n{block}", flush=True)
        return 0
    # --write: the pages hold every scenario (and both projectors); check them before any run
    if args.matrix and args.scenario:
        raise InvalidArgumentError("--scenario", "none with --matrix --write (the matrix holds every scenario)", names)
    if args.projector and set(args.projector) != set(PROJECTORS):
        raise InvalidArgumentError("--projector", "every projector with --write (the pages show both)", args.projector)
    if args.matrix:
        page, blocks = MATRIX_PAGE, [MATRIX_BLOCK]
    else:
        page, blocks = REPRODUCTION_PAGE, [n for n in names if scenarios.load(n).paper is not None]
    check_pages(args.docs, {page: blocks})
    if args.matrix:
        generated = {MATRIX_BLOCK: "\n".join(_matrix(names))}
    else:
        generated = dict(_reproduction(names, projectors))
    write_blocks(args.docs / page, generated)
    print(f"wrote {', '.join(generated)} into {args.docs / page}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``qpucm`` command."""
    parser = _parser()
    args, unknown = parser.parse_known_args(argv)
    if unknown:  # the subcommand's parser names its own options in the hint
        parser.commands.get(args.command, parser).error("unrecognized arguments: " + " ".join(unknown))
    commands = {
        "run": _run,
        "compare": _compare,
        "view": _view,
        "tables": _tables,
        "sweep": _sweep,
        "reach": reach_cli.main,
        "design-tool": design_cli.main,
        "serve-sim": _serve_sim,
        "drive": _drive,
        "solvers": _solvers,
    }
    try:
        if args.command == "list":
            for name in scenarios.names():
                print(f"{name:28s} {scenarios.load(name).description}")
            return 0
        return commands[args.command](args)
    except QpucmError as exc:  # bad input: one line, exit code 2
        if args.debug:
            traceback.print_exc()
        print(f"qpucm: error: {exc}", file=sys.stderr)
        return 2
    except Exception as exc:  # a run that failed: one line, exit code 1
        if args.debug:
            traceback.print_exc()
        print(f"qpucm: run failed: {type(exc).__name__}: {exc} (--debug for the traceback)", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
