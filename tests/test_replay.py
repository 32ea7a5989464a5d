"""The 3D replay: `qpucm view RUN_DIR --html FILE` exports a scene that headless Chromium renders, and its
camera frames the incision scene. Only the rendering needs Debian's Chromium."""

from __future__ import annotations

import math
import os
import pathlib
import shutil
import signal
import subprocess
import sys

import matplotlib.image as mpimg
import numpy as np
import pytest

import qpucm
from qpucm.replay import FOV_DEG, _visual_model, camera_view, scene_points
from qpucm.robots import place_for

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
# .ci/run installs it; elsewhere it may be absent
needs_chromium = pytest.mark.skipif(
    CHROMIUM is None and os.environ.get("CI") != "true",
    reason="Debian's chromium is not installed (apt-get install chromium)",
)


def _qpucm(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "qpucm", *args], capture_output=True, text=True, timeout=600)


def _in_view(eye: np.ndarray, target: np.ndarray, points: np.ndarray, aspect: float = 4 / 3) -> np.ndarray:
    """``points`` (n, 3) [m] in the normalised view [-1, 1]^2 of a camera at ``eye`` looking at ``target``
    (z up, Meshcat's vertical field of view); NaN rows behind the camera."""
    forward = (target - eye) / np.linalg.norm(target - eye)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    v = points - eye
    depth = v @ forward
    half = math.tan(math.radians(FOV_DEG) / 2.0)
    xy = np.column_stack([v @ right / (half * aspect), v @ up / half]) / depth[:, None]
    xy[depth <= 0] = np.nan
    return xy


@pytest.mark.parametrize("robot", [None, "panda"])
def test_the_camera_frames_the_millimetre_scale_incision_scene(robot: str | None) -> None:
    sc = qpucm.scenarios.load("bench-ucm-spiral-curved", duration=8.0)
    r = qpucm.simulate(sc, robot=robot)
    target, eye = camera_view(sc, scene_points(sc, r.trajectory.oMe))
    path = np.array([sc.incision.act(p) for p in sc.path.points])
    tip = r.trajectory.tip @ sc.incision.rotation.T + sc.incision.translation
    for points in (path, tip, sc.incision.translation[None, :]):
        xy = _in_view(eye, target, points)
        assert np.all(np.abs(xy) <= 1.0), "the whole scene is in view"
    xy = _in_view(eye, target, path)
    extent = np.ptp(xy, axis=0).max() / 2.0
    assert extent > 0.3, f"the path fills {extent:.0%} of the view: too small to see without zooming"


@pytest.mark.parametrize("name", ["panda", "ur5", "kinova"])
def test_a_robot_is_drawn_with_its_urdf_meshes_less_the_links_past_the_tool_mount(name: str) -> None:
    robot, _ = place_for(name, qpucm.scenarios.load("bench-rcm-spiral"))
    geom = _visual_model(robot)
    frames = [robot.model.frames[g.parentFrame].name for g in geom.geometryObjects]
    assert geom.ngeoms >= 6 and all(g.meshPath for g in geom.geometryObjects), frames  # meshes, not a plate
    assert not any(robot.beyond_mount(g.parentFrame) for g in geom.geometryObjects)
    if name == "panda":  # its hand and fingers are past the flange R_e is on: the tool takes their place
        assert not any("hand" in f or "finger" in f for f in frames), frames


def test_a_urdf_arm_run_replays_from_its_folder(tmp_path: pathlib.Path) -> None:
    from test_any_arm import SIX_JOINTS  # a URDF without geometry: a sphere at each joint

    urdf = tmp_path / "six.urdf"
    urdf.write_text(SIX_JOINTS, encoding="utf-8")
    run_dir, html = tmp_path / "run", tmp_path / "replay.html"
    arm = [
        "--robot",
        str(urdf),
        "--mount-frame",
        "flange",
        "--mount-rpy-deg",
        "90",
        "0",
        "0",
        "--lock-joint",
        "finger_joint",
    ]
    out = _qpucm("run", "bench-rcm-spiral", "--single", "--duration", "1", *arm, "--out", str(run_dir))
    assert out.returncode in (0, 1), out.stderr
    out = _qpucm("view", str(run_dir), "--html", str(html))
    assert out.returncode == 0, out.stderr  # the arm is built again from run.json's [robot] table
    assert html.stat().st_size > 100_000
    robot, _ = place_for(
        qpucm.robots.UrdfArm(str(urdf), "flange", locked_joints=("finger_joint",)),
        qpucm.scenarios.load("bench-rcm-spiral"),
    )
    assert _visual_model(robot).ngeoms == robot.model.njoints - 1


