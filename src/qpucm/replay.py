"""3D replay of a run with Pinocchio's Meshcat visualiser, live or as a self-contained HTML file.

A run folder written by ``qpucm run`` holds ``run.json`` (what was run) and ``timeseries.csv``
(the logged poses and joint positions); :func:`replay` rebuilds the scene from them: the robot
(its URDF's meshes, a URDF arm's from its file; the hexapod's platform as a plate), the tool (its centre
line and its body, the capsules of :attr:`Scenario.tool_body <qpucm.Scenario.tool_body>` at their
diameters), the incision point (and the UCM wall), the scenario's obstacles (see-through meshes
under ``scene/obstacles/<name>``, coloured as in the plots), the reference path and the tip's
trace, and animates it. :func:`replay_result` replays a :class:`~qpucm.sim.Result` directly (a
scenario built in Python, which a run folder cannot name). The camera is framed on the incision
scene (path, tip trace, incision and wall), whose size is millimetres, not on the robot.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import pathlib
import warnings
from typing import Any

import numpy as np
import pinocchio as pin

from .errors import InvalidArgumentError
from .obstacles import Capsule
from .robots import Robot, place_for
from .robots.body_clearance import MAX_GEOMETRIES, element_count
from .scenario import Scenario
from .scenario_file import load_any, robot_table
from .sim import Result

FPS = 25  # animation frames per second of simulated time
FOV_DEG = 75.0  # the vertical field of view of Meshcat's default camera [deg]
_MARGIN = 1.2  # the camera stands this much farther than the distance at which the scene fills the view
_MIN_RADIUS = 5e-3  # [m] the smallest scene radius framed
OBSTACLE_OPACITY = 0.45
_BODY_RESOLUTION = 16  # points around each capsule of the tool's body
#: Most vertices over the meshes a robot is drawn with (counted once Pinocchio has loaded them; the catalog's arms
#: have 16,000 to 89,000): beyond, the other kind of geometry, else its joints as spheres.
MAX_REPLAY_VERTICES = 1_000_000


def run_record(
    scenario: str, overrides: dict[str, float], backend: str, robot: str | dict[str, object] | None
) -> dict[str, Any]:
    """What ``run.json`` holds: enough to rebuild the scene of a run (``robot``: a name, or a URDF arm's
    ``[robot]`` table, :meth:`~qpucm.robots.UrdfArm.table`)."""
    return {"scenario": scenario, "overrides": overrides, "backend": backend, "robot": robot}


def _read_run(folder: pathlib.Path) -> tuple[Scenario, Robot | None, np.ndarray, np.ndarray, np.ndarray]:
    """The scenario, the robot, and per step: time [s], oMe as XYZQUAT (N, 7), q (N, nq)."""
    run_file, series = folder / "run.json", folder / "timeseries.csv"
    for needed in (run_file, series):
        if not needed.is_file():
            raise InvalidArgumentError("run_dir", f"a folder written by 'qpucm run' (with {needed.name})", str(folder))
    run = json.loads(run_file.read_text())
    sc, _ = load_any(run["scenario"], run.get("overrides", {}))
    recorded = run.get("robot")
    arm = robot_table(recorded, str(run_file), sc.tool) if isinstance(recorded, dict) else recorded
    robot = place_for(arm, sc)[0] if arm else None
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
    """Geometry to draw ``robot`` with, on its model (its base placement included): its URDF's visual
    geometry, else its collision geometry (meshes that cannot be read: the other kind), without the links past
    the tool mount (the gripper the tool replaces); the hexapod's platform as a plate; else a sphere at each
    joint, for a URDF without geometry."""
    import coal

    geom = pin.GeometryModel()
    if robot.urdf:
        for kind, tag in ((pin.GeometryType.VISUAL, "visual"), (pin.GeometryType.COLLISION, "collision")):
            count = element_count(robot, tag)
            if count > MAX_GEOMETRIES:
                warnings.warn(
                    f"{robot.name}: {count} <{tag}> elements, beyond {MAX_GEOMETRIES}: not drawn", stacklevel=2
                )
                continue
            try:
                found = pin.buildGeomFromUrdfString(robot.model, robot.urdf, kind, None, list(robot.package_dirs))
            except (ValueError, RuntimeError):  # a mesh not found, a file assimp cannot read
                continue
            kept = [obj for obj in found.geometryObjects if not robot.beyond_mount(obj.parentFrame)]
            vertices = sum(int(o.geometry.num_vertices) for o in kept if isinstance(o.geometry, coal.BVHModelBase))
            if vertices > MAX_REPLAY_VERTICES:
                too_many = f"{robot.name}: {tag} meshes of {vertices} vertices, beyond {MAX_REPLAY_VERTICES}: not drawn"
                warnings.warn(too_many, stacklevel=2)
                continue
            for obj in kept:
                geom.addGeometryObject(obj)
            if geom.ngeoms:
                return geom
    if robot.name == "hexapod":
        plate = pin.GeometryObject("platform", robot.model.njoints - 1, pin.SE3.Identity(), coal.Cylinder(0.06, 0.01))
        plate.placement = pin.SE3(pin.exp3(np.array([np.pi / 2, 0.0, 0.0])), np.array([0.0, -0.01, 0.0]))
        plate.meshColor = np.array([0.6, 0.6, 0.65, 1.0])
        geom.addGeometryObject(plate)
        return geom
    for j in range(1, robot.model.njoints):
        joint = pin.GeometryObject(f"joint_{j}", j, pin.SE3.Identity(), coal.Sphere(0.015))
        joint.meshColor = np.array([0.6, 0.6, 0.65, 1.0])
        geom.addGeometryObject(joint)
    return geom


def scene_points(sc: Scenario, oMe: np.ndarray) -> np.ndarray:
    """The points (n, 3) of the incision scene in the world [m]: the path, the tip's trace along the
    logged poses ``oMe`` (N, 7 XYZQUAT), the incision point and, for UCM, the wall circle ``d_cri``."""
    path = np.array([sc.incision.act(p) for p in sc.path.points])
    trace = np.array([pin.XYZQUATToSE3(x).act(sc.tool.tip) for x in oMe]).reshape(-1, 3)
    points = [path, trace, sc.incision.translation[None, :]]
    if sc.mode == "ucm":
        a = np.linspace(0.0, 2 * np.pi, 73)
        points.append(np.array([sc.incision.act(sc.d_cri * np.array([np.cos(x), 0.0, np.sin(x)])) for x in a]))
    return np.vstack(points)


def camera_view(sc: Scenario, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where Meshcat's camera looks from to frame ``points`` (n, 3) [m, world]: the target (3,),
    the middle of their bounding box, and the camera's position (3,) in the world.

    The camera looks from outside the body (against ``r_y``) and aside, from the distance at which
    the sphere around the points fills the vertical field of view, times a margin.
    """
    lo, hi = points.min(axis=0), points.max(axis=0)
    target = (lo + hi) / 2.0
    radius = max(float(np.max(np.linalg.norm(points - target, axis=1))), _MIN_RADIUS)
    distance = _MARGIN * radius / math.sin(math.radians(FOV_DEG) / 2.0)
    R = sc.incision.rotation
    direction = -R[:, 1] + 0.6 * (R[:, 0] + R[:, 2])  # out of the body and aside
    return target, target + distance * direction / np.linalg.norm(direction)


