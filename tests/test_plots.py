"""Tests of qpucm.plots: figures, axes, labels, saved PNGs; short runs simulated once per module."""

from __future__ import annotations

import pathlib
import sys

import matplotlib
import matplotlib.image as mpimg
import numpy as np
import pytest
from matplotlib.figure import Figure

import qpucm
from qpucm import plots
from qpucm.sim import Result


@pytest.fixture(scope="module")
def rcm() -> Result:
    return qpucm.simulate(qpucm.scenarios.load("paper-rcm-helix", duration=8.0))


@pytest.fixture(scope="module")
def ucm() -> Result:
    return qpucm.simulate(qpucm.scenarios.load("bench-ucm-spiral-straight", duration=10.0))


def legend_texts(fig: Figure) -> list[str]:
    return [t.get_text() for ax in fig.axes if (leg := ax.get_legend()) is not None for t in leg.get_texts()]


@pytest.mark.parametrize("name", ["rcm", "ucm"])
def test_path_3d(name: str, request: pytest.FixtureRequest) -> None:
    result: Result = request.getfixturevalue(name)
    fig = plots.plot_path_3d(result)
    assert isinstance(fig, Figure)
    assert len(fig.axes) == 1
    ax = fig.axes[0]
    assert ax.name == "3d"
    for label in (ax.get_xlabel(), ax.get_ylabel(), ax.get_zlabel()):  # type: ignore[attr-defined]
        assert "[mm]" in label
    assert result.scenario.name in ax.get_title()
    texts = legend_texts(fig)
    assert {"reference path", "tip, inside phase", "tip, outside phase", "tool, first pose"} <= set(texts)
    has_wall = any("d_{cri}" in t for t in texts)
    assert has_wall == (result.scenario.mode == "ucm")


def test_path_3d_into_given_axes(rcm: Result) -> None:
    fig = Figure()
    ax = fig.add_subplot(1, 2, 2, projection="3d")
    assert plots.plot_path_3d(rcm, ax=ax) is fig
    assert len(fig.axes) == 1 and ax.lines


def test_path_3d_ucm_wall_circle_radius(ucm: Result) -> None:
    ax = plots.plot_path_3d(ucm).axes[0]
    (wall,) = [line for line in ax.lines if "d_{cri}" in str(line.get_label())]
    x, y, z = wall.get_data_3d()  # type: ignore[attr-defined]
    np.testing.assert_allclose(np.hypot(x, z), ucm.scenario.d_cri * 1e3)
    np.testing.assert_allclose(y, 0.0)


@pytest.mark.parametrize("name", ["rcm", "ucm"])
def test_errors(name: str, request: pytest.FixtureRequest) -> None:
    result: Result = request.getfixturevalue(name)
    fig = plots.plot_errors(result)
    assert isinstance(fig, Figure)
    top, bottom = fig.axes
    assert top.get_shared_x_axes().joined(top, bottom)
    assert "[deg]" in top.get_ylabel() if result.scenario.mode == "rcm" else "[mm]" in top.get_ylabel()
    assert "[mm]" in bottom.get_ylabel() and "[s]" in bottom.get_xlabel()
    assert result.scenario.name in fig.get_suptitle()
    texts = legend_texts(fig)
    assert "outside phase" in texts and "inside phase" in texts
    assert any("d_{pf}" in t for t in texts) and any("e_{app}" in t for t in texts)


def test_errors_ucm_has_d_lines(ucm: Result) -> None:
    top = plots.plot_errors(ucm).axes[0]
    sc = ucm.scenario
    levels = {round(float(np.asarray(line.get_ydata())[0]), 9) for line in top.lines if "= " in str(line.get_label())}
    assert levels == {round(d * 1e3, 9) for d in (sc.d_min, sc.d_max, sc.d_cri)}
    labels = [str(line.get_label()) for line in top.lines]
    assert any("d_{cri}" in label for label in labels)


def test_errors_rcm_log_scale_for_wide_range(rcm: Result) -> None:
    top = plots.plot_errors(rcm).axes[0]
    pos = rcm.trajectory.rcm_angle_deg[rcm.trajectory.rcm_angle_deg > 0]
    expected = "log" if pos.size and pos.max() / pos.min() > 100 else "linear"
    assert top.get_yscale() == expected