def test_a_robot_beyond_the_replay_budgets_is_drawn_as_spheres(tmp_path: pathlib.Path) -> None:
    from test_any_arm import SIX_JOINTS

    from qpucm.robots.body_clearance import MAX_GEOMETRIES

    box = '<visual><geometry><box size="0.01 0.01 0.01"/></geometry></visual>'
    urdf = tmp_path / "boxes.urdf"
    urdf.write_text(SIX_JOINTS.replace('<link name="l1"/>', f'<link name="l1">{box * (MAX_GEOMETRIES + 1)}</link>'))
    arm = qpucm.robots.UrdfArm(str(urdf), "flange", locked_joints=("finger_joint",))
    robot, _ = place_for(arm, qpucm.scenarios.load("bench-rcm-spiral"))
    with pytest.warns(UserWarning, match=rf"{MAX_GEOMETRIES + 1} <visual> elements, beyond {MAX_GEOMETRIES}"):
        geom = _visual_model(robot)
    assert geom.ngeoms == robot.model.njoints - 1  # a sphere at each joint


def test_a_broken_robot_table_in_run_json_is_named(tmp_path: pathlib.Path) -> None:
    run_dir = tmp_path / "run"
    out = _qpucm("run", "bench-rcm-spiral", "--single", "--duration", "0.2", "--out", str(run_dir))
    assert out.returncode in (0, 1), out.stderr
    record = run_dir / "run.json"
    text = record.read_text(encoding="utf-8").replace(
        '"robot": null', '"robot": {"urdf": "gone.urdf", "mount_frame": "x"}'
    )
    record.write_text(text, encoding="utf-8")
    out = _qpucm("view", str(run_dir), "--html", str(tmp_path / "x.html"))
    assert out.returncode == 2 and "run.json: robot.urdf: expected" in out.stderr, out.stderr


@needs_chromium
@pytest.mark.parametrize("robot", ["none", "panda"])
def test_exported_replay_renders_in_headless_chromium(tmp_path: pathlib.Path, robot: str) -> None:
    assert CHROMIUM is not None, "CI must install Debian's chromium (see .ci/run)"
    run_dir = tmp_path / "run"
    out = _qpucm("run", "bench-rcm-spiral", "--duration", "6", "--robot", robot, "--out", str(run_dir))
    assert out.returncode in (0, 1), out.stderr  # a 6 s run does not reach the end of the path
    html = tmp_path / "replay.html"
    out = _qpucm("view", str(run_dir), "--html", str(html))
    assert out.returncode == 0, out.stderr
    assert html.stat().st_size > 100_000 and "animation" in html.read_text(encoding="utf-8")
    empty = tmp_path / "empty.html"
    empty.write_text(_empty_scene_html(), encoding="utf-8")
    scene, baseline = _screenshot(html, tmp_path / "shot.png"), _screenshot(empty, tmp_path / "empty.png")
    assert scene.shape[:2] == (600, 800)
    # not blank: compared with an empty Meshcat scene (its sky and grid), the replay changes many pixels
    changed = np.any(np.abs(scene - baseline) > 0.1, axis=-1).mean()
    assert changed > 0.005, f"only {changed:.2%} of the pixels differ from an empty scene"


def _empty_scene_html() -> str:
    import meshcat

    vis = meshcat.Visualizer()
    vis.delete()
    return str(vis.static_html())


def _screenshot(html: pathlib.Path, png: pathlib.Path, attempts: int = 3) -> np.ndarray:
    """Headless Chromium's screenshot of ``html``. Chromium's virtual-time mode now and then hangs
    on a busy machine: such an attempt is killed (its whole process group) and made afresh."""
    assert CHROMIUM is not None
    for attempt in range(attempts):
        profile = png.parent / f"chromium-{png.stem}-{attempt}"
        command = [
            CHROMIUM,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-background-networking",
            "--disable-quic",
            "--no-first-run",
            "--disable-component-update",
            "--disable-sync",
            f"--user-data-dir={profile}",
            "--window-size=800,600",
            "--virtual-time-budget=5000",
            f"--screenshot={png}",
            html.as_uri(),
        ]
        proc = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
        try:
            _, err = proc.communicate(timeout=90)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
            continue
        assert proc.returncode == 0, err.decode(errors="replace")[-2000:]
        return np.asarray(mpimg.imread(png)[..., :3], dtype=float)
    raise AssertionError(f"headless Chromium did not render {html.name} in {attempts} attempts of 90 s")
