"""The paper's scenarios, by name.

Where the paper leaves a dimension out, the choice is written here and kept:

- every inside path starts with a straight insertion from ``O_r`` along ``r_y``;
- ``paper-rcm-helix``: 13 mm line, then a conical helix about ``r_y``, radius 0 -> 2 mm,
  4 turns, 3 mm pitch (depth 13 -> 25 mm);
- ``paper-ucm-murocs``: curved tool of radius 25 mm and arc 40 mm; 13 mm line, then the
  word "μRoCS" (cap height 2.5 mm) in the plane normal to ``r_y`` at 13 mm depth,
  joined by straight travel segments;
- the ``bench-*`` spirals: 13 mm line, then an Archimedean spiral of 3 turns to 2 mm in the
  plane normal to ``r_y``; the curved-tool one is rotated by 90 deg about the insertion
  axis ``r_y`` (the paper's "rotated about z"; its insertion axis is our ``r_y``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pinocchio as pin

from .errors import UnknownNameError
from .geometry import CurvedTool, StraightTool, Tool
from .paths import Helix, Line, Path, Spiral, concat, text
from .scenario import PaperFigures, Scenario, aligned_start

MM = 1e-3
INSERTION = 13 * MM
# The incision frame R_r: r_y (into the body) points down, world -z, so that a robot placed for a
# scenario stands upright above the incision.
_INCISION = pin.SE3(pin.exp3(np.array([-np.pi / 2, 0.0, 0.0])), np.zeros(3))


def _straight() -> Tool:
    return StraightTool(0.1)


def _insertion(depth: float = INSERTION) -> Path:
    return Line([0.0, 0.0, 0.0], [0.0, depth, 0.0])


def _spiral() -> Path:
    return concat(_insertion(), Spiral(radius=2 * MM, turns=3, start=[0.0, INSERTION, 0.0]))


def _table(metrics: tuple[str, str], rows: dict[float, tuple[float, ...]]) -> dict[float, dict[str, float]]:
    """Per-variant figures from rows of (median, mean, std) of two metrics."""
    keys = [f"{m}.{stat}" for m in metrics for stat in ("median", "mean", "std")]
    return {lam: dict(zip(keys, vals, strict=True)) for lam, vals in rows.items()}


def paper_outside() -> Scenario:
    tool = _straight()
    # tip 15 mm right of and 20 mm above the incision (r_y points into the body), tool tilted 10 deg
    rMe = pin.SE3(pin.exp3(np.array([0.0, 0.0, np.radians(10.0)])), np.zeros(3))
    rMe.translation = np.array([15 * MM, -20 * MM, 0.0]) - rMe.rotation @ tool.tip
    return Scenario(
        name="paper-outside",
        description="Outside phase: a straight tool aligns with and approaches the incision (Fig 12).",
        tool=tool,
        incision=_INCISION,
        path=_insertion(5 * MM),
        start=_INCISION * rMe,
        lam=1.0,
        gamma=1.0,
        duration=60.0,
        max_linear_speed=0.1,
        max_angular_speed=2.0,
        variants={"lam": (0.5, 1.0, 2.0), "gamma": (0.5, 1.0, 2.0)},
    )


def paper_rcm_helix() -> Scenario:
    tool = _straight()
    path = concat(
        _insertion(),
        Helix(radius=0.0, radius_end=2 * MM, pitch=3 * MM, turns=4, start=[0.0, INSERTION, 0.0]),
    )
    figures = _table(
        ("rcm_angle_deg", "pf_mm"),
        {
            0.1: (0.0, 0.007, 0.018, 0.022, 0.027, 0.023),
            1.0: (0.0, 0.001, 0.011, 0.022, 0.027, 0.02),
            10.0: (0.0, 0.0, 0.001, 0.022, 0.027, 0.016),
        },
    )
    return Scenario(
        name="paper-rcm-helix",
        description="RCM, straight tool: a 13 mm insertion then a conical helix, the tunnel (Table II).",
        tool=tool,
        incision=_INCISION,
        path=path,
        start=aligned_start(tool, _INCISION),
        mode="rcm",
        lam=1.0,
        v_tis=2 * MM,
        beta=-3.0,
        dt=0.01,
        duration=60.0,
        paper=PaperFigures("Table II (simulation)", "lam", figures),
        variants={"lam": (0.1, 1.0, 10.0)},
    )


def paper_ucm_murocs() -> Scenario:
    tool = CurvedTool(radius=25 * MM, arc_length=40 * MM)
    word = text("μRoCS", 2.5 * MM, start=[0.0, INSERTION, 0.0], normal="y", up="z")
    figures = _table(
        ("ucm_lateral_mm", "pf_mm"),
        {
            0.1: (1.254, 1.08, 0.328, 0.082, 0.089, 0.023),
            1.0: (1.22, 1.077, 0.3, 0.12, 0.133, 0.084),
            10.0: (1.175, 1.064, 0.289, 0.148, 0.16, 0.097),
        },
    )
    return Scenario(
        name="paper-ucm-murocs",
        description="UCM, curved tool: a line then the word μRoCS, d_min/d_max/d_cri 1/1.25/1.5 mm (Table III).",
        tool=tool,
        incision=_INCISION,
        path=concat(_insertion(), word),
        start=aligned_start(tool, _INCISION),
        mode="ucm",
        lam=1.0,
        v_tis=2 * MM,
        beta=-3.0,
        d_min=1.0 * MM,
        d_max=1.25 * MM,
        d_cri=1.5 * MM,
        dt=0.01,
        duration=200.0,
        paper=PaperFigures("Table III (simulation)", "lam", figures),
        variants={"lam": (0.1, 1.0, 10.0)},
    )


def bench_rcm_spiral() -> Scenario:
    tool = _straight()
    return Scenario(
        name="bench-rcm-spiral",
        description="RCM, straight tool, a 2 mm spiral, as in the experiment of section 7.2.",
        tool=tool,
        incision=_INCISION,
        path=_spiral(),
        start=aligned_start(tool, _INCISION),
        mode="rcm",
        lam=0.8,
        gamma=1.0,
        v_tis=4 * MM,
        beta=-8.0,
        dt=0.05,
        duration=60.0,
        paper=PaperFigures(
            "Section 7.2 (experiment)",
            values={
                "rcm_angle_deg.median": 0.035,
                "rcm_angle_deg.mean": 0.04,
                "rcm_angle_deg.std": 0.02,
                "pf_mm.median": 0.068,
                "pf_mm.mean": 0.08,
                "pf_mm.std": 0.05,
            },
        ),
    )


def bench_ucm_spiral_straight() -> Scenario:
    tool = _straight()
    return Scenario(
        name="bench-ucm-spiral-straight",
        description="UCM, straight tool, a 2 mm spiral, d 0.5/0.75/1 mm, as in section 7.3.",
        tool=tool,
        incision=_INCISION,
        path=_spiral(),
        start=aligned_start(tool, _INCISION),
        mode="ucm",
        lam=0.8,
        v_tis=2 * MM,
        beta=-4.0,
        d_min=0.5 * MM,
        d_max=0.75 * MM,
        d_cri=1.0 * MM,
        dt=0.05,
        duration=120.0,
        paper=PaperFigures(
            "Section 7.3 (experiment)",
            values={
                "ucm_lateral_mm.median": 0.73,
                "ucm_lateral_mm.mean": 0.67,
                "ucm_lateral_mm.std": 0.23,
                "pf_mm.median": 0.207,
                "pf_mm.mean": 0.208,
                "pf_mm.std": 0.12,
            },
        ),
    )


def bench_ucm_spiral_curved() -> Scenario:
    tool = CurvedTool(radius=16 * MM, arc_length=25 * MM)
    turn = pin.SE3(pin.exp3(np.array([0.0, np.pi / 2, 0.0])), np.zeros(3))
    return Scenario(
        name="bench-ucm-spiral-curved",
        description="UCM, curved tool of radius 16 mm, the same spiral turned about r_y, as in section 7.3.",
        tool=tool,
        incision=_INCISION,
        path=_spiral().transformed(turn),
        start=aligned_start(tool, _INCISION),
        mode="ucm",
        lam=0.5,
        v_tis=2 * MM,
        beta=-3.0,
        d_min=0.5 * MM,
        d_max=0.75 * MM,
        d_cri=1.0 * MM,
        dt=0.01,
        duration=120.0,
        paper=PaperFigures(
            "Section 7.3 (experiment)",
            values={
                "ucm_lateral_mm.median": 0.92,
                "ucm_lateral_mm.mean": 0.83,
                "ucm_lateral_mm.std": 0.28,
                "pf_mm.median": 0.24,
                "pf_mm.mean": 0.33,
                "pf_mm.std": 0.24,
            },
        ),
    )


_REGISTRY: dict[str, Callable[[], Scenario]] = {
    "paper-outside": paper_outside,
    "paper-rcm-helix": paper_rcm_helix,
    "paper-ucm-murocs": paper_ucm_murocs,
    "bench-rcm-spiral": bench_rcm_spiral,
    "bench-ucm-spiral-straight": bench_ucm_spiral_straight,
    "bench-ucm-spiral-curved": bench_ucm_spiral_curved,
}

DEFAULT = "paper-rcm-helix"


def names() -> list[str]:
    """The names of the built-in scenarios."""
    return list(_REGISTRY)


def load(name: str = DEFAULT, **overrides: Any) -> Scenario:
    """The scenario ``name`` with some fields overridden, e.g. ``load("paper-rcm-helix", lam=0.1)``."""
    if name not in _REGISTRY:
        raise UnknownNameError("name", name, names())
    return _REGISTRY[name]().replace(**overrides) if overrides else _REGISTRY[name]()