def test_compare_errors(rcm: Result, ucm: Result) -> None:
    fig = plots.compare_errors({"helix": rcm, "spiral": ucm})
    top, bottom = fig.axes
    assert top.get_ylabel() and bottom.get_ylabel() and "[s]" in bottom.get_xlabel()
    assert {"helix", "spiral"} <= {line.get_label() for line in top.lines}
    assert rcm.scenario.name in fig.get_suptitle() and ucm.scenario.name in fig.get_suptitle()
    with pytest.raises(ValueError):
        plots.compare_errors({})


def test_compare_errors_all_ucm_shows_lateral(ucm: Result) -> None:
    fig = plots.compare_errors({"a": ucm, "b": ucm})
    assert "d_{rcm}" in fig.axes[0].get_ylabel()


def test_save_plots(rcm: Result, tmp_path: pathlib.Path) -> None:
    out = tmp_path / "new" / "dir"
    paths = plots.save_plots(rcm, out)
    assert [p.name for p in paths] == ["path_3d.png", "errors.png"]
    for p in paths:
        assert p.is_file() and p.stat().st_size > 0
        img = mpimg.imread(p)
        assert img.ndim == 3 and img.shape[2] in (3, 4) and min(img.shape[:2]) > 100
        assert float(np.std(img[..., :3])) > 0.0


def test_no_pyplot_state(rcm: Result, tmp_path: pathlib.Path) -> None:
    backend = matplotlib.get_backend()
    for _ in range(3):
        plots.save_plots(rcm, tmp_path)
    assert matplotlib.get_backend() == backend
    if "matplotlib.pyplot" in sys.modules:  # another test may have imported it: no figure of ours is kept
        assert not sys.modules["matplotlib.pyplot"].get_fignums()


def test_joint_plot_needs_a_robot_run() -> None:
    r = qpucm.simulate(qpucm.scenarios.load("paper-rcm-helix", duration=1.0))
    with pytest.raises(ValueError, match="robot"):
        qpucm.plots.plot_joints(r)
    on_robot = qpucm.simulate(qpucm.scenarios.load("paper-rcm-helix", duration=1.0), robot="hexapod")
    fig = qpucm.plots.plot_joints(on_robot)
    assert len(fig.axes) == 6
    limits = [line.get_ydata()[0] for line in fig.axes[1].get_lines()[1:]]
    assert limits == pytest.approx([-50.0, 50.0])  # the y travel, in mm


def test_titles_name_the_scenario_lambda_and_the_backend(rcm: Result) -> None:
    on_robot = qpucm.simulate(qpucm.scenarios.load("paper-rcm-helix", duration=1.0, lam=0.1), robot="hexapod")
    for title in (plots.plot_path_3d(rcm).axes[0].get_title(), plots.plot_errors(rcm).get_suptitle()):
        assert "paper-rcm-helix" in title and "$\\lambda$ = 1," in title and "projection:exact" in title, title
    title = plots.plot_joints(on_robot).get_suptitle()
    assert "$\\lambda$ = 0.1," in title and "projection:exact, hexapod" in title, title
    title = plots.compare_errors({"a": rcm, "b": on_robot}).get_suptitle()
    assert "paper-rcm-helix ($\\lambda$ = 1)" in title and "($\\lambda$ = 0.1)" in title
    assert "projection:exact" in title and "projection:exact, hexapod" in title


def test_compare_errors_keeps_coinciding_curves_apart(rcm: Result) -> None:
    fig = plots.compare_errors({"a": rcm, "b": rcm, "c": rcm})  # three runs on the very same curves
    for ax in fig.axes:
        runs = [line for line in ax.lines if str(line.get_label()).split(":")[0] in ("a", "b", "c")]
        firsts = [runs[i] for i in range(0, len(runs), len(runs) // 3)]
        styles = {(line.get_linestyle(), line.get_marker()) for line in firsts}
        widths = [line.get_linewidth() for line in firsts]
        assert len(styles) == 3, "each run its own line style and marker"
        assert widths == sorted(widths, reverse=True) and widths[0] > widths[-1], "the first widest, under the rest"
        marks = [line.get_markevery() for line in firsts]
        assert len({m[0] for m in marks}) == 3, "the marks of the runs do not fall on one another"  # type: ignore[index]
