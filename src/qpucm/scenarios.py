"""The paper's scenarios, by name.

Where the paper leaves a dimension out, the choice is written here and kept:

- the ``paper-*`` inside paths start with a straight insertion of 13 mm from ``O_r`` along ``r_y``;
- ``paper-rcm-helix``: 13 mm line, then a conical helix about ``r_y``, radius 0 -> 2 mm,
  4 turns, 3 mm pitch (depth 13 -> 25 mm);
- ``paper-ucm-murocs``: curved tool of radius 25 mm and arc 40 mm; 13 mm line, then the
  word "μRoCS" (cap height 2.5 mm) in the plane normal to ``r_y`` at 13 mm depth,
  joined by straight travel segments;
- the ``bench-*`` spirals (sec. 7.2-7.3, run on the SpaceFAB hexapod): an Archimedean spiral of
  3 turns to 2 mm in the plane normal to ``r_y``. Their geometry is chosen so that the hexapod
  (``robot="hexapod"``: +-25 / +-50 / +-6.35 mm and +-5 deg about the platform centre, which is
  R_e; the tool's axis ``e_y`` is the platform's y) does them within its travel, with the paper's gains:

  - straight tool (``bench-rcm-spiral``, ``bench-ucm-spiral-straight``; 100 mm long): the spiral
    lies :data:`BENCH_DEPTH` = 40 mm below the incision, after a straight 40 mm insertion along
    ``r_y``; the start pose has the tip 2 mm before ``O_r`` (as the ``paper-*`` ones). A lateral
    tip motion r at depth h turns the tool by about atan(r / h): 2.9 deg for the 2 mm spiral (at
    13 mm, the ``paper-*`` depth: 8.7 deg; the +-5 deg travel needs h > 23 mm). The platform
    centre, 60 mm above the incision, moves sideways by about 60 mm * r / h = 3 mm (of +-6.35 mm on
    the platform's z, +-25 on its x); the insertion runs along the tool's axis, the platform's y,
    and takes 42 of its +-50 mm. Along the spiral at 4 mm/s the tool turns at up to 4 / 40 = 0.1
    rad/s, the model's rotation velocity limit: at 35 mm that limit binds (``projection`` scales
    its command down, ``hqp`` rolls the tool about its own axis to the end of its travel); at 30 mm
    the tilt takes 78 % of the travel and the sideways motion 75 % of the z travel;
  - curved tool (``bench-ucm-spiral-curved``, radius 16 mm as in sec. 7, arc 25 mm): the start
    pose has the tip at ``O_r`` with the tool's tangent there along ``r_y``, so the run is inside
    from its first step (an approach slides a curved tool along its circle partly by turning it:
    2.4 deg of the 5). A curved tool inserted along a straight line must turn by asin(h / 2 r_Ct),
    24 deg at 13 mm; so the insertion is the tip's path while the tool slides
    :data:`BENCH_CURVED_INSERTION` = 17 mm of its arc through ``O_r`` by a pure translation (a
    circle of the tool's radius, see :func:`_sliding_insertion`). The incision then cuts the tool
    8 mm of arc from its base O_e and the tip is 16.2 mm from ``O_r`` (14 mm deep, 8.2 mm aside):
    the lever the spiral's lateral motion turns the tool with, besides the slack d_cri leaves in
    the hole. 20 mm (a longer lever) turned the tool to its travel under the camera's noise with
    the ``projection`` backend; 17 and 18 mm kept every joint within 80 % of its travel. The
    spiral, in the plane normal to ``r_y`` centred at the insertion's end, is turned by 90 deg about
    its axis (the paper's "rotated about z"; its insertion axis is our ``r_y``). The platform moves
    by the slide's chord, 14 / 8 mm on its x / y. The tool's plane is turned by
    :data:`BENCH_CURVED_AZIMUTH` = 135 deg about ``r_y`` (with the spiral): the whole scene, the
    robot's base with it, turns about ``r_y``, so the run is the same at any azimuth; at 135 deg the
    replay's camera (it looks from ``-r_y + 0.6 (r_x + r_z)``) sees the slide side-on.

The anatomy scenarios (obstacles, the ``clearance`` task; UCM, the paper's case for a curved tool, with
section 7.3's d_min/d_max/d_cri 0.5/0.75/1 mm):

- ``fig3-behind-obstacle`` (Fig. 3's right zoom: a curved tool goes around anatomy a straight tool
  would hit): an "organ", a sphere of :data:`FIG3_ORGAN` = 1.5 mm radius centred on ``r_y`` 10 mm deep
  (its top 8.5 mm below ``O_r``), and behind it a spiral of 1 mm radius, 2 turns, in the plane normal to
  ``r_y`` centred :data:`FIG3_DEPTH` = 20 mm deep on ``r_y``. Seen from ``O_r`` the organ, inflated by
  d_safety and the straight tool's radius there (0.35 mm), covers a cone of half-angle 13.6 deg
  (2.35 / 10 mm); the spiral lies within 2.9 deg of ``r_y``, and every straight line from a point of
  the hole (within d_cri of ``O_r``) to it passes 1 mm or less from ``r_y`` at the organ's depth,
  inside the inflated organ. The curved tool is section 7's (radius :data:`FIG3_RADIUS` = 16 mm, arc
  :data:`FIG3_ARC` = 25 mm, as in ``bench-ucm-spiral-curved``; the paper's 1 mm body). It starts with
  its tip at ``O_r`` and its circle through ``O_r`` and the spiral's centre, bulging away from the
  organ: the circle's centre is (12.5, 10) mm in the r_x-r_y plane, the tool enters 38.7 deg off
  ``r_y``, and the arc from ``O_r`` to the spiral (21.6 mm) passes 3.5 mm beside the organ's centre
  (2 mm from its surface: 1.5 mm of clearance for the tool's 0.5 mm radius). Its insertion is the tip's
  path while the tool turns about its centre of curvature (:func:`_turning_insertion`: every point of
  the body moves along the circle, which keeps passing through ``O_r``), then the spiral. The circle
  rises 6 mm above the skin over 28.7 mm of arc: the whole tool (25 mm) is above it at the start and
  3.4 mm of it at the spiral. A circle entering at more than 45 deg off ``r_y`` has less arc above the
  skin than below it to the spiral, so a tool long enough to reach the spiral would start partly under
  the skin; and a smaller gap to the organ (of 2 mm radius: 1 mm of clearance) left too little room for
  the ``projection`` backend's soft repulsion, which collided. The straight variant
  (:func:`fig3_behind_obstacle` with ``tool="straight"``, named ``fig3-behind-obstacle-straight``; as a
  scenario file: ``base = "fig3-behind-obstacle"`` and a ``[tool]`` of kind "straight", 100 mm) is the
  same scene with the 100 mm straight tool (2.4 -> 0.5 mm) starting 2 mm before ``O_r`` along ``r_y``.
  It is not in the registry, whose scenarios all reach the end of their path: on ``hqp`` the damper
  stops it at d_safety from the organ, on the insertion, and the run stalls.
- ``ucm-vessel``: ``bench-ucm-spiral-curved`` with a "vessel", a capsule of 1 mm radius and 16 mm, in
  the spiral's plane, parallel to it and 4.25 mm from its centre, beyond the spiral's last turn (which
  ends 2 mm out, toward it): the path keeps 1.25 mm from its surface, 0.75 mm of clearance for the
  tool's 0.5 mm radius, 0.25 mm more than d_safety; within d_influence, so the damper acts.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, Literal

import numpy as np
import pinocchio as pin

from .errors import InvalidArgumentError, UnknownNameError
from .geometry import CurvedTool, StraightTool, Tool
from .obstacles import Capsule, Sphere
from .paths import Helix, Line, Path, Spiral, concat, text
from .scenario import PaperFigures, Scenario, aligned_start

MM = 1e-3
INSERTION = 13 * MM
#: Depth of the straight-tool ``bench-*`` spirals below the incision [m] (see the module docstring).
BENCH_DEPTH = 40 * MM
#: Arc length of the curved tool slid through the incision in ``bench-ucm-spiral-curved`` [m].
BENCH_CURVED_INSERTION = 17 * MM
#: Azimuth of the curved tool's plane about ``r_y`` in ``bench-ucm-spiral-curved`` [rad]: presentation only.
BENCH_CURVED_AZIMUTH = np.radians(135.0)
#: The ``bench-*`` spiral: its radius [m] and turns (sec. 7.3: "its maximum radius reaches 2mm").
SPIRAL_RADIUS, SPIRAL_TURNS = 2 * MM, 3
#: ``fig3-behind-obstacle``: the curved tool's radius and arc length [m] (see the module docstring).
FIG3_RADIUS, FIG3_ARC = 16 * MM, 25 * MM
#: ``fig3-behind-obstacle``: the organ, a sphere on ``r_y``: its radius and its centre's depth [m].
FIG3_ORGAN = (1.5 * MM, 10 * MM)
#: ``fig3-behind-obstacle``: the depth of the hidden spiral's centre on ``r_y`` [m], its radius [m] and turns.
FIG3_DEPTH, FIG3_SPIRAL, FIG3_TURNS = 20 * MM, 1 * MM, 2
#: The tools of :func:`fig3_behind_obstacle`.
FIG3_TOOLS = ("curved", "straight")
#: ``ucm-vessel``: the vessel's radius, its axis' distance from the spiral's centre and its length [m].
VESSEL_RADIUS, VESSEL_OFFSET, VESSEL_LENGTH = 1 * MM, 4.25 * MM, 16 * MM
#: The section 7.3 UCM radii d_min, d_max, d_cri [m] of the bench and anatomy scenarios.
_UCM_BENCH = {"d_min": 0.5 * MM, "d_max": 0.75 * MM, "d_cri": 1.0 * MM}
# The incision frame R_r: r_y (into the body) points down, world -z, so that a robot placed for a
# scenario stands upright above the incision.
_INCISION = pin.SE3(pin.exp3(np.array([-np.pi / 2, 0.0, 0.0])), np.zeros(3))


def _straight() -> Tool:
    return StraightTool(0.1)


def _insertion(depth: float = INSERTION) -> Path:
    return Line([0.0, 0.0, 0.0], [0.0, depth, 0.0])


def _spiral(depth: float = BENCH_DEPTH) -> Path:
    """A straight insertion along ``r_y`` to ``depth`` [m], then the spiral in the plane normal to ``r_y``."""
    return concat(_insertion(depth), Spiral(radius=SPIRAL_RADIUS, turns=SPIRAL_TURNS, start=[0.0, depth, 0.0]))


def _sliding_insertion(tool: Tool, rMe: pin.SE3, arc: float, ds: float = 5e-5) -> Path:
    """The tip's path, in R_r [m], while ``tool`` (at ``rMe``, its pose in R_r, tip at ``O_r``) slides
    ``arc`` [m] of its centre line through ``O_r`` by a pure translation.

    The point of the centre line at ``O_r`` goes from the tip (arc length ``L``) to ``L - arc``, so
    the tip is at ``O_r + rRe (p(L) - p(L - u))`` after a slide of ``u``: no rotation, and ``O_r``
    stays on the centre line. For a curved tool it is a circle of the tool's radius; for a straight
    one, the straight insertion along the tool. Vertices are at most ``ds`` [m] apart.
    """
    L = tool.length
    if not 0.0 < arc < L:
        raise InvalidArgumentError("arc", f"a length in (0, tool.length = {L}) [m]", arc)
    u = np.linspace(0.0, arc, int(np.ceil(arc / ds)) + 1)
    R = rMe.rotation
    origin = rMe.act(tool.tip)
    points = [origin + R @ (tool.tip - tool.point(L - x)) for x in u]
    tangents = [R @ tool.project(tool.point(L - x)).tangent for x in u]
    return Path(points, tangents)


def _turning_insertion(tool: CurvedTool, rMe: pin.SE3, arc: float, ds: float = 5e-5) -> Path:
    """The tip's path, in R_r [m], while the curved ``tool`` (at ``rMe``, its pose in R_r) turns about its
    centre of curvature by ``arc`` [m] of its circle, tip first.

    Every point of the tool moves along the tool's own circle, so a body that passes through ``O_r``
    keeps passing through it (follow the leader): the tip's path is the circle continued beyond the
    tip. Vertices are at most ``ds`` [m] apart.
    """
    L, r = tool.length, tool.radius
    if not 0.0 < arc < 2.0 * math.pi * r - L:
        raise InvalidArgumentError("arc", f"a length in (0, 2 pi radius - length = {2 * math.pi * r - L}) [m]", arc)
    u = np.linspace(0.0, arc, int(np.ceil(arc / ds)) + 1)
    R = rMe.rotation
    points = [rMe.act(tool.point(L + x)) for x in u]
    tangents = [R @ np.array([math.sin((L + x) / r), math.cos((L + x) / r), 0.0]) for x in u]
    return Path(points, tangents)


def _through(tool: CurvedTool, depth: float) -> pin.SE3:
    """The pose in R_r of the curved ``tool`` with its tip at ``O_r`` and its circle, in the r_x-r_y plane,
    through ``O_r`` and the point ``depth`` [m] down ``r_y``, bulging toward ``-r_x``; the tip heads
    into the body."""
    r = tool.radius
    if not 0.0 < depth < 2.0 * r:
        raise InvalidArgumentError("depth", f"a depth in (0, 2 radius = {2 * r}) [m]", depth)
    cx = math.sqrt(r * r - depth * depth / 4.0)
    k_r = np.array([-depth / 2.0, cx, 0.0]) / r  # the tangent at O_r, into the body
    n_r = np.array([cx, depth / 2.0, 0.0]) / r  # toward the circle's centre
    a = tool.length / r
    k_e = np.array([math.sin(a), math.cos(a), 0.0])  # the tip's tangent and normal, in R_e
    n_e = (tool.centre - tool.tip) / r
    F_r = np.column_stack([k_r, n_r, np.cross(k_r, n_r)])
    F_e = np.column_stack([k_e, n_e, np.cross(k_e, n_e)])
    R = F_r @ F_e.T
    return pin.SE3(R, -R @ tool.tip)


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
        description="RCM, straight tool, a 2 mm spiral 40 mm deep, as in the experiment of section 7.2.",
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
        description="UCM, straight tool, a 2 mm spiral 40 mm deep, d 0.5/0.75/1 mm, as in section 7.3.",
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


def _bench_curved() -> tuple[CurvedTool, pin.SE3, Path, pin.SE3]:
    """``bench-ucm-spiral-curved``'s tool, its start pose in R_r, its insertion and the spiral's frame in R_r."""
    tool = CurvedTool(radius=16 * MM, arc_length=25 * MM)
    # the tip at O_r, its tangent along r_y; the tool's plane turned by the azimuth about r_y
    azimuth = pin.SE3(pin.exp3(np.array([0.0, BENCH_CURVED_AZIMUTH, 0.0])), np.zeros(3))
    rMe = azimuth * _INCISION.inverse() * aligned_start(tool, _INCISION, offset=0.0)
    insertion = _sliding_insertion(tool, rMe, BENCH_CURVED_INSERTION)
    # the spiral about r_y through the insertion's end, turned by 90 deg about that axis (relative to the tool's plane)
    turn = pin.SE3(pin.exp3(np.array([0.0, BENCH_CURVED_AZIMUTH + np.pi / 2, 0.0])), insertion.end)
    return tool, rMe, insertion, turn


def bench_ucm_spiral_curved() -> Scenario:
    tool, rMe, insertion, turn = _bench_curved()
    spiral = Spiral(radius=SPIRAL_RADIUS, turns=SPIRAL_TURNS).transformed(turn)
    return Scenario(
        name="bench-ucm-spiral-curved",
        description="UCM, curved tool of radius 16 mm slid 17 mm in, the same spiral turned about r_y (section 7.3).",
        tool=tool,
        incision=_INCISION,
        path=concat(insertion, spiral),
        start=_INCISION * rMe,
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


def fig3_behind_obstacle(tool: Literal["curved", "straight"] = "curved") -> Scenario:
    """``fig3-behind-obstacle``: a spiral hidden behind an organ, reached by a curved tool around it (Fig. 3).

    ``tool="straight"``: the same scene with the 100 mm straight tool (``fig3-behind-obstacle-straight``),
    which cannot reach the spiral without crossing the organ. See the module docstring.
    """
    if tool not in FIG3_TOOLS:
        raise InvalidArgumentError("tool", "one of " + ", ".join(FIG3_TOOLS), tool)
    curved = CurvedTool(radius=FIG3_RADIUS, arc_length=FIG3_ARC)
    rMe = _through(curved, FIG3_DEPTH)
    arc = 2.0 * FIG3_RADIUS * math.asin(FIG3_DEPTH / (2.0 * FIG3_RADIUS))  # O_r to the spiral's centre
    insertion = _turning_insertion(curved, rMe, arc)
    path = concat(insertion, Spiral(radius=FIG3_SPIRAL, turns=FIG3_TURNS, start=insertion.end))
    radius, depth = FIG3_ORGAN
    organ = Sphere(radius, (0.0, depth, 0.0), name="organ")
    common = {
        "incision": _INCISION,
        "path": path,
        "mode": "ucm",
        "lam": 0.5,
        "v_tis": 2 * MM,
        "beta": -3.0,
        "dt": 0.01,
        "duration": 60.0,
        "obstacles": (organ,),
        **_UCM_BENCH,
    }
    if tool == "straight":
        straight = _straight()
        return Scenario(
            name="fig3-behind-obstacle-straight",
            description="UCM, straight tool: the spiral behind the organ is out of its reach (Fig. 3).",
            tool=straight,
            start=aligned_start(straight, _INCISION),
            **common,
        )
    return Scenario(
        name="fig3-behind-obstacle",
        description="UCM, curved tool of radius 16 mm: around a 3 mm organ to a spiral behind it (Fig. 3).",
        tool=curved,
        start=_INCISION * rMe,
        paper=PaperFigures("Fig. 3 (a drawing: the comparison, no figures)"),
        **common,
    )


def ucm_vessel() -> Scenario:
    base = bench_ucm_spiral_curved()
    # in the spiral's frame its last turn ends SPIRAL_RADIUS out along z: the vessel runs along x beyond it
    turn = _bench_curved()[3]
    half = VESSEL_LENGTH / 2.0
    a, b = turn.act(np.array([-half, 0.0, VESSEL_OFFSET])), turn.act(np.array([half, 0.0, VESSEL_OFFSET]))
    return base.replace(
        name="ucm-vessel",
        description="UCM, the curved tool's spiral of bench-ucm-spiral-curved beside a 2 mm vessel (1.25 mm away).",
        obstacles=(Capsule(VESSEL_RADIUS, a, b, name="vessel"),),
        paper=None,
    )


_REGISTRY: dict[str, Callable[[], Scenario]] = {
    "paper-outside": paper_outside,
    "paper-rcm-helix": paper_rcm_helix,
    "paper-ucm-murocs": paper_ucm_murocs,
    "bench-rcm-spiral": bench_rcm_spiral,
    "bench-ucm-spiral-straight": bench_ucm_spiral_straight,
    "bench-ucm-spiral-curved": bench_ucm_spiral_curved,
    "fig3-behind-obstacle": fig3_behind_obstacle,
    "ucm-vessel": ucm_vessel,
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
