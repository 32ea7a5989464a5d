"""Obstacles in the results: the 3D path plot draws them, errors.png gains a clearance panel, the replay
shows them (and the tool's body); runs without obstacles keep their figures as they were."""

from __future__ import annotations

import base64
import dataclasses
import json
import pathlib
import re
from typing import Any

import msgpack
import numpy as np
import pytest
from matplotlib.axes import Axes
from matplotlib.collections import PolyCollection
from matplotlib.colors import to_hex
from matplotlib.figure import Figure
from mpl_toolkits.mplot3d.art3d import Poly3DCollection

import qpucm
from qpucm import plots, replay
from qpucm.obstacles import Box, Capsule, Sphere
from qpucm.sim import Result

MM = 1e3


def _anatomy() -> tuple[Sphere, Box]:
    # beside the helix's first millimetres of depth: the tool passes them within 10 s (clearance ~1.6-5.5 mm)
    return Sphere(0.001, (0.003, 0.004, 0.0), name="nerve"), Box(
        (0.001, 0.002, 0.001), (-0.003, 0.005, 0.0), name="bone"
    )


@pytest.fixture(scope="module")
def anatomy() -> Result:
    sc = qpucm.scenarios.load("paper-rcm-helix", duration=10.0).replace(obstacles=_anatomy())
    return qpucm.simulate(sc)


@pytest.fixture(scope="module")
def plain() -> Result:
    return qpucm.simulate(qpucm.scenarios.load("paper-rcm-helix", duration=10.0))


def legend_texts(ax: Axes) -> list[str]:
    legend = ax.get_legend()
    return [] if legend is None else [t.get_text() for t in legend.get_texts()]


def surfaces(fig: Figure) -> list[Poly3DCollection]:
    return [c for ax in fig.axes for c in ax.collections if isinstance(c, Poly3DCollection)]


def polygon_points(c: Poly3DCollection) -> np.ndarray:
    """The 3D vertices (n, 3) of all the collection's polygons (matplotlib keeps them privately)."""
    if hasattr(c, "_faces"):  # matplotlib >= 3.8: (faces, vertices, 3) and a mask of the padding
        faces = np.asarray(c._faces)
        valid = ~np.broadcast_to(np.asarray(c._invalid_vertices), faces.shape[:2])
        return faces[valid]
    return np.asarray(c._vec[:3] / c._vec[3]).T  # type: ignore[attr-defined]  # matplotlib 3.7


# -- path_3d.png ------------------------------------------------------------------------------------


def test_path_3d_draws_each_obstacle_in_rr_millimetres(anatomy: Result) -> None:
    fig = plots.plot_path_3d(anatomy)
    (ax,) = fig.axes
    found = surfaces(fig)
    assert [c.get_gid() for c in found] == ["nerve", "bone"], "one Poly3DCollection per obstacle, named"
    texts = legend_texts(ax)
    assert "nerve (sphere)" in texts and "bone (box)" in texts
    nerve, bone = anatomy.scenario.obstacles
    pts = polygon_points(found[0])
    assert len(pts) > 100
    # on the sphere of radius 1 mm about (3, 4, 0) mm of R_r (a tessellation: inside, close to it)
    r = np.linalg.norm(pts - np.array([3.0, 4.0, 0.0]), axis=1)
    assert r.max() <= 1.0 + 1e-9 and r.min() > 0.95, (r.min(), r.max())
    box = polygon_points(found[1])
    np.testing.assert_allclose(box.min(axis=0), [-3.5, 4.0, -0.5], atol=1e-9)
    np.testing.assert_allclose(box.max(axis=0), [-2.5, 6.0, 0.5], atol=1e-9)
    for c, ob in zip(found, (nerve, bone), strict=True):
        assert 0.0 < float(np.asarray(c.get_alpha())) < 1.0, "see-through"
        assert all(ob.signed_distance(p / MM) <= 1e-9 for p in polygon_points(c)[::7])
    # the view holds them: their whole surfaces are within the axis limits (y and z are drawn flipped)
    for get, k in ((ax.get_xlim, 0), (ax.get_ylim, 1), (ax.get_zlim, 2)):  # type: ignore[attr-defined]
        lo, hi = sorted(get())
        assert lo <= min(pts[:, k].min(), box[:, k].min()) and max(pts[:, k].max(), box[:, k].max()) <= hi