def obstacle_nodes(sc: Scenario) -> list[str]:
    """The Meshcat node name of each of ``sc``'s obstacles (under ``scene/obstacles``): its name, with
    ``/`` (a path separator there) as ``_`` and a ``-i`` suffix where two would coincide."""
    nodes: list[str] = []
    for i, ob in enumerate(sc.obstacles):
        node = ob.name.replace("/", "_")
        nodes.append(f"{node}-{i}" if node in nodes else node)
    return nodes


def tool_body_mesh(sc: Scenario, resolution: int = _BODY_RESOLUTION) -> tuple[np.ndarray, np.ndarray]:
    """The surface of the tool's body (the capsules of ``sc.tool_body``) in R_e [m]: vertices (n, 3)
    and triangles (m, 3) wound outward, the capsules' surfaces one after another."""
    from .plots import outward

    vertices, faces, offset = [], [], 0
    for seg in sc.tool_body.segments:
        v, f = Capsule(seg.radius, seg.a, seg.b, name="tool").surface(resolution)
        vertices.append(v)
        faces.append(outward(v, f) + offset)
        offset += len(v)
    return np.vstack(vertices), np.vstack(faces)


def replay(run_dir: str | pathlib.Path, html: str | pathlib.Path | None = None, open_browser: bool = False) -> Any:
    """Replay the run in ``run_dir`` in Meshcat; with ``html``, write a self-contained HTML file.

    Returns the ``meshcat.Visualizer``: its local server (on 127.0.0.1, at ``.url()``) lives as long
    as this process does.
    """
    sc, robot, t, oMe, q = _read_run(pathlib.Path(run_dir))
    return _replay(sc, robot, t, oMe, q, html, open_browser)


def replay_result(result: Result, html: str | pathlib.Path | None = None, open_browser: bool = False) -> Any:
    """Replay ``result`` as :func:`replay` does a run folder (the same scene, from the run itself)."""
    tr = result.trajectory
    q = np.asarray(tr.q).reshape(len(tr), -1) if result.robot is not None else np.zeros((len(tr), 0))
    return _replay(result.scenario, result.robot, tr.t, tr.oMe, q, html, open_browser)


