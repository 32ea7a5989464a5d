"""Tool geometry: the conventions of docs/design.md and the projection protocol."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import qpucm
from qpucm.geometry.incision import incision_geometry


def test_straight_tool_lies_along_y() -> None:
    tool = qpucm.StraightTool(0.1)
    np.testing.assert_allclose(tool.tip, [0.0, 0.1, 0.0])
    p = tool.project(np.array([0.003, 0.05, -0.002]))
    assert p.s == pytest.approx(0.05) and p.on_tool
    np.testing.assert_allclose(p.tangent, [0, 1, 0])
    np.testing.assert_allclose(p.curvature, 0.0)


def test_curved_tool_leaves_along_y_and_bends_toward_x() -> None:
    r, length = 0.02, 0.03
    tool = qpucm.CurvedTool(r, length)
    s = np.linspace(0, length, 7)
    pts = np.array([tool.point(x) for x in s])
    np.testing.assert_allclose(pts[:, 0], r * (1 - np.cos(s / r)))
    np.testing.assert_allclose(pts[:, 1], r * np.sin(s / r))
    for x in s:
        p = tool.project(tool.point(x) + 1e-3 * np.array([0.0, 0.0, 1.0]))
        assert p.s == pytest.approx(x, abs=1e-12)
        # the curvature vector points at the centre (r, 0, 0) with norm 1/r
        np.testing.assert_allclose(p.curvature * r * r, tool.centre - p.point, atol=1e-12)
        assert p.tangent @ p.curvature == pytest.approx(0.0, abs=1e-9)


def test_projection_is_the_closest_point() -> None:
    rng = np.random.default_rng(0)
    for tool in (
        qpucm.CurvedTool(0.016, 0.03),
        qpucm.SplineTool([qpucm.CurvedTool(0.02, 0.04).point(s) for s in np.linspace(0, 0.04, 9)]),
    ):
        dense = np.array([tool.point(s) for s in np.linspace(0, tool.length, 4001)])
        for _ in range(20):
            q = tool.point(rng.uniform(0.1, 0.9) * tool.length) + rng.normal(size=3) * 2e-3
            p = tool.project(q)
            assert np.linalg.norm(q - p.point) <= np.min(np.linalg.norm(dense - q, axis=1)) + 1e-9
            assert (q - p.point) @ p.tangent == pytest.approx(0.0, abs=1e-9)


def test_spline_tool_sampled_from_an_arc_matches_the_arc() -> None:
    arc = qpucm.CurvedTool(0.02, 0.04)
    spline = qpucm.SplineTool([arc.point(s) for s in np.linspace(0, 0.04, 41)])
    assert spline.length == pytest.approx(arc.length, rel=1e-5)
    q = np.array([0.012, 0.016, 0.001])
    a, b = arc.project(q), spline.project(q)
    np.testing.assert_allclose(b.point, a.point, atol=1e-7)
    np.testing.assert_allclose(b.curvature, a.curvature, rtol=2e-2)


def test_spline_tool_extends_straight_beyond_its_tip() -> None:
    spline = qpucm.SplineTool([[0, 0, 0], [0, 0.01, 0.001], [0, 0.02, 0.003]])
    far = spline.tip + 0.01 * spline.project(spline.tip).tangent
    p = spline.project(far)
    assert not p.on_tool and p.s == pytest.approx(spline.length + 0.01, rel=1e-6)
    np.testing.assert_allclose(p.curvature, 0.0)


def test_incision_geometry_offset_is_normal_to_the_tool() -> None:
    tool = qpucm.CurvedTool(0.025, 0.04)
    oMe = pin.SE3(pin.exp3(np.array([0.1, 0.2, -0.3])), np.array([0.01, -0.02, 0.03]))
    incision = oMe.act(tool.point(0.02) + np.array([0.0005, 0.0, 0.0008]))
    g = incision_geometry(tool, oMe, incision)
    assert g.d @ g.proj.tangent == pytest.approx(0.0, abs=1e-12)
    assert g.d_norm == pytest.approx(np.hypot(0.0005 * np.cos(0.8), 0.0008), rel=0.05)


def test_aligned_start_puts_the_extended_tool_through_the_incision() -> None:
    inc = pin.SE3(pin.exp3(np.array([0.3, 0.0, 0.2])), np.array([0.1, 0.2, 0.3]))
    for tool in (qpucm.StraightTool(0.1), qpucm.CurvedTool(0.02, 0.03)):
        oMe = qpucm.aligned_start(tool, inc, offset=2e-3)
        g = incision_geometry(tool, oMe, inc.translation)
        assert g.d_norm < 1e-12
        assert g.proj.s == pytest.approx(tool.length + 2e-3)
        # the tangent there points along r_y
        k_world = oMe.rotation @ g.proj.tangent
        np.testing.assert_allclose(k_world, inc.rotation[:, 1], atol=1e-12)
