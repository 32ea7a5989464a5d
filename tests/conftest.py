"""Shared test helpers: random states near an incision, the tools (finite differences: ``fd_registry.py``)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import qpucm

INCISION = pin.SE3(pin.exp3(np.array([0.2, -0.1, 0.3])), np.array([0.01, 0.02, 0.1]))


def pose_near_incision(
    tool: qpucm.Tool, rng: np.random.Generator, lateral: float = 3e-3, incision: pin.SE3 = INCISION
) -> pin.SE3:
    """A random ``oMe`` whose tool passes within about ``lateral`` [m] of the incision point."""
    s = rng.uniform(0.3, 1.2) * tool.length
    p = tool.point(s) + rng.normal(size=3) * lateral
    R = pin.exp3(rng.normal(size=3))
    return pin.SE3(R, incision.translation - R @ p)


TOOLS = {
    "straight": qpucm.StraightTool(0.1),
    "curved-16mm": qpucm.CurvedTool(0.016, 0.03),
    "curved-25mm": qpucm.CurvedTool(0.025, 0.05),
    # a non-planar tool: an arc of radius 20 mm that also rises out of its plane
    "spline": qpucm.SplineTool(
        [qpucm.CurvedTool(0.02, 0.04).point(s) + [0.0, 0.0, 5.0 * s**2] for s in np.linspace(0.0, 0.04, 15)]
    ),
}


@pytest.fixture(params=list(TOOLS), ids=list(TOOLS))
def tool(request: pytest.FixtureRequest) -> qpucm.Tool:
    return TOOLS[request.param]
