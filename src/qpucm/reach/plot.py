"""The heat map of a reachability map, drawn on an Agg canvas as :mod:`qpucm.plots` does.

Over the region's two axes (a box: a panel per z slice, at most :data:`MAX_PANELS` of them, evenly
chosen): a reachable cell coloured by its run's minimum clearance (one colour without obstacles),
an unreachable one grey (lighter where the screen decided it), a failed one dark red. Each obstacle
is outlined where it cuts the plane (solid), else by its projection on it (dashed); the incision
point O_r is marked (its projection, when it is off the plane).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Polygon
from scipy.spatial import ConvexHull, QhullError

from ..obstacles import Obstacle
from ..plots import new_figure, obstacle_colour

if TYPE_CHECKING:
    from .map import ReachMap

__all__ = ["MAX_PANELS", "heat_map", "outline"]

#: Most z slices a box's heat map draws.
MAX_PANELS = 9
REACHABLE = "#2a9d8f"  # without obstacles
R_Y = np.array([0.0, 1.0, 0.0])
CATEGORY_COLOURS = ListedColormap(["#e6e6e6", "#a6a6a6", "#8b0000"])  # screened, unreachable after a run, failed


def _hull(points: np.ndarray) -> np.ndarray | None:
    """The convex polygon of 2-D ``points`` (k, 2), or None if they span no area."""
    if len(points) < 3:
        return None
    try:
        hull = ConvexHull(points)
    except QhullError:
        return None
    return points[hull.vertices]


def outline(obstacle: Obstacle, origin: np.ndarray, directions: np.ndarray) -> tuple[np.ndarray | None, bool]:
    """The obstacle's outline on the plane through ``origin`` spanned by ``directions`` (2, 3) (unit,
    orthogonal) in plane coordinates [m]: its cross-section and True if the plane cuts it, else its
    projection and False (None: nothing to draw)."""
    vertices, faces = obstacle.surface()
    normal = np.cross(directions[0], directions[1])
    d = (vertices - origin) @ normal
    edges = np.unique(np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1), axis=0)
    a, b = edges[:, 0], edges[:, 1]
    crossing = (d[a] * d[b] <= 0.0) & (d[a] != d[b])
    if crossing.any():
        t = d[a[crossing]] / (d[a[crossing]] - d[b[crossing]])
        points = vertices[a[crossing]] + t[:, None] * (vertices[b[crossing]] - vertices[a[crossing]])
        section = _hull((points - origin) @ directions.T)
        if section is not None:
            return section, True
    return _hull((vertices - origin) @ directions.T), False


def draw_panel(ax: Axes, m: ReachMap, k: int | None, clearance_range: tuple[float, float]) -> object:
    """Draw one panel (``k``: a box's z slice, None for a plane); returns the clearance mesh (or None)."""
    r = m.region
    eu, ev = (1e3 * e for e in r.edges()[:2])
    sl = (slice(None), slice(None)) if k is None else (k, slice(None), slice(None))
    reach = m.reachable[sl]
    code = np.where(m.failed[sl], 2.0, np.where(m.screened[sl], 0.0, 1.0))
    ax.pcolormesh(eu, ev, np.ma.masked_where(reach, code), cmap=CATEGORY_COLOURS, vmin=-0.5, vmax=2.5)
    mesh = None
    if m.spec.setup.obstacles:
        clearance = m.field("min_clearance_mm")[sl]
        lo, hi = clearance_range
        mesh = ax.pcolormesh(
            eu, ev, np.ma.masked_where(~reach, clearance), cmap="viridis", vmin=lo, vmax=hi if hi > lo else lo + 1.0
        )
    else:
        ax.pcolormesh(eu, ev, np.ma.masked_where(~reach, np.ones(reach.shape)), cmap=ListedColormap([REACHABLE]))
    if k is None:
        origin, directions = r.origin, r.directions[:2]
    else:
        origin, directions = np.array([0.0, 0.0, r.centres()[2][k]]), r.directions[:2]
    for i, ob in enumerate(m.spec.setup.obstacles):
        poly, cut = outline(ob, origin, directions)
        if poly is not None:
            ax.add_patch(
                Polygon(
                    1e3 * poly, closed=True, fill=False, edgecolor=obstacle_colour(i), lw=1.5, ls="-" if cut else "--"
                )
            )
    o = (np.zeros(3) - origin) @ directions.T
    off = abs(float((np.zeros(3) - origin) @ np.cross(directions[0], directions[1])))
    ax.plot(*(1e3 * o), marker="*", ms=12, color="k", mfc="w" if off > 1e-9 else "k", ls="none", clip_on=False)
    ax.set_xlim(eu[0], eu[-1])
    ax.set_ylim(ev[0], ev[-1])
    if r.directions[1] @ R_Y > 0.5:  # the depth into the body goes down the page, as the built-ins' world -z
        ax.invert_yaxis()
    ax.set_aspect("equal")
    names = r.names
    ax.set_xlabel(f"{names[0]} [mm] (R_r {_direction(r.directions[0])})", fontsize=8)
    ax.set_ylabel(f"{names[1]} [mm] (R_r {_direction(r.directions[1])})", fontsize=8)
    if k is not None:
        ax.set_title(f"z = {1e3 * r.centres()[2][k]:.4g} mm", fontsize=8)
    return mesh


def _direction(d: np.ndarray) -> str:
    return "(" + ", ".join(f"{x + 0.0:.3g}" for x in d) + ")"


def heat_map(m: ReachMap) -> Figure:
    """The figure of ``m``: one panel for a plane, a panel per z slice for a box (see the module docstring)."""
    r = m.region
    if r.kind == "box":
        nz = r.cells[2]
        slices: list[int | None] = sorted({round(x) for x in np.linspace(0, nz - 1, min(nz, MAX_PANELS))})
    else:
        slices = [None]
    cols = min(3, len(slices))
    rows = math.ceil(len(slices) / cols)
    eu, ev = r.extents[0], r.extents[1]
    w = 5.2 if cols == 1 else 3.4
    h = max(2.4, min(2.0 * w, w * ev / eu)) if eu > 0 else w
    fig = new_figure((w * cols + 1.2, h * rows + 1.1))
    axes = fig.subplots(rows, cols, squeeze=False)
    finite = m.field("min_clearance_mm")[m.reachable]
    finite = finite[np.isfinite(finite)]
    clearance_range = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    mesh = None
    for n, k in enumerate(slices):
        mesh = draw_panel(axes[n // cols, n % cols], m, k, clearance_range) or mesh
    for n in range(len(slices), rows * cols):
        axes[n // cols, n % cols].set_axis_off()
    if mesh is not None:
        fig.colorbar(mesh, ax=axes.ravel().tolist(), shrink=0.8, label="min clearance of the run [mm]")  # type: ignore[arg-type]
    handles: list[Artist] = [
        Patch(color=REACHABLE, label="reachable")
        if mesh is None
        else Patch(color="#21918c", label="reachable (colour)"),
        Patch(color=CATEGORY_COLOURS(1), label="unreachable"),
    ]
    if m.screened.any():
        handles.append(Patch(color=CATEGORY_COLOURS(0), label="unreachable (screened)"))
    if m.failed.any():
        handles.append(Patch(color=CATEGORY_COLOURS(2), label="run failed"))
    if m.spec.setup.obstacles:
        handles.append(Line2D([], [], color="k", lw=1.5, label="obstacle, its cut"))
        handles.append(Line2D([], [], color="k", lw=1.5, ls="--", label="obstacle, projected"))
    handles.append(Line2D([], [], marker="*", color="k", ls="none", ms=10, label="incision O_r (white: projected)"))
    fig.legend(handles=handles, loc="outside lower center", ncols=min(len(handles), 4), fontsize=7)
    sc, spec = m.spec.setup, m.spec
    robot = spec.robot_identity()
    measure = f"{m.reachable_area_mm2:.4g} mm^2" if r.kind == "plane" else f"{m.reachable_volume_mm3:.4g} mm^3"
    fig.suptitle(
        f"{sc.name}: {sc.mode.upper()}, {spec.backend}, robot {robot if isinstance(robot, str) else 'URDF'}; "
        f"reachable {measure} ({m.reachable_cells} of {r.count} cells)",
        fontsize=9,
    )
    return fig
