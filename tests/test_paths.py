"""Tests of qpucm.paths: geometry, validation and the path tracker."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from qpucm.errors import InvalidArgumentError
from qpucm.paths import Helix, Line, Path, PathPoint, Polyline, Spiral, concat, text
from qpucm.paths.text import outlines


def segment_angles(path: Path) -> np.ndarray:
    """Angles [rad] between consecutive segment directions."""
    d = np.diff(path.points, axis=0)
    d /= np.linalg.norm(d, axis=1)[:, None]
    return np.arccos(np.clip(np.einsum("ij,ij->i", d[:-1], d[1:]), -1.0, 1.0))


def distance_to_polyline(q: np.ndarray, pts: np.ndarray) -> float:
    a, b = pts[:-1], pts[1:]
    d = b - a
    t = np.clip(np.einsum("ij,ij->i", q - a, d) / np.einsum("ij,ij->i", d, d), 0.0, 1.0)
    return float(np.linalg.norm(q - a - t[:, None] * d, axis=1).min())


# --- geometry ---------------------------------------------------------------------------------


def test_line_arc_length_point_tangent():
    line = Line((0, 0, 0), (3e-3, 4e-3, 0))
    assert line.length == pytest.approx(5e-3, rel=1e-12)
    np.testing.assert_allclose(line.arc, [0.0, 5e-3])
    np.testing.assert_allclose(line.point(2.5e-3), [1.5e-3, 2e-3, 0])
    np.testing.assert_allclose(line.tangent(1e-3), [0.6, 0.8, 0])
    np.testing.assert_allclose(line.point(-1.0), line.start)  # clamped
    np.testing.assert_allclose(line.point(1.0), line.end)
    fine = Line((0, 0, 0), (0, 1e-2, 0), ds=1e-4)
    assert len(fine.points) == 101
    assert fine.length == pytest.approx(1e-2, rel=1e-12)


def test_point_tangent_interpolation_on_polyline():
    p = Path([[0, 0, 0], [1e-3, 0, 0], [1e-3, 2e-3, 0]])
    np.testing.assert_allclose(p.arc, [0, 1e-3, 3e-3])
    np.testing.assert_allclose(p.point(0.5e-3), [0.5e-3, 0, 0])
    np.testing.assert_allclose(p.point(2e-3), [1e-3, 1e-3, 0])
    np.testing.assert_allclose(p.tangent(0.5e-3), [1, 0, 0])
    np.testing.assert_allclose(p.tangent(2e-3), [0, 1, 0])
    np.testing.assert_allclose(p.tangent(1e-3), [0, 1, 0])  # at the vertex: the next segment
    np.testing.assert_allclose(p.tangent(5.0), [0, 1, 0])


def test_consecutive_duplicates_removed():
    p = Path([[0, 0, 0], [0, 0, 0], [1e-3, 0, 0], [1e-3, 0, 0], [1e-3, 1e-3, 0]])
    assert len(p.points) == 3
    assert p.length == pytest.approx(2e-3)


def test_helix_length_matches_analytic():
    r, pitch, turns = 2e-3, 1e-3, 3
    analytic = 2 * math.pi * turns * math.hypot(r, pitch / (2 * math.pi))
    fine = Helix(r, pitch, turns, ds=5e-6)
    assert fine.length == pytest.approx(analytic, rel=1e-6)
    # default sampling: vertices at most ds apart, and the chord sum is exact for a polyline
    h = Helix(r, pitch, turns)
    n = len(h.points) - 1
    dth = 2 * math.pi * turns / n
    chord = math.hypot(2 * r * math.sin(dth / 2), pitch * dth / (2 * math.pi))
    assert chord <= 5e-5
    assert h.length == pytest.approx(n * chord, rel=1e-12)
    assert h.length == pytest.approx(analytic, rel=1e-4)


def test_helix_geometry_and_conical_start():
    start = np.array([0.0, 13e-3, 0.0])
    h = Helix(1e-3, 0.5e-3, 2, start=start)
    np.testing.assert_allclose(h.start, start + [0, 0, 1e-3], atol=1e-15)  # axis y: radial u = z
    np.testing.assert_allclose(h.end[1], start[1] + 2 * 0.5e-3)
    radial = np.linalg.norm(h.points[:, [0, 2]], axis=1)
    np.testing.assert_allclose(radial, 1e-3, rtol=1e-12)
    cone = Helix(0.0, 1e-3, 4, start=start, radius_end=2e-3)
    np.testing.assert_allclose(cone.start, start, atol=1e-15)
    assert np.linalg.norm(cone.end[[0, 2]]) == pytest.approx(2e-3)
    assert cone.vertex_tangents is not None
    assert np.max(np.linalg.norm(np.diff(cone.points, axis=0), axis=1)) <= 5e-5 + 1e-15
    hz = Helix(1e-3, 1e-3, 1, axis="z", phase=math.pi / 2)
    np.testing.assert_allclose(hz.start, [0, 1e-3, 0], atol=1e-15)


def test_circle_sagitta_small():
    r, ds = 2e-3, 5e-5
    circle = Spiral(r, 1, radius_start=r, axis="z", ds=ds)
    np.testing.assert_allclose(np.linalg.norm(circle.points, axis=1), r, rtol=1e-12)
    mid = (circle.points[1:] + circle.points[:-1]) / 2
    sagitta = r - np.linalg.norm(mid, axis=1)
    assert sagitta.max() <= ds**2 / (8 * r) * (1 + 1e-9)
    assert sagitta.max() < 2e-7
    assert circle.length == pytest.approx(2 * math.pi * r, rel=1e-4)


def test_spiral_starts_at_centre_in_plane():
    start = np.array([1e-3, 2e-3, 3e-3])
    s = Spiral(2e-3, 3, start=start)
    np.testing.assert_allclose(s.start, start, atol=1e-15)
    np.testing.assert_allclose(s.points[:, 1], start[1])  # plane normal to y
    assert np.linalg.norm(s.end - start) == pytest.approx(2e-3)


def test_transformed_rotates_about_z():
    s = Spiral(2e-3, 2, start=(0, 5e-3, 0))
    M = pin.SE3(pin.rpy.rpyToMatrix(0, 0, math.pi / 2), np.array([1e-3, 0, 0]))
    t = s.transformed(M)
    assert isinstance(t, Path)
    assert t.length == pytest.approx(s.length, rel=1e-12)
    for k in (0, 10, len(s.points) - 1):
        np.testing.assert_allclose(t.points[k], M.act(s.points[k]), atol=1e-15)
    sm = 0.3 * s.length
    np.testing.assert_allclose(t.tangent(sm), M.rotation @ s.tangent(sm), atol=1e-12)
    np.testing.assert_allclose(t.vertex_tangents, s.vertex_tangents @ M.rotation.T, atol=1e-12)


def test_polyline_corner_rounding():
    corners = np.array([[0, 0, 0], [10e-3, 0, 0], [10e-3, 10e-3, 0], [0, 10e-3, 5e-3], [0, 1e-3, 5e-3]])
    radius = 1e-3
    sharp = Polyline(corners)
    assert len(sharp.points) == len(corners)
    rounded = Polyline(corners, corner_radius=radius)
    np.testing.assert_allclose(rounded.start, corners[0])
    np.testing.assert_allclose(rounded.end, corners[-1])
    assert segment_angles(sharp).max() > 1.0
    assert segment_angles(rounded).max() < math.radians(5)
    assert rounded.length < sharp.length
    for c in corners[1:-1]:
        d = distance_to_polyline(c, rounded.points)
        assert 0 < d < radius


def test_polyline_corner_radius_clamped_to_half_segments():
    corners = np.array([[0, 0, 0], [1e-3, 0, 0], [1e-3, 1e-3, 0]])
    rounded = Polyline(corners, corner_radius=5e-3)  # too big: uses half of each segment
    assert segment_angles(rounded).max() < math.radians(10)
    assert distance_to_polyline(np.array([0.5e-3, 0, 0]), rounded.points) < 1e-12
    assert distance_to_polyline(np.array([1e-3, 0.5e-3, 0]), rounded.points) < 1e-12


def test_text_murocs():
    height, ds = 3e-3, 5e-5
    start = np.array([0.0, 13e-3, 0.0])
    path = text("μRoCS", height, start=start)
    strokes = outlines("μRoCS", height)
    assert len(strokes) >= 5  # μ, R (2), o (2), C, S
    assert all(np.allclose(s[0], s[-1]) for s in strokes)  # each outline is closed
    pts = path.points
    np.testing.assert_allclose(pts[:, 1], start[1])  # in the plane normal to y
    assert np.linalg.norm(np.diff(pts, axis=0), axis=1).max() <= ds + 1e-12  # connected, fine
    up = np.ptp(pts[:, 2])
    wide = np.ptp(pts[:, 0])
    assert 3e-3 <= up <= 4.5e-3  # cap height 3 mm, plus μ's descender
    assert 3 * height < wide < 6 * height
    centre = (pts.min(axis=0) + pts.max(axis=0)) / 2
    np.testing.assert_allclose(centre, start, atol=1e-9)
    # the path passes along every outline, in reading order
    for s in strokes:
        q = start + np.column_stack((-s[:, 0], np.zeros(len(s)), s[:, 1]))  # right = z x y = -x
        assert max(distance_to_polyline(v, pts) for v in q[:: max(len(q) // 8, 1)]) < 1e-9
    firsts = [np.argmin(np.linalg.norm(pts - start - [-s[0, 0], 0, s[0, 1]], axis=1)) for s in strokes]
    assert firsts == sorted(firsts)
    hline = outlines("H", height)
    assert np.ptp(np.vstack(hline)[:, 1]) == pytest.approx(height, rel=1e-6)


def test_text_other_plane():
    path = text("Lo", 2e-3, normal="z", up="y", ds=1e-4)
    np.testing.assert_allclose(path.points[:, 2], 0.0, atol=1e-15)
    assert np.ptp(path.points[:, 0]) > np.ptp(path.points[:, 1]) * 0.5


def test_concat_inserts_travel_segment():
    a = Line((0, 0, 0), (0, 10e-3, 0))
    b = Line((1e-3, 10e-3, 0), (1e-3, 12e-3, 0))
    c = concat(a, b)
    assert c.length == pytest.approx(10e-3 + 1e-3 + 2e-3)
    assert len(c.points) == 4
    np.testing.assert_allclose(c.point(10.5e-3), [0.5e-3, 10e-3, 0])
    meet = concat(a, Line(a.end, (0, 20e-3, 0)))
    assert len(meet.points) == 3
    assert meet.length == pytest.approx(20e-3)
    with pytest.raises(InvalidArgumentError) as e:
        concat(a, b, join=False)
    assert e.value.argument == "paths"
    helix = Helix(0.0, 1e-3, 2, start=a.end, radius_end=2e-3)
    both = concat(a, helix, join=False)
    assert both.length == pytest.approx(a.length + helix.length)


# --- validation --------------------------------------------------------------------------------

BAD = [
    ("points", lambda: Path([[0, 0, 0]])),
    ("points", lambda: Path([[0, 0, 0], [0, 0, 0]])),
    ("points", lambda: Path(np.array([[0, 0, 0], [np.nan, 0, 0]]))),
    ("points", lambda: Path([0, 1, 2])),
    ("tangents", lambda: Path([[0, 0, 0], [1, 0, 0]], tangents=[[1, 0, 0]])),
    ("s", lambda: Line((0, 0, 0), (1, 0, 0)).point(float("nan"))),
    ("M", lambda: Line((0, 0, 0), (1, 0, 0)).transformed(np.eye(3))),
    ("window", lambda: Line((0, 0, 0), (1, 0, 0)).tracker(window=0.0)),
    ("p", lambda: Line((0, 0, 0), (1, 0, 0)).tracker().project([0, 0])),
    ("start", lambda: Line((0, 0), (1, 0, 0))),
    ("end", lambda: Line((0, 0, 0), (0, 0, 0))),
    ("ds", lambda: Line((0, 0, 0), (1, 0, 0), ds=-1.0)),
    ("radius", lambda: Helix(-1e-3, 1e-3, 1)),
    ("radius", lambda: Helix(0.0, 1e-3, 1)),
    ("radius_end", lambda: Helix(1e-3, 1e-3, 1, radius_end=-1.0)),
    ("pitch", lambda: Helix(1e-3, -1e-3, 1)),
    ("turns", lambda: Helix(1e-3, 1e-3, 0)),
    ("axis", lambda: Helix(1e-3, 1e-3, 1, axis="w")),
    ("ds", lambda: Helix(1e-3, 1e-3, 1, ds=0)),
    ("start", lambda: Helix(1e-3, 1e-3, 1, start=(0, np.inf, 0))),
    ("radius", lambda: Spiral(0.0, 1)),
    ("turns", lambda: Spiral(1e-3, -2)),
    ("radius_start", lambda: Spiral(1e-3, 1, radius_start=-1e-3)),
    ("phase", lambda: Spiral(1e-3, 1, phase=float("nan"))),
    ("points", lambda: Polyline([[0, 0, 0]])),
    ("corner_radius", lambda: Polyline([[0, 0, 0], [1, 0, 0]], corner_radius=-1)),
    ("word", lambda: text("", 3e-3)),
    ("word", lambda: text("   ", 3e-3)),
    ("height", lambda: text("a", 0.0)),
    ("normal", lambda: text("a", 3e-3, normal="q")),
    ("up", lambda: text("a", 3e-3, normal="y", up="y")),
    ("font", lambda: text("a", 3e-3, font=12)),  # type: ignore[arg-type]
    ("paths", lambda: concat()),
    ("paths", lambda: concat(Line((0, 0, 0), (1, 0, 0)), "line")),  # type: ignore[arg-type]
]


@pytest.mark.parametrize(("name", "call"), BAD, ids=[f"{n}-{i}" for i, (n, _) in enumerate(BAD)])
def test_invalid_arguments_name_the_argument(name, call):
    with pytest.raises(InvalidArgumentError) as e:
        call()
    assert e.value.argument == name
    assert str(e.value).startswith(name)
    assert isinstance(e.value, ValueError)


# --- tracker -----------------------------------------------------------------------------------


def test_tracker_monotone_along_helix_with_noise():
    r, pitch = 2e-3, 1e-3
    helix = Helix(r, pitch, 3)
    tr = helix.tracker(window=2e-3)
    rng = np.random.default_rng(0)
    last = 0.0
    for s_true in np.linspace(0.0, helix.length, 600):
        q = helix.point(s_true) + rng.normal(scale=2e-5, size=3)
        pp = tr.project(q)
        assert isinstance(pp, PathPoint)
        assert pp.s >= last
        assert abs(pp.s - s_true) < 1e-4
        np.testing.assert_allclose(pp.point, helix.point(pp.s), atol=1e-12)
        assert abs(np.linalg.norm(pp.tangent) - 1.0) < 1e-12
        on_vertex = np.allclose(pp.point, helix.points[pp.segment], atol=1e-15)
        held = pp.s == last  # the point was behind the progress
        # otherwise the offset is exactly normal to the chord
        assert on_vertex or held or pp.at_end or abs((q - pp.point) @ pp.tangent) < 1e-12
        last = pp.s
    assert pp.at_end


def test_tracker_does_not_jump_to_next_turn_or_back():
    helix = Helix(2e-3, 1e-3, 3)
    window = 2e-3
    tr = helix.tracker(window=window)
    s_now = 5e-3
    for s in np.linspace(0.0, s_now, 11):  # progress moves at most one window per call
        tr.project(helix.point(s))
    assert tr.s == pytest.approx(s_now, abs=1e-9)
    # a point on the next turn (one turn further along, 1 mm away along the axis)
    turn = 2 * math.pi * math.hypot(2e-3, 1e-3 / (2 * math.pi))
    pp = tr.project(helix.point(s_now + turn))
    assert s_now <= pp.s <= s_now + window + 1e-12
    # a point behind: progress stays
    before = tr.s
    pp = tr.project(helix.point(before - 1e-3))
    assert pp.s == before
    np.testing.assert_allclose(pp.point, helix.point(before), atol=1e-12)
    assert not pp.at_end
    tr.reset()
    assert tr.s == 0.0


def test_tracker_self_crossing_x():
    mm = 1e-3
    x_shape = Polyline(np.array([[-1, -1, 0], [1, 1, 0], [1, -1, 0], [-1, 1, 0]]) * mm)
    tr = x_shape.tracker(window=2e-3)
    rng = np.random.default_rng(1)
    for s_true in np.linspace(0.0, x_shape.length, 400):
        q = x_shape.point(s_true) + rng.normal(scale=1e-5, size=3)
        pp = tr.project(q)
        assert abs(pp.s - s_true) < 5e-5  # through the crossing, on the current stroke
    # exactly at the crossing while on the first stroke: stays on the first stroke
    tr.reset()
    tr.project(x_shape.point(1.0 * mm))
    pp = tr.project([0.0, 0.0, 0.0])
    assert pp.segment == 0
    assert pp.s == pytest.approx(math.sqrt(2) * mm)


def test_tracker_hands_over_at_right_angle_corner():
    corner = Polyline([[0, 0, 0], [5e-3, 0, 0], [5e-3, 5e-3, 0]])
    tr = corner.tracker()
    for x in (2e-3, 4e-3):
        pp = tr.project([x, 1e-4, 0])
    assert pp.segment == 0
    np.testing.assert_allclose(pp.tangent, [1, 0, 0])
    for overshoot in (0.0, 1e-5, 3e-4):  # moving past the corner along +x
        pp = tr.project([5e-3 + overshoot, -1e-5, 0])
        assert pp.segment == 1
        np.testing.assert_allclose(pp.tangent, [0, 1, 0])
        np.testing.assert_allclose(pp.point, [5e-3, 0, 0], atol=1e-15)
        assert pp.s == pytest.approx(5e-3)
    pp = tr.project([5e-3 + 1e-5, 1e-3, 0])  # then along the next segment
    assert pp.segment == 1 and pp.s == pytest.approx(6e-3)
    # closed loop: a tip moving along the tangent with a proportional correction passes the corner
    tr.reset()
    tip, dt, v, k = np.array([0.0, 1e-4, 0.0]), 0.01, 2e-3, 5.0
    for _ in range(2000):
        pp = tr.project(tip)
        if pp.at_end:
            break
        tip = tip + dt * (v * pp.tangent + k * (pp.point - tip))
    assert pp.at_end
    assert np.linalg.norm(tip - corner.end) < 2e-4


def test_tracker_end_detection():
    line = Line((0, 0, 0), (0, 10e-3, 0))
    tr = line.tracker()
    assert not tr.project([0, 5e-3, 0]).at_end  # window: progress 2 mm at most per call
    assert tr.s == pytest.approx(2e-3)
    for _ in range(5):
        pp = tr.project([1e-4, 20e-3, 0])
    assert pp.at_end
    assert pp.s == line.length
    np.testing.assert_allclose(pp.point, line.end)
    assert pp.segment == 0
    tr.reset()
    pp = tr.project([0, 10e-3 - 1e-10, 0])
    assert not pp.at_end and tr.s == pytest.approx(2e-3)
