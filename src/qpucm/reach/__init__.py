"""Reachability maps: which points of a region the tool tip reaches through the incision.

For each cell of a target region (a plane patch or a box in R_r), the controller runs the setup
(tool, incision, mode, obstacles, robot) on a straight path from the incision to the cell's point,
and the run is judged (:mod:`qpucm.reach.point`): reachable or not, why, the minimum clearance,
the incision error, the joint margin. Each point is a case of the sweep engine: resumable, recorded
atomically, on a local pool or a Dask cluster.

``qpucm reach SPEC.toml --out DIR [--workers N | --dask ADDRESS]``; docs/reach.md.

Tool design (:mod:`qpucm.reach.design`): the member of a tool family (curved: radius and arc length;
spline: k control points) whose map covers the most of the region, within a budget of evaluations;
``qpucm design-tool SPEC.toml --out DIR``; docs/design-tool.md.
"""

from .design import DesignResult, ToolEvaluation, design_tool, evaluate_tools, pareto_front
from .design_spec import CurvedFamily, DesignSpec, SplineFamily, load_design, loads_design
from .map import ReachMap, reach_map
from .point import reach_point
from .region import MAX_CELLS, BoxRegion, PlaneRegion, Region
from .spec import ReachCase, ReachSpec, load_spec, loads_spec

__all__ = [
    "MAX_CELLS",
    "BoxRegion",
    "CurvedFamily",
    "DesignResult",
    "DesignSpec",
    "PlaneRegion",
    "ReachCase",
    "ReachMap",
    "ReachSpec",
    "Region",
    "SplineFamily",
    "ToolEvaluation",
    "design_tool",
    "evaluate_tools",
    "load_design",
    "load_spec",
    "loads_design",
    "loads_spec",
    "pareto_front",
    "reach_map",
    "reach_point",
]
