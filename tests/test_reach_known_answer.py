"""The reachability map's known answer: a straight tool under RCM, no obstacle and no robot, its axis within
a cone of half-angle theta about r_y (the ``tilt`` task) and inserted at most D (the ``depth`` task). Its tip
then reaches exactly the points p of R_r with ``|p| <= D`` and ``angle(p, r_y) <= theta``: in the plane
z = 0, the circular sector of radius D and half-angle theta about r_y. The map must match it to within one
grid cell (a cell may differ only where the sector's boundary passes within a cell of its centre)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from qpucm.reach import loads_spec, reach_map

THETA_DEG, DEPTH_MM, CELL_MM = 25.0, 16.0, 2.0
SPEC = f"""
mode = "rcm"
[tool]
kind = "straight"
length_mm = 40
diameter_mm = 1.0
[incision]
rpy_deg = [-90, 0, 0]
[gains]
dt = 0.02
stall_time = 1.0
max_tilt_deg = {THETA_DEG}
max_depth_mm = {DEPTH_MM}
[stack]
inside = [["rcm"], ["tilt", "depth"], ["path_following"]]
[run]
backend = "hqp"

[region]
kind = "plane"
u_range_mm = [-12, 12]
v_range_mm = [0, 20]
resolution_mm = {CELL_MM}
"""


def _sector_distance(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Signed distance [mm] from points (x, y) of the plane to the sector's boundary (< 0 inside)."""
    r = np.hypot(x, y)
    angle = np.arctan2(np.abs(x), y)
    theta = math.radians(THETA_DEG)
    to_arc = r - DEPTH_MM
    to_side = np.where(angle > theta, r * np.sin(np.minimum(angle - theta, math.pi / 2)), -r * np.sin(theta - angle))
    return np.maximum(to_arc, to_side)


@pytest.fixture(scope="module")
def the_map():  # type: ignore[no-untyped-def]
    return reach_map(loads_spec(SPEC), workers=2)


def test_the_map_is_the_cone_section_to_within_one_cell(the_map) -> None:  # type: ignore[no-untyped-def]
    points = np.array([r["point_mm"] for r in the_map.records])
    inside = _sector_distance(points[:, 0], points[:, 1]).reshape(the_map.shape)
    exact = inside <= 0.0
    wrong = the_map.reachable != exact
    crossed = np.abs(inside) <= CELL_MM * math.sqrt(2.0) / 2.0  # cells the boundary passes through
    assert not (wrong & ~crossed).any(), np.argwhere(wrong & ~crossed)
    assert exact.sum() >= 12 and (~exact).sum() >= 40  # both sides of the boundary are well represented
    for r, e in zip(the_map.records, exact.ravel(), strict=True):
        if not r["reachable"] and e:  # a miss inside the sector: on the boundary only, already checked
            continue
        if r["reachable"]:
            assert r["insertion_mm"] <= DEPTH_MM + 1e-3 and r["outcome"] == "completed"


@pytest.mark.parametrize("side", [-1.0, 1.0], ids=["inside", "outside"])
def test_points_a_millimetre_either_side_of_the_boundary(side: float) -> None:
    """Sharper than the map's cells: 5 deg either side of the cone at 10 mm (0.87 mm off it) and 1 mm either
    side of the depth limit, on the axis and along the cone."""
    from qpucm.reach import reach_point

    spec = loads_spec(SPEC)
    theta = math.radians(THETA_DEG + 5.0 * side)
    points = [
        (10.0 * math.sin(theta), 10.0 * math.cos(theta)),
        (-10.0 * math.sin(theta), 10.0 * math.cos(theta)),
        (0.0, DEPTH_MM + side),
        (
            (DEPTH_MM + side) * math.sin(math.radians(THETA_DEG - 8.0)),
            (DEPTH_MM + side) * math.cos(math.radians(THETA_DEG - 8.0)),
        ),
    ]
    for x, y in points:
        r = reach_point(spec, np.array([x, y, 0.0]) * 1e-3)
        assert r["reachable"] == (side < 0), (x, y, r["why"])


def test_without_the_limits_the_cone_is_not_there() -> None:
    """The same cells beyond the tilt limit, without the tilt and depth tasks: the tool reaches them."""
    spec = loads_spec(SPEC.replace('inside = [["rcm"], ["tilt", "depth"], ["path_following"]]', ""))
    from qpucm.reach import reach_point

    wide = reach_point(spec, np.array([8.0, 8.0, 0.0]) * 1e-3)  # 45 deg off r_y, 11.3 mm deep
    deep = reach_point(spec, np.array([0.0, 19.0, 0.0]) * 1e-3)
    assert wide["reachable"] and deep["reachable"]
    limited = loads_spec(SPEC)
    assert not reach_point(limited, np.array([8.0, 8.0, 0.0]) * 1e-3)["reachable"]
    assert not reach_point(limited, np.array([0.0, 19.0, 0.0]) * 1e-3)["reachable"]