def test_path_3d_clips_a_large_obstacle_and_notes_a_far_one(anatomy: Result) -> None:
    table = Box((1.0, 0.02, 1.0), (0.0, 0.04, 0.0), name="table")  # 1 m wide, beyond the path's end
    far = Sphere(0.01, (1.0, 1.0, 1.0), name="far")
    sc = anatomy.scenario.replace(obstacles=(table, far))
    fig = plots.plot_path_3d(dataclasses.replace(anatomy, scenario=sc))
    (ax,) = fig.axes
    found = {c.get_gid(): c for c in surfaces(fig)}
    assert set(found) == {"table", "far"}
    assert "far (sphere), out of view" in legend_texts(ax)
    lo = np.array([min(ax.get_xlim()), min(ax.get_ylim()), min(ax.get_zlim())])  # type: ignore[attr-defined]
    hi = np.array([max(ax.get_xlim()), max(ax.get_ylim()), max(ax.get_zlim())])  # type: ignore[attr-defined]
    assert np.max(hi - lo) < 200.0, "a metre-wide table does not zoom the view out to a metre"
    pts = polygon_points(found["table"])
    assert len(pts) and np.all(pts >= lo - 1e-9) and np.all(pts <= hi + 1e-9), "the table is clipped to the view"
    assert pts[:, 1].min() == pytest.approx(30.0), "its top face (depth 30 mm) is drawn"


def test_path_3d_names_only_the_first_obstacles(anatomy: Result) -> None:
    many = tuple(Sphere(2e-4, (0.004, 0.002 + 1e-3 * i, 0.0), name=f"node{i}") for i in range(10))
    fig = plots.plot_path_3d(dataclasses.replace(anatomy, scenario=anatomy.scenario.replace(obstacles=many)))
    assert len(surfaces(fig)) == 10
    named = [t for t in legend_texts(fig.axes[0]) if t.startswith("node")]
    assert named == [f"node{i} (sphere)" for i in range(8)]
    assert any("2 more obstacles" in t.get_text() for t in fig.axes[0].texts)


PLAIN_LEGEND = [
    "tip, outside phase",
    "tip, inside phase",
    "reference path",
    "incision point $O_r$",
    "tool, first pose",
    "tool, last pose",
]


def test_path_3d_without_obstacles_has_no_surfaces(plain: Result) -> None:
    fig = plots.plot_path_3d(plain)
    assert surfaces(fig) == []
    assert legend_texts(fig.axes[0]) == PLAIN_LEGEND
    assert not fig.axes[0].texts


def test_obstacles_leave_the_rest_of_the_path_plot_alone(anatomy: Result, plain: Result) -> None:
    with_obstacles, without = plots.plot_path_3d(anatomy).axes[0], plots.plot_path_3d(plain).axes[0]
    assert [str(line.get_label()) for line in with_obstacles.lines] == [str(line.get_label()) for line in without.lines]
    assert legend_texts(with_obstacles) == [*PLAIN_LEGEND, "nerve (sphere)", "bone (box)"]


def test_outward_winds_every_face_away_from_the_centre() -> None:
    vertices, faces = Capsule(0.001, (0.0, 0.0, 0.0), (0.0, 0.01, 0.0)).surface(12)
    wound = plots.outward(vertices, faces)
    tris = vertices[wound]
    normal = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    assert np.all(np.einsum("ij,ij->i", normal, tris.mean(axis=1) - vertices.mean(axis=0)) > 0.0)
    assert sorted(map(sorted, wound.tolist())) == sorted(map(sorted, faces.tolist())), "the same triangles"


# -- errors.png --------------------------------------------------------------------------------------


def _clearance_lines(ax: Axes) -> dict[str, float]:
    return {
        str(line.get_label()): float(np.asarray(line.get_ydata())[0])
        for line in ax.lines
        if len(set(np.asarray(line.get_xdata(), dtype=float).tolist())) == 2  # axhline: x in axes coordinates
    }


