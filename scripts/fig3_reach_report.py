"""Fig. 3's anatomy: the straight tool's reachability map against the best curved tool's (docs/design-tool.md).

The scene is ``fig3-behind-obstacle``'s (UCM, d_cri 1 mm; the 1.5 mm organ 10 mm deep on r_y; hqp):
the region an 8 x 8 mm patch of the plane normal to r_y at the hidden spiral's depth, 20 mm, centred
on r_y. The design searches curved tools (radius 8-40 mm, arc length 15-40 mm, at most 30 mm of tool
beyond the incision) on the patch at 1 mm (64 cells), by the grid method within a budget of 20 tools;
then the straight tool (the scene's 100 mm, 2.4 -> 0.5 mm) and the best curved tool (1 mm body) are
mapped at 0.5 mm (256 cells) and drawn side by side into docs/img/fig3-reach-straight-vs-curved.png
(the design's Pareto plot into docs/img/fig3-reach-pareto.png).

Every cell is recorded under --out (default out/fig3-reach): a rerun computes nothing it has.

Run: PYTHONPATH=src python scripts/fig3_reach_report.py [--workers 2] [--out out/fig3-reach]
"""

from __future__ import annotations

import argparse
import dataclasses
import pathlib
import platform
import sys
import time
from typing import Literal

from qpucm.reach import CurvedFamily, DesignSpec, PlaneRegion, ReachSpec, design_tool, reach_map
from qpucm.reach.design_plot import side_by_side
from qpucm.scenarios import FIG3_ARC, FIG3_DEPTH, FIG3_RADIUS, fig3_behind_obstacle

MM = 1e-3
HALF = 4 * MM  # the patch: +-4 mm about r_y
COARSE, FINE = 1 * MM, 0.5 * MM  # the design's cells, the comparison's
# the UCM's d_cri (1 mm) and 0.1 mm: a run that slides along the UCM's wall stays at d_cri (to 1 um), and
# the reach spec's default bound, d_cri itself, would refuse it by rounding
INCISION_TOLERANCE = 1.1 * MM
IMG = pathlib.Path(__file__).resolve().parent.parent / "docs" / "img"


def region(resolution: float) -> PlaneRegion:
    return PlaneRegion([0, FIG3_DEPTH, 0], [1, 0, 0], [0, 0, 1], [-HALF, HALF], [-HALF, HALF], resolution=resolution)


def reach_spec(tool: Literal["curved", "straight"], resolution: float) -> ReachSpec:
    return ReachSpec(
        fig3_behind_obstacle(tool),
        region(resolution),
        backend="hqp",
        incision_tolerance=INCISION_TOLERANCE,
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("out/fig3-reach"))
    parser.add_argument("--budget", type=int, default=20)
    args = parser.parse_args()
    print(f"# {platform.node()}, Python {platform.python_version()}, {args.workers} workers: {' '.join(sys.argv)}")

    t0 = time.perf_counter()
    spec = DesignSpec(
        reach_spec("curved", COARSE),
        CurvedFamily(radius=(8 * MM, 40 * MM), arc_length=(15 * MM, 40 * MM)),
        budget=args.budget,
        max_insertion=30 * MM,
        source="scripts/fig3_reach_report.py",
    )
    design = design_tool(spec, args.out / "design", workers=args.workers, progress=True)
    design.save_plots(args.out / "design")
    fig = design.pareto_figure()
    fig.savefig(IMG / "fig3-reach-pareto.png", dpi=110)
    t_design = time.perf_counter() - t0
    cells = spec.reach.region.count
    print(f"\n## Design ({design.count} tools x {cells} cells, {t_design:.0f} s, {design.ran} cells run now)\n")
    print(design.markdown())
    best = design.best
    print(f"best: {best.label} ({best.cells} of {best.total} cells at 1 mm)\n")

    t1 = time.perf_counter()
    straight = reach_map(reach_spec("straight", FINE), args.out / "straight", workers=args.workers)
    fine = dataclasses.replace(spec, reach=reach_spec("curved", FINE)).tool_spec(best.x)
    curved = reach_map(fine, args.out / "curved", workers=args.workers)
    fig3 = reach_map(reach_spec("curved", FINE), args.out / "fig3-curved", workers=args.workers)
    t_maps = time.perf_counter() - t1
    print(f"## Maps at 0.5 mm ({straight.region.count} cells each, {t_maps:.0f} s)\n")
    print("| tool | reachable area [mm^2] | cells | min clearance [mm] |")
    print("|---|---|---|---|")
    for label, m in (
        ("straight (fig3-behind-obstacle-straight, 100 mm)", straight),
        (f"best curved: {best.label}", curved),
        (f"Fig. 3's curved r={FIG3_RADIUS / MM:g} L={FIG3_ARC / MM:g}", fig3),
    ):
        c = m.field("min_clearance_mm")[m.reachable]
        low = f"{c.min():.3g}" if c.size else "-"
        print(f"| {label} | {m.reachable_area_mm2:.4g} | {m.reachable_cells} of {m.region.count} | {low} |")
    fig = side_by_side([straight, curved], ["straight tool (100 mm)", f"best curved tool ({best.label} mm)"])
    path = IMG / "fig3-reach-straight-vs-curved.png"
    fig.savefig(path, dpi=110)
    print(f"\nwrote {path}, {IMG / 'fig3-reach-pareto.png'}; {time.perf_counter() - t0:.0f} s in all")
    return 0


if __name__ == "__main__":
    sys.exit(main())