def _replay(
    sc: Scenario,
    robot: Robot | None,
    t: np.ndarray,
    oMe: np.ndarray,
    q: np.ndarray,
    html: str | pathlib.Path | None,
    open_browser: bool,
) -> Any:
    import meshcat
    import meshcat.animation as mc_anim
    import meshcat.geometry as mg
    from matplotlib.colors import to_hex
    from pinocchio.visualize import MeshcatVisualizer

    from .plots import obstacle_colour, outward

    with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints its URL, which may not outlive us
        vis = meshcat.Visualizer()
    # Everything is drawn under "scene", shifted so that the framed target sits at the world origin:
    # Meshcat's orbit controls look at the origin whatever the camera's frame
    target, eye = camera_view(sc, scene_points(sc, oMe))
    scene = vis["scene"]
    scene.set_transform(pin.SE3(np.eye(3), -target).homogeneous)
    viz = None
    if robot is not None:
        viz = MeshcatVisualizer(robot.model, pin.GeometryModel(), _visual_model(robot))
        viz.initViewer(viewer=vis)
        viz.loadViewerModel(rootNodeName="scene/robot")
    o_path = np.array([sc.incision.act(p) for p in sc.path.points]).T
    scene["path"].set_object(mg.Line(mg.PointsGeometry(o_path), mg.LineBasicMaterial(color=0x222222)))
    scene["incision"].set_object(mg.Sphere(0.4e-3), mg.MeshLambertMaterial(color=0xD62728))
    scene["incision"].set_transform(sc.incision.homogeneous)
    if sc.mode == "ucm":
        a = np.linspace(0.0, 2 * np.pi, 73)
        ring = np.array([sc.incision.act(sc.d_cri * np.array([np.cos(x), 0.0, np.sin(x)])) for x in a]).T
        scene["wall"].set_object(mg.Line(mg.PointsGeometry(ring), mg.LineBasicMaterial(color=0xD62728)))
    if sc.obstacles:
        obstacles = scene["obstacles"]
        obstacles.set_transform(sc.incision.homogeneous)  # the obstacles' surfaces are in R_r
        for i, (ob, node) in enumerate(zip(sc.obstacles, obstacle_nodes(sc), strict=True)):
            vertices, faces = ob.surface()
            faces = outward(vertices, faces)
            colour = int(to_hex(obstacle_colour(i))[1:], 16)
            material = mg.MeshLambertMaterial(color=colour, opacity=OBSTACLE_OPACITY, transparent=True)
            obstacles[node].set_object(mg.TriangularMeshGeometry(vertices, faces), material)
    tool = sc.tool.sample(60).T
    scene["tool"].set_object(mg.Line(mg.PointsGeometry(tool), mg.LineBasicMaterial(color=0x1F77B4, linewidth=4)))
    body = mg.TriangularMeshGeometry(*tool_body_mesh(sc))
    scene["tool"]["body"].set_object(body, mg.MeshLambertMaterial(color=0x9DB9D5))  # opaque: overlapping capsules
    tip_trace = np.array([pin.XYZQUATToSE3(x).act(sc.tool.tip) for x in oMe]).T
    scene["tip_trace"].set_object(mg.Line(mg.PointsGeometry(tip_trace), mg.LineBasicMaterial(color=0x2CA02C)))

    anim = mc_anim.Animation(default_framerate=FPS)
    every = max(1, round(1.0 / (FPS * sc.dt)))
    frames = list(range(0, len(t), every))
    if frames[-1] != len(t) - 1:
        frames.append(len(t) - 1)
    for frame, k in enumerate(frames):
        with anim.at_frame(vis, frame) as f:
            f["scene/tool"].set_transform(pin.XYZQUATToSE3(oMe[k]).homogeneous)
            if viz is not None:
                viz.viewer = f  # record the robot's placements into this frame
                viz.display(q[k])
    if viz is not None:
        viz.viewer = vis
        viz.display(q[0])
    scene["tool"].set_transform(pin.XYZQUATToSE3(oMe[0]).homogeneous)
    vis.set_animation(anim, play=True, repetitions=1)
    # the camera's position is set in its frame "rotated", turned +90 deg about x (y up):
    # a world offset (x, y, z) is (x, z, -y) there
    x, y, z = eye - target
    camera = vis["/Cameras/default/rotated/<object>"]
    camera.set_property("position", [float(x), float(z), float(-y)])
    camera.set_property("near", float(np.linalg.norm(eye - target)) / 100.0)  # the default, 1 cm, cuts a mm scene
    if html is not None:
        pathlib.Path(html).write_text(vis.static_html(), encoding="utf-8")
    if open_browser:
        vis.open()
    return vis
