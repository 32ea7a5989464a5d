"""Finite-difference cases of the tilt and depth rows (imported by ``test_jacobians.py``, which runs them).

The tilt row against the differences of ``c = k_t . r_y``, on every tool of ``conftest.TOOLS``. The depth
row against the differences of ``L - s`` on the straight and curved tools, and on every tool against the
projected point's motion along the tangent, ``-k_t . d p_t'/dt``: the rate of the true arc length. A
:class:`~qpucm.SplineTool`'s ``s`` is read from its arc-length table (linear between the dense samples),
whose slope is off the true arc length's by about 1e-4 (``test_tilt_depth.py`` bounds it), while its
points and tangents are the spline's own.
"""

from __future__ import annotations

import numpy as np
from conftest import INCISION, TOOLS, pose_near_incision
from fd_registry import fd_case, record, twist_differences

import qpucm

for _name, _tool in TOOLS.items():
    _tilt = qpucm.TiltLimitTask(_tool, INCISION, max_tilt=0.5)
    _depth = qpucm.DepthLimitTask(_tool, INCISION, max_depth=0.02)

    def _tilt_row(rng: np.random.Generator, t: qpucm.TiltLimitTask = _tilt, tool: qpucm.Tool = _tool):  # type: ignore[no-untyped-def]
        oMe = pose_near_incision(tool, rng)
        bounds = record(t, oMe).bounds
        assert bounds is not None
        return bounds.G, twist_differences(lambda M: np.array([t.cosine(M)]), oMe)

    def _depth_row(rng: np.random.Generator, t: qpucm.DepthLimitTask = _depth, tool: qpucm.Tool = _tool):  # type: ignore[no-untyped-def]
        oMe = pose_near_incision(tool, rng)
        bounds = record(t, oMe).bounds
        assert bounds is not None
        return bounds.G, twist_differences(lambda M: np.array([t.depth(M)]), oMe)

    def _arc_rate(rng: np.random.Generator, t: qpucm.DepthLimitTask = _depth, tool: qpucm.Tool = _tool):  # type: ignore[no-untyped-def]
        oMe = pose_near_incision(tool, rng)
        bounds = record(t, oMe).bounds
        assert bounds is not None
        k = t.geometry(oMe).proj.tangent
        return bounds.G, -(k @ twist_differences(lambda M: t.geometry(M).proj.point, oMe))[None, :]

    fd_case(qpucm.TiltLimitTask, f"tilt row, {_name}")(_tilt_row)
    if not isinstance(_tool, qpucm.SplineTool):
        fd_case(qpucm.DepthLimitTask, f"depth row, {_name}")(_depth_row)
    fd_case(qpucm.DepthLimitTask, f"depth row against the projection's motion, {_name}")(_arc_rate)
