"""Reachability maps: which points of a region the tool tip reaches through the incision.

For each cell of a target region (a plane patch or a box in R_r), the controller runs the setup
(tool, incision, mode, obstacles, robot) on a straight path from the incision to the cell's point,
and the run is judged (:mod:`qpucm.reach.point`): reachable or not, why, the minimum clearance,
the incision error, the joint margin. Each point is a case of the sweep engine: resumable, recorded
atomically, on a local pool or a Dask cluster.

``qpucm reach SPEC.toml --out DIR [--workers N | --dask ADDRESS]``; docs/reach.md.
"""

from .map import ReachMap, reach_map
from .point import reach_point
from .region import MAX_CELLS, BoxRegion, PlaneRegion, Region
from .spec import ReachCase, ReachSpec, load_spec, loads_spec

__all__ = [
    "MAX_CELLS",
    "BoxRegion",
    "PlaneRegion",
    "ReachCase",
    "ReachMap",
    "ReachSpec",
    "Region",
    "load_spec",
    "loads_spec",
    "reach_map",
    "reach_point",
]
