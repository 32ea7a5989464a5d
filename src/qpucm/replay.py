"""3D replay of a run with Pinocchio's Meshcat visualiser, live or as a self-contained HTML file.

A run folder written by ``qpucm run`` holds ``run.json`` (what was run) and ``timeseries.csv``
(the logged poses and joint positions); :func:`replay` rebuilds the scene from them: the robot
(Panda meshes from example-robot-data, the hexapod's platform as a plate), the tool, the
incision point (and the UCM wall), the reference path and the tip's trace, and animates it.
"""

from __future__ import annotations

import csv
import json
import pathlib
from typing import Any

import numpy as np
import pinocchio as pin

from .errors import InvalidArgumentError
from .robots import Robot, place_for
from .scenario import Scenario
from .scenario_file import load_any

FPS = 25  # animation frames per second of simulated time


def run_record(scenario: str, overrides: dict[str, float], backend: str, robot: str | None) -> dict[str, Any]:
    """What ``run.json`` holds: enough to rebuild the scene of a run."""
    return {"scenario": scenario, "overrides": overrides, "backend": backend, "robot": robot}


def _read_run(folder: pathlib.Path) -> tuple[Scenario, Robot | None, np.ndarray, np.ndarray, np.ndarray]:
    """The scenario, the robot, and per step: time [s], oMe as XYZQUAT (N, 7), q (N, nq)."""
    run_file, series = folder / "run.json", folder / "timeseries.csv"
    for needed in (run_file, series):
        if not needed.is_file():
            raise InvalidArgumentError("run_dir", f"a folder written by 'qpucm run' (with {needed.name})", str(folder))
    run = json.loads(run_file.read_text())
    sc, _ = load_any(run["scenario"], run.get("overrides", {}))
    robot = place_for(run["robot"], sc)[0] if run.get("robot") else None
    with open(series, newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    header, data = rows[0], rows[1:]
    col = {name: i for i, name in enumerate(header)}
    t = np.array([float(r[col["t_s"]]) for r in data])
    pose_cols = [col[f"oMe_{n}"] for n in ("x_m", "y_m", "z_m", "qx", "qy", "qz", "qw")]
    oMe = np.array([[float(r[i]) for i in pose_cols] for r in data])
    q_cols = [col[f"q{j}"] for j in range(robot.nq)] if robot is not None else []
    q = np.array([[float(r[i]) for i in q_cols] for r in data]).reshape(len(data), len(q_cols))
    return sc, robot, t, oMe, q


def _visual_model(robot: Robot) -> pin.GeometryModel:
    """Visual geometry matching ``robot.model`` (its joints and base placement)."""
    import coal

    geom = pin.GeometryModel()
    if robot.name == "panda":
        import example_robot_data as erd

        full = erd.load("panda")
        fingers = [full.model.getJointId(n) for n in ("panda_finger_joint1", "panda_finger_joint2")]
        _, (visual,) = pin.buildReducedModel(full.model, [full.visual_model], fingers, pin.neutral(full.model))
        for obj in visual.geometryObjects:
            if obj.parentJoint == 0:  # attached to the world: follows the base placement
                obj.placement = robot.base * obj.placement
            geom.addGeometryObject(obj)
        return geom
    plate = pin.GeometryObject("platform", robot.model.njoints - 1, pin.SE3.Identity(), coal.Cylinder(0.06, 0.01))
    plate.placement = pin.SE3(pin.exp3(np.array([np.pi / 2, 0.0, 0.0])), np.array([0.0, -0.01, 0.0]))
    plate.meshColor = np.array([0.6, 0.6, 0.65, 1.0])
    geom.addGeometryObject(plate)
    return geom


def replay(run_dir: str | pathlib.Path, html: str | pathlib.Path | None = None, open_browser: bool = False) -> str:
    """Replay the run in ``run_dir`` in Meshcat; with ``html``, write a self-contained HTML file.

    Returns the viewer's URL (a local Meshcat server, on 127.0.0.1).
    """
    import meshcat
    import meshcat.animation as mc_anim
    import meshcat.geometry as mg
    from pinocchio.visualize import MeshcatVisualizer

    sc, robot, t, oMe, q = _read_run(pathlib.Path(run_dir))
    vis = meshcat.Visualizer()
    viz = None
    if robot is not None:
        viz = MeshcatVisualizer(robot.model, pin.GeometryModel(), _visual_model(robot))
        viz.initViewer(viewer=vis)
        viz.loadViewerModel()
    o_path = np.array([sc.incision.act(p) for p in sc.path.points]).T
    vis["path"].set_object(mg.Line(mg.PointsGeometry(o_path), mg.LineBasicMaterial(color=0x222222)))
    vis["incision"].set_object(mg.Sphere(0.4e-3), mg.MeshLambertMaterial(color=0xD62728))
    vis["incision"].set_transform(sc.incision.homogeneous)
    if sc.mode == "ucm":
        a = np.linspace(0.0, 2 * np.pi, 73)
        ring = np.array([sc.incision.act(sc.d_cri * np.array([np.cos(x), 0.0, np.sin(x)])) for x in a]).T
        vis["wall"].set_object(mg.Line(mg.PointsGeometry(ring), mg.LineBasicMaterial(color=0xD62728)))
    tool = sc.tool.sample(60).T
    vis["tool"].set_object(mg.Line(mg.PointsGeometry(tool), mg.LineBasicMaterial(color=0x1F77B4, linewidth=4)))
    tip_trace = np.array([pin.XYZQUATToSE3(x).act(sc.tool.tip) for x in oMe]).T
    vis["tip_trace"].set_object(mg.Line(mg.PointsGeometry(tip_trace), mg.LineBasicMaterial(color=0x2CA02C)))

    anim = mc_anim.Animation(default_framerate=FPS)
    every = max(1, round(1.0 / (FPS * sc.dt)))
    frames = list(range(0, len(t), every))
    if frames[-1] != len(t) - 1:
        frames.append(len(t) - 1)
    for frame, k in enumerate(frames):
        with anim.at_frame(vis, frame) as f:
            f["tool"].set_transform(pin.XYZQUATToSE3(oMe[k]).homogeneous)
            if viz is not None:
                viz.viewer = f  # record the robot's placements into this frame
                viz.display(q[k])
    if viz is not None:
        viz.viewer = vis
        viz.display(q[0])
    vis["tool"].set_transform(pin.XYZQUATToSE3(oMe[0]).homogeneous)
    vis.set_animation(anim, play=True, repetitions=1)
    # look at the incision from above and aside, from about three times the scene's size
    size = 1.5 if robot is not None else 3.0 * sc.tool.length
    vis["/Cameras/default"].set_transform(pin.SE3(np.eye(3), sc.incision.translation).homogeneous)
    vis["/Cameras/default/rotated/<object>"].set_property("position", [size, 0.6 * size, size])
    if html is not None:
        pathlib.Path(html).write_text(vis.static_html(), encoding="utf-8")
    if open_browser:
        vis.open()
    return str(vis.url())
