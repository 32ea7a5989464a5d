"""A design's figures: the Pareto plot of its tools, and reach maps side by side (one colour scale).

Drawn on an Agg canvas as :mod:`qpucm.plots` does; the maps' panels are :mod:`qpucm.reach.plot`'s.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from matplotlib import colormaps
from matplotlib.artist import Artist
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from ..plots import new_figure
from .plot import CATEGORY_COLOURS, REACHABLE, draw_panel

if TYPE_CHECKING:
    from .design import DesignResult
    from .map import ReachMap

__all__ = ["pareto_figure", "side_by_side"]


def pareto_figure(result: DesignResult) -> Figure:
    """Two panels over the evaluated tools: the reach share against the min clearance (colour: arc
    length) and against the arc length (colour: min clearance); the Pareto front ringed, the best
    starred. A tool with no clearance (no counted cell, or no obstacles) is drawn as a cross on the
    first panel's bottom edge."""
    evaluations = result.evaluations
    share = np.array([100.0 * e.share for e in evaluations])
    clearance = np.array([e.min_clearance_mm for e in evaluations])
    length = np.array([e.length_mm for e in evaluations])
    front = np.array([e.key in {p.key for p in result.pareto} for e in evaluations])
    best = np.array([e.key == result.best.key for e in evaluations])
    has = np.isfinite(clearance)
    fig = new_figure((11.0, 4.6))
    ax1, ax2 = fig.subplots(1, 2)
    lo = float(np.min(clearance[has])) if has.any() else 0.0
    hi = float(np.max(clearance[has])) if has.any() else 1.0
    pad = 0.1 * (hi - lo) if hi > lo else 0.1
    floor = lo - pad
    y = np.where(has, clearance, floor)
    s1 = ax1.scatter(
        share[has],
        y[has],
        c=length[has],
        cmap="plasma",
        s=36,
        vmin=length.min(),
        vmax=max(length.max(), length.min() + 1e-9),
        zorder=3,
    )
    if (~has).any():
        ax1.scatter(
            share[~has],
            y[~has],
            c=length[~has],
            cmap="plasma",
            marker="x",
            s=36,
            vmin=length.min(),
            vmax=max(length.max(), length.min() + 1e-9),
            zorder=3,
        )
    ax1.scatter(share[front & has], y[front & has], s=140, facecolors="none", edgecolors="k", lw=1.2, zorder=4)
    ax1.scatter(share[best], y[best], marker="*", s=260, facecolors="none", edgecolors="crimson", lw=1.4, zorder=5)
    ax1.set_ylim(floor - pad, hi + pad)
    ax1.set_xlabel("reachable share of the region [%]")
    ax1.set_ylabel("min clearance over the reachable cells [mm]\n(ranked to 0.01 mm)")
    fig.colorbar(s1, ax=ax1, label="arc length [mm]")
    c_lo, c_hi = (lo, hi if hi > lo else lo + 1.0) if has.any() else (0.0, 1.0)
    s2 = ax2.scatter(
        share,
        length,
        c=clearance,
        cmap=colormaps["viridis"].with_extremes(bad="#bbbbbb"),
        s=36,
        plotnonfinite=True,
        zorder=3,
        vmin=c_lo,
        vmax=c_hi,
    )
    ax2.scatter(share[front], length[front], s=140, facecolors="none", edgecolors="k", lw=1.2, zorder=4)
    ax2.scatter(share[best], length[best], marker="*", s=260, facecolors="none", edgecolors="crimson", lw=1.4, zorder=5)
    ax2.set_xlabel("reachable share of the region [%]")
    ax2.set_ylabel("arc length [mm]")
    fig.colorbar(s2, ax=ax2, label="min clearance [mm] (grey: none)")
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
        ax.set_xlim(-4, 104)
    handles: list[Artist] = [
        Line2D([], [], marker="o", ls="none", color="#888888", label="a tool"),
        Line2D([], [], marker="o", ls="none", mfc="none", mec="k", ms=11, label="Pareto front"),
        Line2D([], [], marker="*", ls="none", mfc="none", mec="crimson", ms=15, label=f"best: {result.best.label}"),
    ]
    if (~has).any():
        handles.insert(
            1, Line2D([], [], marker="x", ls="none", color="#888888", label="no clearance (no cell or obstacle)")
        )
    fig.legend(handles=handles, loc="outside lower center", ncols=len(handles), fontsize=8)
    spec = result.spec
    fig.suptitle(
        f"{spec.reach.setup.name}: {result.count} {spec.family.kind} tools ({spec.method}, budget {spec.budget}), "
        f"{spec.reach.region.count} cells each",
        fontsize=10,
    )
    return fig


def side_by_side(maps: Sequence[ReachMap], titles: Sequence[str] | None = None) -> Figure:
    """Plane maps of one region side by side, one panel each (as :func:`~qpucm.reach.plot.heat_map`'s),
    the reachable cells coloured by their run's min clearance on one scale; each title gets the
    reachable area."""
    if not maps:
        raise ValueError("no maps")
    titles = list(titles) if titles is not None else [m.spec.setup.name for m in maps]
    values = [m.field("min_clearance_mm")[m.reachable] for m in maps]
    finite = np.concatenate([v[np.isfinite(v)] for v in values])
    clearance_range = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    r = maps[0].region
    eu, ev = r.extents[0], r.extents[1]
    w = 4.2
    h = max(2.4, min(2.0 * w, w * ev / eu))
    fig = new_figure((w * len(maps) + 1.4, h + 1.3))
    axes = fig.subplots(1, len(maps), squeeze=False)[0]
    mesh = None
    for ax, m, title in zip(axes, maps, titles, strict=True):
        mesh = draw_panel(ax, m, None, clearance_range) or mesh
        ax.set_title(
            f"{title}\nreachable {m.reachable_area_mm2:.4g} mm^2 ({m.reachable_cells} of {m.region.count} cells)",
            fontsize=9,
        )
    if mesh is not None:
        fig.colorbar(mesh, ax=list(axes), shrink=0.85, label="min clearance of the run [mm]")  # type: ignore[arg-type]
    handles: list[Artist] = [
        Patch(
            color=REACHABLE if mesh is None else "#21918c", label="reachable" + ("" if mesh is None else " (colour)")
        ),
        Patch(color=CATEGORY_COLOURS(1), label="unreachable"),
        Patch(color=CATEGORY_COLOURS(0), label="unreachable (screened)"),
    ]
    if any(m.failed.any() for m in maps):
        handles.append(Patch(color=CATEGORY_COLOURS(2), label="run failed"))
    if maps[0].spec.setup.obstacles:
        handles.append(Line2D([], [], color="k", lw=1.5, label="obstacle, its cut"))
        handles.append(Line2D([], [], color="k", lw=1.5, ls="--", label="obstacle, projected"))
    handles.append(Line2D([], [], marker="*", color="k", ls="none", ms=10, label="incision O_r (white: projected)"))
    fig.legend(handles=handles, loc="outside lower center", ncols=min(len(handles), 4), fontsize=7)
    return fig
