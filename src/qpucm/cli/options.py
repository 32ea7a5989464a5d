"""The command line's options as the library's objects: the scenario and its overrides (in the scenario
files' units), the robot (a name or a URDF arm), the camera, the link's secret."""

from __future__ import annotations

import argparse
import math
import os
import pathlib
import re
from typing import Any

from .._validate import non_negative
from ..errors import InvalidArgumentError
from ..robots import Robot, UrdfArm, place_for
from ..scenario import Scenario
from ..scenario_file import RunOptions, ScenarioFileError, load_any
from ..sensor import PoseSensor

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


def _overrides(args: argparse.Namespace) -> dict[str, float]:
    """The overridden scenario fields, in SI units."""
    return {k: getattr(args, k) * OVERRIDES[k][1] for k in OVERRIDES if getattr(args, k) is not None}


def load_scenario(scenario: str, args: argparse.Namespace) -> tuple[Scenario, RunOptions, dict[str, float]]:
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


def robot_option(args: argparse.Namespace, defaults: RunOptions, sc: Scenario) -> str | Robot | None:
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


def sensor_of(args: argparse.Namespace) -> PoseSensor | None:
    """The camera of ``--camera-*`` (None without ``--camera-rate``); noise in mm and deg, latency in s."""
    if args.camera_rate is None:
        return None
    return PoseSensor(
        rate=args.camera_rate,
        position_noise=1e-3 * non_negative("--camera-noise-mm", args.camera_noise_mm),
        orientation_noise=math.radians(non_negative("--camera-noise-deg", args.camera_noise_deg)),
        latency=non_negative("--camera-latency", args.camera_latency),
        seed=args.camera_seed,
    )


def secret_of(path: pathlib.Path | None) -> bytes | None:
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


def simulate_options(args: argparse.Namespace, defaults: RunOptions, sc: Scenario) -> dict[str, Any]:
    """backend, solver, robot and projector: the command line's, else the scenario file's (a URDF
    robot placed for ``sc``, see :func:`robot_option`)."""
    return {
        "backend": args.backend or defaults.backend,
        "solver": args.solver or defaults.solver,
        "robot": robot_option(args, defaults, sc),
        "projector": args.projector or defaults.projector,
    }


def robot_record(args: argparse.Namespace, defaults: RunOptions) -> str | dict[str, object] | None:
    """The run's robot as ``run.json`` records it: its name, or a URDF arm's ``[robot]`` table."""
    robot = _robot_choice(args, defaults)
    return robot.table() if isinstance(robot, UrdfArm) else robot