def test_errors_has_a_clearance_panel_with_the_safety_line(anatomy: Result) -> None:
    fig = plots.plot_errors(anatomy)
    top, middle, bottom = fig.axes
    assert bottom.get_shared_x_axes().joined(top, bottom)
    assert bottom.get_ylabel() == "clearance [mm]" and bottom.get_xlabel() == "time [s]"
    assert middle.get_xlabel() == "", "the time label is on the last axis only"
    levels = _clearance_lines(bottom)
    assert levels == {"$d_{safety}$ = 0.50 mm": pytest.approx(0.5), "contact (0 mm)": 0.0}
    (curve,) = [line for line in bottom.lines if str(line.get_label()).startswith("clearance")]
    assert curve.get_label() == "clearance, nearest: nerve"
    assert curve.get_color() == plots.obstacle_colour(0), "in the nerve's colour of the 3D plot"
    np.testing.assert_allclose(np.asarray(curve.get_ydata(), dtype=float), anatomy.trajectory.clearance_mm)
    texts = legend_texts(bottom)
    assert "inside phase" in texts and "$d_{safety}$ = 0.50 mm" in texts
    assert not [c for c in bottom.collections if c.get_label() == "collision (clearance < 0)"], "no collision"


def test_errors_colours_the_clearance_by_the_nearest_obstacle_and_fills_collisions(anatomy: Result) -> None:
    tr = anatomy.trajectory
    n = len(tr)
    closest = np.where(np.arange(n) < n // 2, "nerve", "bone")
    clearance = np.linspace(2.0, -0.3, n)  # ends inside the bone
    fake = dataclasses.replace(
        anatomy, trajectory=dataclasses.replace(tr, clearance_mm=clearance, closest_obstacle=closest)
    )
    bottom = plots.plot_errors(fake).axes[2]
    curves = {str(line.get_label()): line for line in bottom.lines if str(line.get_label()).startswith("clearance")}
    assert set(curves) == {"clearance, nearest: nerve", "clearance, nearest: bone"}
    assert curves["clearance, nearest: bone"].get_color() == plots.obstacle_colour(1)
    nerve = np.asarray(curves["clearance, nearest: nerve"].get_ydata(), dtype=float)
    bone = np.asarray(curves["clearance, nearest: bone"].get_ydata(), dtype=float)
    assert np.all(np.isfinite(nerve) | np.isfinite(bone)), "the two stretches leave no gap"
    (fill,) = [c for c in bottom.collections if c.get_label() == "collision (clearance < 0)"]
    assert isinstance(fill, PolyCollection)
    ys = np.concatenate([p.vertices[:, 1] for p in fill.get_paths()])
    assert ys.min() == pytest.approx(-0.3) and ys.max() <= 0.0


def test_errors_without_obstacles_keep_two_axes(plain: Result) -> None:
    fig = plots.plot_errors(plain)
    assert len(fig.axes) == 2 and tuple(fig.get_size_inches()) == (10.0, 6.0)
    assert fig.axes[1].get_xlabel() == "time [s]"
    assert not any("clearance" in t or "safety" in t for ax in fig.axes for t in legend_texts(ax))


def test_compare_errors_shows_the_clearance_of_the_runs_with_obstacles(anatomy: Result, plain: Result) -> None:
    fig = plots.compare_errors({"with": anatomy, "without": plain})
    assert len(fig.axes) == 3
    bottom = fig.axes[2]
    runs = [str(line.get_label()) for line in bottom.lines if str(line.get_label()) in ("with", "without")]
    assert runs == ["with"]
    assert "$d_{safety}$ = 0.50 mm" in _clearance_lines(bottom)
    assert len(plots.compare_errors({"a": plain, "b": plain}).axes) == 2


def test_save_plots_of_a_run_with_obstacles(anatomy: Result, tmp_path: pathlib.Path) -> None:
    paths = plots.save_plots(anatomy, tmp_path)
    assert [p.name for p in paths] == ["path_3d.png", "errors.png"]
    assert all(p.stat().st_size > 10_000 for p in paths)


# -- the replay -------------------------------------------------------------------------------------


def commands(html: str) -> list[dict[str, Any]]:
    """The Meshcat commands an exported replay carries (msgpack, base64 in data: URLs)."""
    found = re.findall(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", html)
    return [msgpack.unpackb(base64.b64decode(x), raw=False, strict_map_key=False) for x in found]


def objects(html: str) -> dict[str, dict[str, Any]]:
    return {c["path"]: c["object"] for c in commands(html) if c["type"] == "set_object"}


def transforms(html: str) -> dict[str, np.ndarray]:
    return {
        c["path"]: np.asarray(c["matrix"]).reshape(4, 4, order="F")
        if not isinstance(c["matrix"], msgpack.ExtType)
        # meshcat packs a matrix as a float32 extension
        else np.frombuffer(c["matrix"].data, dtype=np.float32).reshape(4, 4, order="F")
        for c in commands(html)
        if c["type"] == "set_transform"
    }


def mesh(obj: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (n, 3) float32 and triangles (m, 3) of a Meshcat TriangularMeshGeometry object."""
    (geometry,) = obj["geometries"]
    data = geometry["data"]
    vertices = np.frombuffer(data["attributes"]["position"]["array"].data, dtype=np.float32).reshape(-1, 3)
    faces = np.frombuffer(data["index"]["array"].data, dtype=np.uint32).reshape(-1, 3)
    return vertices, faces


def test_replay_shows_each_obstacle_by_name_with_its_vertices(anatomy: Result, tmp_path: pathlib.Path) -> None:
    html = tmp_path / "replay.html"
    replay.replay_result(anatomy, html=html)
    text = html.read_text(encoding="utf-8")
    found = objects(text)
    sc = anatomy.scenario
    for i, ob in enumerate(sc.obstacles):
        obj = found[f"/meshcat/scene/obstacles/{ob.name}"]
        vertices, faces = mesh(obj)
        expected, triangles = ob.surface()
        np.testing.assert_allclose(vertices, expected.astype(np.float32))
        assert len(faces) == len(triangles)
        (material,) = obj["materials"]
        assert material["transparent"] and 0.0 < material["opacity"] < 1.0
        assert material["color"] == int(to_hex(plots.obstacle_colour(i))[1:], 16), "coloured as in the plots"
    # the surfaces are in R_r: their node is placed at the incision
    np.testing.assert_allclose(transforms(text)["/meshcat/scene/obstacles"], sc.incision.homogeneous, atol=1e-6)
    assert '<script src="http' not in text, "self-contained"


def test_replay_shows_the_tool_body_at_its_diameters(anatomy: Result, tmp_path: pathlib.Path) -> None:
    html = tmp_path / "replay.html"
    replay.replay_result(anatomy, html=html)
    vertices, _ = mesh(objects(html.read_text(encoding="utf-8"))["/meshcat/scene/tool/body"])
    body = anatomy.scenario.tool_body
    # in R_e: the straight tool runs along its axis from O_e; the body's width is its base diameter
    axis = anatomy.scenario.tool.tip / np.linalg.norm(anatomy.scenario.tool.tip)
    radial = np.linalg.norm(vertices - np.outer(vertices @ axis, axis), axis=1)
    assert radial.max() == pytest.approx(max(s.radius for s in body.segments), rel=1e-5)
    assert radial.max() >= body.diameters[0] / 2.0 - 1e-9


def test_replay_without_obstacles_has_none(plain: Result, tmp_path: pathlib.Path) -> None:
    html = tmp_path / "replay.html"
    replay.replay_result(plain, html=html)
    paths = objects(html.read_text(encoding="utf-8"))
    assert not any("obstacles" in p for p in paths)
    assert {"/meshcat/scene/path", "/meshcat/scene/tool", "/meshcat/scene/tool/body"} <= set(paths)


def test_replay_of_a_run_folder_shows_the_scenarios_obstacles(
    anatomy: Result, tmp_path: pathlib.Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """`qpucm view` rebuilds the scenario from run.json: the obstacles it holds are drawn."""
    run = tmp_path / "run"
    run.mkdir()
    (run / "run.json").write_text(json.dumps(replay.run_record("paper-rcm-helix", {}, "projection", None)))
    anatomy.trajectory.to_csv(run / "timeseries.csv")
    real = replay.load_any
    monkeypatch.setattr(
        replay, "load_any", lambda name, overrides: (real(name, overrides)[0].replace(obstacles=_anatomy()), None)
    )
    html = tmp_path / "replay.html"
    replay.replay(run, html=html)
    found = objects(html.read_text(encoding="utf-8"))
    assert {"/meshcat/scene/obstacles/nerve", "/meshcat/scene/obstacles/bone"} <= set(found)


def test_obstacle_nodes_are_distinct_meshcat_names(anatomy: Result) -> None:
    obstacles = (Sphere(1e-3, (0.003, 0.004, 0.0), name="a/b"), Sphere(1e-3, (-0.003, 0.004, 0.0), name="a/b"))
    assert replay.obstacle_nodes(anatomy.scenario.replace(obstacles=obstacles)) == ["a_b", "a_b-1"]
