"""Figures of a simulation: the tip path in 3D and the errors against time (the paper's Figs 12-14).

Everything is drawn on :class:`matplotlib.figure.Figure` objects with an Agg canvas, never
through pyplot, so the backend a user has chosen is left alone. Lengths are shown in mm,
angles in deg, time in s; the 3D plot is in the incision frame R_r. A run with obstacles also
shows them (semi-transparent surfaces in the 3D plot) and its clearance against time.
"""

from __future__ import annotations

import pathlib
from collections.abc import Sequence
from typing import Any

import numpy as np
import pinocchio as pin
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Patch
from matplotlib.ticker import MaxNLocator
from mpl_toolkits.mplot3d import Axes3D
from mpl_toolkits.mplot3d.art3d import Poly3DCollection

from .obstacles import Obstacle
from .sim import Result

MM = 1e3  # metres -> millimetres
PHASE_COLOURS = {"outside": "#f6d7b0", "inside": "#cfe3f5"}
_DECADES = 2.0  # a log axis is used when positive values span more than this many decades
_LOG_FLOOR = 1e-6  # a log axis shows values down to this fraction of the largest one
_OUTSIDE: dict[str, Any] = {"loc": "upper left", "bbox_to_anchor": (1.01, 1.0), "fontsize": 8}
# overlaid runs: each its own line style, marker and width (wider first), so a curve hidden under
# another one stays visible around it
_LINE_STYLES = ("-", "--", "-.", ":")
_MARKERS = ("o", "s", "^", "D", "v", "P")
_MARKS_PER_CURVE = 12
# obstacles: each its own colour (the same in the 3D plot and the clearance panel), drawn see-through
OBSTACLE_COLOURS = ("tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan")
_OBSTACLE_ALPHA = 0.3
_LABELLED_OBSTACLES = 8  # the legend names this many obstacles; the others are drawn unnamed


def backend_label(result: Result) -> str:
    """How ``result`` was run: ``projection:exact`` or ``hqp:SOLVER``, and the robot if any."""
    how = f"projection:{result.projector}" if result.backend == "projection" else f"hqp:{result.solver}"
    return how + (f", {result.robot.name}" if result.robot is not None else "")


def run_title(result: Result) -> str:
    """The scenario, its mode, lambda and the backend of ``result``, for a figure's title."""
    sc = result.scenario
    return f"{sc.name} ({sc.mode.upper()}, $\\lambda$ = {sc.lam:g}, {backend_label(result)})"


