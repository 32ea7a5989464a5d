"""The ``qpucm`` command's arguments (argparse): every subcommand and its options, and errors of one line
with a hint."""

from __future__ import annotations

import argparse
import difflib
import pathlib
import re
from typing import NoReturn

from .. import __version__, scenarios
from ..errors import UnknownNameError
from ..hierarchy import BACKENDS, PROJECTORS
from ..hierarchy.hqp import check_solver
from ..reach import cli as reach_cli
from ..reach import design_cli
from ..robots import ROBOTS
from ..tables import MATRIX_BLOCK, MATRIX_PAGE, REPRODUCTION_PAGE
from .options import OVERRIDES


class Parser(argparse.ArgumentParser):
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


def _solver(text: str) -> str:
    """``--solver``: one of :func:`~qpucm.hierarchy.hqp.solver_names` (argparse's message for a bad one)."""
    try:
        return check_solver(text)
    except UnknownNameError as e:
        raise argparse.ArgumentTypeError(f"invalid choice: '{text}' (choose from {', '.join(e.valid)})") from None


def build_parser() -> Parser:
    """The ``qpucm`` parser with every subcommand (``Parser.commands`` holds theirs, by name)."""
    p = Parser(prog="qpucm", description="Constrained motion (RCM/UCM) of surgical tools.")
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