def _style(i: int, n: int, length: int) -> dict[str, Any]:
    """Line keywords of run ``i`` of ``n`` overlaid runs whose curves have ``length`` points."""
    every = max(1, length // _MARKS_PER_CURVE)
    return {
        "ls": _LINE_STYLES[i % len(_LINE_STYLES)],
        "lw": 1.0 + 1.2 * (n - 1 - i) / max(n - 1, 1),
        "marker": _MARKERS[i % len(_MARKERS)],
        "ms": 4.0,
        "markevery": (i * every // n, every),  # marks of different runs do not fall on one another
        "alpha": 0.85,
    }


def new_figure(figsize: tuple[float, float]) -> Figure:
    fig = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _tool_in_rr(result: Result, k: int, n: int = 40) -> np.ndarray:
    """The tool centre line at logged step ``k``, ``n`` points (n, 3) in R_r [m]."""
    sc = result.scenario
    rMe = sc.incision.inverse() * pin.XYZQUATToSE3(result.trajectory.oMe[k])
    pts = sc.tool.sample(n)
    return pts @ rMe.rotation.T + rMe.translation


def _clip_to_box(pts: np.ndarray, lo: np.ndarray, hi: np.ndarray, refine: int = 20) -> np.ndarray:
    """``pts`` (n, 3) densified and with points outside the box [lo, hi] set to NaN (not drawn)."""
    s = np.linspace(0.0, len(pts) - 1.0, refine * (len(pts) - 1) + 1)
    dense = np.column_stack([np.interp(s, np.arange(len(pts)), pts[:, i]) for i in range(3)])
    dense[np.any((dense < lo) | (dense > hi), axis=1)] = np.nan
    return dense


def _clip_polygon(poly: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The part of the planar convex polygon ``poly`` (n, 3) inside the box [lo, hi] (Sutherland-Hodgman,
    keeping the winding); (0, 3) if none of it is."""
    for axis in range(3):
        for bound, sign in ((lo[axis], 1.0), (hi[axis], -1.0)):
            if len(poly) == 0:
                return poly
            d = sign * (poly[:, axis] - bound)  # >= 0 inside this face of the box
            kept = []
            for i in range(len(poly)):
                j = (i + 1) % len(poly)
                if d[i] >= 0.0:
                    kept.append(poly[i])
                if (d[i] >= 0.0) != (d[j] >= 0.0):
                    kept.append(poly[i] + (poly[j] - poly[i]) * (d[i] / (d[i] - d[j])))
            poly = np.array(kept).reshape(-1, 3)
    return poly


def outward(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """``faces`` (m, 3) of the convex surface through ``vertices`` (n, 3), each wound counter-clockwise
    seen from outside (a convex hull's are in any order), so that a renderer shades the outside."""
    tris = vertices[faces]
    normal = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    inward = np.einsum("ij,ij->i", normal, tris.mean(axis=1) - vertices.mean(axis=0)) < 0.0
    return np.where(inward[:, None], faces[:, ::-1], faces)


def obstacle_polygons(obstacle: Obstacle, lo: np.ndarray, hi: np.ndarray) -> list[np.ndarray]:
    """The surface of ``obstacle`` in R_r [mm] as polygons clipped to the box [lo, hi] [mm], each wound
    counter-clockwise seen from outside (see :func:`outward`)."""
    vertices, faces = obstacle.surface()
    tris = vertices[outward(vertices, faces)] * MM  # (m, 3, 3)
    inside = np.all((tris >= lo) & (tris <= hi), axis=(1, 2))
    outside = np.any(np.all(tris < lo, axis=1) | np.all(tris > hi, axis=1), axis=1)  # beyond one face of the box
    polygons = [t for t in tris[inside]]
    for t in tris[~inside & ~outside]:
        clipped = _clip_polygon(t, lo, hi)
        if len(clipped) >= 3:
            polygons.append(clipped)
    return polygons


def obstacle_colour(i: int) -> str:
    """The colour of the scenario's obstacle ``i`` in every plot."""
    return OBSTACLE_COLOURS[i % len(OBSTACLE_COLOURS)]


def _draw_obstacles(ax: Axes3D, obstacles: Sequence[Obstacle], lo: np.ndarray, hi: np.ndarray) -> None:
    """One see-through, shaded :class:`Poly3DCollection` per obstacle (its surface clipped to the view
    [lo, hi] [mm]), the first :data:`_LABELLED_OBSTACLES` named in the legend."""
    for i, ob in enumerate(obstacles):
        polygons = obstacle_polygons(ob, lo, hi)
        label = f"{ob.name} ({ob.kind})" + ("" if polygons else ", out of view")
        if i >= _LABELLED_OBSTACLES:
            label = "_" + label  # matplotlib leaves labels starting with "_" out of the legend
        colour = obstacle_colour(i)
        shaded = {"facecolors": colour, "shade": True} if polygons else {"facecolor": colour}
        surface = Poly3DCollection(polygons, linewidths=0.0, alpha=_OBSTACLE_ALPHA, label=label, **shaded)
        surface.set_gid(ob.name)
        ax.add_collection3d(surface)
    if len(obstacles) > _LABELLED_OBSTACLES:
        more = f"{len(obstacles) - _LABELLED_OBSTACLES} more obstacles, not named here"
        ax.text2D(0.99, 0.01, more, transform=ax.transAxes, ha="right", fontsize=7, color="0.3")


def _obstacle_extent(obstacles: Sequence[Obstacle], lo: np.ndarray, hi: np.ndarray) -> list[np.ndarray]:
    """The points (n, 3) [mm] of each obstacle's surface within the box [lo, hi] grown by its largest
    side on every side: an obstacle near the scene widens the view, a large or far one cannot shrink it."""
    reach = float(np.max(hi - lo))
    near_lo, near_hi = lo - reach, hi + reach
    return [np.vstack(polygons) for ob in obstacles if (polygons := obstacle_polygons(ob, near_lo, near_hi))]


def _runs(phase: np.ndarray) -> list[tuple[str, int, int]]:
    """Contiguous runs of equal phase as (phase, first, last) indices; "done" extends its predecessor."""
    runs: list[tuple[str, int, int]] = []
    for i, p in enumerate(phase):
        p = str(p)
        if runs and (p == runs[-1][0] or p == "done"):
            runs[-1] = (runs[-1][0], runs[-1][1], i)
        else:
            runs.append((p, i, i))
    return runs


def plot_path_3d(result: Result, ax: Axes3D | None = None) -> Figure:
    """The tip trajectory (inside solid, outside dashed) and the reference path, in R_r [mm].

    Also drawn: the incision point ``O_r``, the tool at its first and last logged pose (clipped
    to the view), for UCM the wall circle ``d_cri`` with dashed ``d_min``/``d_max`` circles
    in the plane through ``O_r`` normal to ``r_y``, and the scenario's obstacles: one see-through
    :class:`~mpl_toolkits.mplot3d.art3d.Poly3DCollection` each (its ``gid`` the obstacle's name),
    named in the legend and clipped to the view, which widens to hold the obstacles near the
    scene. ``ax`` must be a 3D axes if given.
    """
    sc, tr = result.scenario, result.trajectory
    if ax is None:
        fig = new_figure((7.5, 7.0))
        ax = fig.add_subplot(projection="3d")
    else:
        parent = ax.figure
        fig = parent if isinstance(parent, Figure) else parent.figure  # a SubFigure's root figure
    path, tip = sc.path.points * MM, tr.tip * MM
    inside = np.array([str(p) != "outside" for p in tr.phase])
    out_tip = np.where(~inside[:, None], tip, np.nan)
    in_tip = np.where(inside[:, None], tip, np.nan)
    ax.plot(*out_tip.T, color="tab:orange", ls="--", lw=1.6, label="tip, outside phase")
    ax.plot(*in_tip.T, color="tab:blue", lw=1.4, label="tip, inside phase")
    ax.plot(*path.T, color="k", lw=0.6, label="reference path")
    ax.scatter([0.0], [0.0], [0.0], color="k", marker="x", s=50, depthshade=False, label="incision point $O_r$")
    data = np.vstack([path, tip, np.zeros((1, 3))])
    if sc.mode == "ucm":
        th = np.linspace(0.0, 2.0 * np.pi, 121)
        for d, name, ls, lw in (
            (sc.d_cri, "d_{cri}", "-", 1.6),
            (sc.d_min, "d_{min}", (0, (2, 2)), 1.0),
            (sc.d_max, "d_{max}", "--", 1.0),
        ):
            r = d * MM
            circle = np.column_stack([r * np.cos(th), np.zeros_like(th), r * np.sin(th)])
            ax.plot(*circle.T, color="tab:red", ls=ls, lw=lw, label=f"${name}$ = {r:.2f} mm")
            data = np.vstack([data, circle])
    if sc.obstacles:
        data = np.vstack([data, *_obstacle_extent(sc.obstacles, data.min(axis=0), data.max(axis=0))])
    lo, hi = data.min(axis=0), data.max(axis=0)
    half = np.maximum((hi - lo) / 2.0, max(0.15 * float(np.max(hi - lo)), 1.0)) * 1.1
    mid = (hi + lo) / 2.0
    lo, hi = mid - half, mid + half
    for k, colour, label in ((0, "0.55", "tool, first pose"), (len(tr) - 1, "0.1", "tool, last pose")):
        tool = _clip_to_box(_tool_in_rr(result, k) * MM, lo, hi)
        ax.plot(*tool.T, color=colour, lw=3.0, alpha=0.6, label=label)
    _draw_obstacles(ax, sc.obstacles, lo, hi)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(hi[1], lo[1])  # r_y points into the body: depth grows downward ...
    ax.set_zlim(hi[2], lo[2])  # ... and z flips too, so that the view stays right-handed (not mirrored)
    ax.view_init(elev=35.0, azim=-55.0, vertical_axis="y")
    ax.set_box_aspect(tuple(hi - lo), zoom=0.9)  # after view_init: the aspect is read in the current vertical axis
    for axis, extent in zip((ax.xaxis, ax.yaxis, ax.zaxis), hi - lo, strict=True):
        axis.set_major_locator(MaxNLocator(int(np.clip(round(6 * extent / np.max(hi - lo)), 2, 6))))
    ax.set_xlabel("$x_r$ [mm]")
    ax.set_ylabel("$y_r$ (depth) [mm]", labelpad=10)
    ax.set_zlabel("$z_r$ [mm]")
    ax.set_title(f"tool tip path in $R_r$: {run_title(result)}", fontsize=10)
    ax.legend(loc="upper left", fontsize=8, framealpha=0.8)
    return fig


def auto_scale(ax: Axes, values: Sequence[np.ndarray]) -> None:
    """Log scale if the positive finite ``values`` span more than 2 decades, else linear."""
    v = np.concatenate([np.ravel(x) for x in values])
    pos = v[np.isfinite(v) & (v > 0)]
    if pos.size and pos.max() / pos.min() > 10.0**_DECADES:
        floor = max(pos.min(), pos.max() * _LOG_FLOOR) / 2.0
        ax.set_yscale("log")
        ax.set_ylim(floor, pos.max() * 2.0)
        if np.any(v[np.isfinite(v)] < floor):
            note = f"values below {floor:.0e} (and zeros) run off the bottom"
            ax.text(0.99, 0.02, note, transform=ax.transAxes, ha="right", fontsize=7, color="0.3")


def _shade_phases(ax: Axes, result: Result) -> None:
    t, dt = result.trajectory.t, result.scenario.dt
    for phase, i, j in _runs(result.trajectory.phase):
        ax.axvspan(t[i], t[j] + dt, color=PHASE_COLOURS.get(phase, "0.9"), alpha=0.6, lw=0, zorder=0)


def _phase_legend(ax: Axes) -> None:
    handles, labels = ax.get_legend_handles_labels()
    handles += [Patch(color=c, alpha=0.6) for c in PHASE_COLOURS.values()]
    labels += [f"{p} phase" for p in PHASE_COLOURS]
    ax.legend(handles, labels, **_OUTSIDE)


def _top_axis(ax: Axes, results: dict[str, Result], ucm: bool, single: bool) -> None:
    """RCM angle [deg] (or, if ``ucm``, lateral error [mm] with d lines) of every run."""
    curves = []
    for i, (label, r) in enumerate(results.items()):
        y = r.trajectory.d_rcm_mm if ucm else r.trajectory.rcm_angle_deg
        name = ("lateral error" if ucm else "RCM angle") if single else label
        style = {"lw": 1.2} if single else _style(i, len(results), len(y))
        ax.plot(r.trajectory.t, y, color=f"C{i}", label=name, **style)
        curves.append(y)
    if ucm:
        sc = next(iter(results.values())).scenario
        for d, name, ls in (
            (sc.d_min, "d_{min}", (0, (2, 2))),
            (sc.d_max, "d_{max}", "--"),
            (sc.d_cri, "d_{cri}", "-"),
        ):
            ax.axhline(d * MM, color="tab:red", ls=ls, lw=1.0, label=f"${name}$ = {d * MM:.2f} mm")
        ax.set_ylabel("lateral error $\\|d_{rcm}\\|$ [mm]")
        ax.set_ylim(bottom=0.0, top=max(sc.d_cri * MM * 1.15, ax.get_ylim()[1]))
    else:
        ax.set_ylabel("RCM angle [deg]")
        auto_scale(ax, curves)


def _bottom_axis(ax: Axes, results: dict[str, Result], single: bool) -> None:
    """Path error d_pf [mm] (inside, solid) and approach error e_app [mm] (outside, dashed)."""
    curves = []
    for i, (label, r) in enumerate(results.items()):
        tr, colour = r.trajectory, f"C{i}"
        d_pf = np.where(tr.phase == "inside", tr.d_pf_mm, np.nan)  # the final "done" row is left out
        pf = "path error $d_{pf}$ (inside)" if single else f"{label}: $d_{{pf}}$"
        app = "approach error $e_{app}$ (outside)" if single else f"{label}: $e_{{app}}$"
        if single:
            ax.plot(tr.t, d_pf, color="tab:blue", lw=1.2, label=pf)
            ax.plot(tr.t, tr.e_app_mm, color="tab:orange", ls="--", lw=1.2, label=app)
        else:  # the run's style for d_pf; its e_app thinner, without marks, in the same colour
            style = _style(i, len(results), len(tr))
            ax.plot(tr.t, d_pf, color=colour, label=pf, **style)
            ax.plot(tr.t, tr.e_app_mm, color=colour, ls=style["ls"], lw=0.8, alpha=0.85, label=app)
        curves += [d_pf, tr.e_app_mm]
    ax.set_ylabel("error [mm]")
    ax.set_xlabel("time [s]")
    auto_scale(ax, curves)


def _clearance_axis(ax: Axes, results: dict[str, Result], single: bool) -> None:
    """Clearance [mm] of every run with obstacles, lines at d_safety and at 0 (contact), collisions filled.

    One run: its curve in the colour of the obstacle nearest at each step (that of the 3D plot); several:
    each run in its own colour and style.
    """
    first = next(r for r in results.values() if r.scenario.obstacles)
    collided = False
    for i, (label, r) in enumerate(results.items()):
        tr, obstacles = r.trajectory, r.scenario.obstacles
        if not obstacles:
            continue
        y = np.asarray(tr.clearance_mm, dtype=float)
        if single:
            names = [str(n) for n in tr.closest_obstacle]
            for j, name in enumerate(dict.fromkeys(names)):
                index = next((k for k, ob in enumerate(obstacles) if ob.name == name), None)
                near = np.array([n == name for n in names])
                joined = near.copy()
                joined[1:] |= near[:-1]  # each stretch runs on to the next step, so that the curve is unbroken
                colour = "0.4" if index is None else obstacle_colour(index)
                who = f"clearance, nearest: {name}" if name else "clearance, no obstacle in reach"
                hidden = "_" if j >= _LABELLED_OBSTACLES else ""  # the legend names the first few
                ax.plot(tr.t, np.where(joined, y, np.nan), color=colour, lw=1.4, label=hidden + who)
        else:
            ax.plot(tr.t, y, color=f"C{i}", label=label, **_style(i, len(results), len(y)))
        hit = np.isfinite(y) & (y < 0.0)
        if hit.any():
            fill = None if collided else "collision (clearance < 0)"
            ax.fill_between(tr.t, y, 0.0, where=hit, color="tab:red", alpha=0.4, lw=0, label=fill)
            collided = True
    d = first.scenario.d_safety * MM
    ax.axhline(d, color="tab:red", ls="--", lw=1.0, label=f"$d_{{safety}}$ = {d:.2f} mm")
    ax.axhline(0.0, color="k", lw=1.0, label="contact (0 mm)")
    ax.set_ylabel("clearance [mm]")


def _errors_figure(results: dict[str, Result], title: str, single: bool) -> Figure:
    ucm = all(r.scenario.mode == "ucm" for r in results.values())
    clearance = any(r.scenario.obstacles for r in results.values())
    fig = new_figure((10.0, 8.0) if clearance else (10.0, 6.0))
    axes = list(fig.subplots(3 if clearance else 2, 1, sharex=True))
    top, bottom = axes[0], axes[1]
    _top_axis(top, results, ucm, single)
    _bottom_axis(bottom, results, single)
    if clearance:
        bottom.set_xlabel("")
        _clearance_axis(axes[2], results, single)
        axes[2].set_xlabel("time [s]")
    if single:
        r = next(iter(results.values()))
        for ax in axes:
            _shade_phases(ax, r)
            _phase_legend(ax)
    else:
        for ax in axes:
            ax.legend(**_OUTSIDE)
    for ax in axes:
        ax.grid(True, which="major", alpha=0.4)
    axes[-1].set_xlim(left=0.0)
    fig.suptitle(title)
    return fig


def plot_errors(result: Result) -> Figure:
    """Errors against time [s]: top the RCM angle [deg] (RCM) or lateral error [mm] (UCM),
    below the path error d_pf and the approach error e_app [mm]; phases shaded. A run with obstacles
    has a third axis: the clearance [mm] (coloured by the nearest obstacle), with lines at the
    scenario's ``d_safety`` and at 0 (contact) and any collision filled red."""
    return _errors_figure({result.scenario.name: result}, f"errors: {run_title(result)}", True)


def compare_errors(results: dict[str, Result]) -> Figure:
    """Overlay several runs' error curves (as :func:`plot_errors`), labelled by the dict keys.

    The top axis shows the lateral error [mm] if every run is UCM (d lines of the first run),
    otherwise the RCM angle [deg] of every run. If any run has obstacles, a third axis shows the
    clearance [mm] of those runs (``d_safety`` of the first of them). Each run has its own colour,
    line style, marker and width (the first widest), so that curves which coincide stay visible.
    """
    if not results:
        raise ValueError("compare_errors needs at least one result")
    names = ", ".join(dict.fromkeys(f"{r.scenario.name} ($\\lambda$ = {r.scenario.lam:g})" for r in results.values()))
    backends = ", ".join(dict.fromkeys(backend_label(r) for r in results.values()))
    return _errors_figure(dict(results), f"errors: {names}; {backends}", False)


def plot_joints(result: Result) -> Figure:
    """Each joint's position against time [s] with its limits (dashed), for a run on a robot.

    Prismatic joints in mm, revolute ones in deg; one small axis per joint.
    """
    robot = result.robot
    if robot is None:
        raise ValueError("result: expected a run on a robot (robot='hexapod' or 'panda'), got robot=None")
    tr = result.trajectory
    n = robot.nq
    fig = new_figure((8.0, 1.5 * n + 0.6))
    axes = fig.subplots(n, 1, sharex=True, squeeze=False)[:, 0]
    for j, ax in enumerate(axes):
        joint = robot.model.joints[j + 1]
        prismatic = joint.shortname().startswith("JointModelP")
        scale, unit = (MM, "mm") if prismatic else (np.degrees(1.0), "deg")
        ax.plot(tr.t, scale * tr.q[:, j], lw=1.2, color="tab:blue")
        for limit in (robot.q_min[j], robot.q_max[j]):
            ax.axhline(scale * limit, color="tab:red", ls="--", lw=1.0)
        ax.set_ylabel(f"{robot.model.names[j + 1]}\n[{unit}]", fontsize=8)
        _shade_phases(ax, result)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(f"joint positions and limits: {run_title(result)}")
    return fig


def save_plots(result: Result, out_dir: str | pathlib.Path) -> list[pathlib.Path]:
    """Write ``path_3d.png``, ``errors.png`` and, on a robot, ``joints.png`` (dpi 120) in ``out_dir``.

    The folder is created if needed; returns the paths written.
    """
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    plots: list[tuple[str, Any]] = [("path_3d.png", plot_path_3d), ("errors.png", plot_errors)]
    if result.robot is not None:
        plots.append(("joints.png", plot_joints))
    for name, make in plots:
        fig = make(result)
        target = out / name
        fig.savefig(target, dpi=120)
        fig.clear()
        paths.append(target)
    return paths
