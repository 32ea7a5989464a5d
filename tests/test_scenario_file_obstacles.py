"""Scenario files with anatomy: [[obstacle]] tables in mm and degrees, the tool's diameter, and
every bad obstacle as one line naming its field."""

from __future__ import annotations

import math
import pathlib

import numpy as np
import pinocchio as pin
import pytest

import qpucm
from qpucm import scenarios
from qpucm.obstacles import Box, Capsule, Cylinder, Mesh, Obstacle, Sphere, mesh_file
from qpucm.scenario_file import ScenarioFileError, load_file, load_file_with_run, loads

EXAMPLES = pathlib.Path(__file__).resolve().parents[1] / "examples"
MM, DEG = 1e-3, math.pi / 180

BASE = """\
name = "t"
[tool]
kind = "straight"
length_mm = 100
[[path]]
kind = "line"
end_mm = [0, 13, 0]
[[path]]
kind = "helix"
radius_mm = 0.0
radius_end_mm = 2.0
pitch_mm = 3.0
turns = 4
"""

TET_OBJ = "v 0 0 0\nv 10 0 0\nv 0 10 0\nv 0 0 10\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n"

SPHERE = '[[obstacle]]\nkind = "sphere"\nradius_mm = 3\ncenter_mm = [6, 18, 0]\n'
CAPSULE = '[[obstacle]]\nkind = "capsule"\nradius_mm = 1\na_mm = [-5, 30, 4]\nb_mm = [5, 30, 4]\n'
CYLINDER = '[[obstacle]]\nkind = "cylinder"\nradius_mm = 1.5\na_mm = [-8, 20, -4]\nb_mm = [-8, 26, -6]\n'
BOX = '[[obstacle]]\nkind = "box"\nsize_mm = [2, 3, 4]\ncenter_mm = [0, 35, 0]\nrpy_deg = [10, 20, 30]\n'
MESH = (
    '[[obstacle]]\nkind = "mesh"\nvertices_mm = [[0, 0, 0], [4, 0, 0], [0, 4, 0], [0, 0, 4], [1, 1, 1]]\n'
    "center_mm = [-6, 15, 2]\nrpy_deg = [0, 0, 45]\n"
)
FILE = '[[obstacle]]\nkind = "file"\nfile = "tet.obj"\nscale = 0.2\ncenter_mm = [5, 25, -5]\nrpy_deg = [0, 90, 0]\n'

# kind -> (its table, the same obstacle built in Python, in m and rad; the folder holds tet.obj)
KINDS = {
    "sphere": (SPHERE, lambda d: Sphere(3 * MM, [6 * MM, 18 * MM, 0], "sphere 0")),
    "capsule": (CAPSULE, lambda d: Capsule(1 * MM, [-5 * MM, 30 * MM, 4 * MM], [5 * MM, 30 * MM, 4 * MM], "capsule 0")),
    "cylinder": (
        CYLINDER,
        lambda d: Cylinder(1.5 * MM, np.array([-8, 20, -4]) * MM, np.array([-8, 26, -6]) * MM, "cylinder 0"),
    ),
    "box": (BOX, lambda d: Box(np.array([2, 3, 4]) * MM, [0, 35 * MM, 0], np.array([10, 20, 30]) * DEG, "box 0")),
    "mesh": (
        MESH,
        lambda d: Mesh(
            np.array([[0, 0, 0], [4, 0, 0], [0, 4, 0], [0, 0, 4], [1, 1, 1]]) * MM,
            np.array([-6, 15, 2]) * MM,
            [0, 0, 45 * DEG],
            "mesh 0",
        ),
    ),
    "file": (FILE, lambda d: mesh_file(d / "tet.obj", 0.2 * MM, np.array([5, 25, -5]) * MM, [0, 90 * DEG, 0])),
}


def probes(ob: Obstacle) -> np.ndarray:
    """Points about the obstacle: halfway from its centroid to its surface (inside), 1.5 times as far
    (outside), and at random about it."""
    surface = ob.surface(8)[0]
    c = surface.mean(axis=0)
    rng = np.random.default_rng(0)
    random = ob.placement.translation + rng.uniform(-1, 1, (20, 3)) * 2 * ob.bounding_radius
    return np.vstack((c + 0.5 * (surface - c), c + 1.5 * (surface - c), random))


def assert_same(got: Obstacle, want: Obstacle) -> None:
    assert type(got) is type(want) and got.name == want.name
    assert got.placement.isApprox(want.placement, 1e-12), (got.placement, want.placement)
    for attr in ("radius", "length", "size", "vertices"):
        if hasattr(want, attr):
            np.testing.assert_allclose(getattr(got, attr), getattr(want, attr), rtol=0, atol=1e-15)
    distances = [(got.signed_distance(p), want.signed_distance(p)) for p in probes(want)]
    np.testing.assert_allclose(*zip(*distances, strict=True), rtol=0, atol=1e-12)
    assert any(d < 0 for d, _ in distances) and any(d > 0 for d, _ in distances)


def write(tmp_path: pathlib.Path, text: str) -> pathlib.Path:
    (tmp_path / "tet.obj").write_text(TET_OBJ)
    file = tmp_path / "t.toml"
    file.write_text(text)
    return file


@pytest.mark.parametrize("kind", list(KINDS))
def test_each_kind_is_the_constructors_shape_in_metres(tmp_path: pathlib.Path, kind: str) -> None:
    table, build = KINDS[kind]
    sc = load_file(write(tmp_path, BASE + table))
    assert len(sc.obstacles) == 1
    want = build(tmp_path)
    assert_same(sc.obstacles[0], want)
    assert sc.stack is qpucm.CLEARANCE_STACK  # obstacles with the default stack: clearance above the path
    if kind == "file":
        assert want.name == "tet"  # the file's stem
        np.testing.assert_allclose(np.sort(np.abs(want.vertices).max(axis=0)), [2 * MM] * 3)  # 10 units * 0.2 mm


def test_all_kinds_in_order_with_names(tmp_path: pathlib.Path) -> None:
    text = BASE + "".join(table for table, _ in KINDS.values())
    text = text.replace('kind = "box"\n', 'kind = "box"\nname = "liver"\n')
    sc = load_file(write(tmp_path, text))
    assert [o.name for o in sc.obstacles] == ["sphere 0", "capsule 1", "cylinder 2", "liver", "mesh 4", "tet"]
    assert [type(o) for o in sc.obstacles] == [Sphere, Capsule, Cylinder, Box, Mesh, Mesh]


def test_no_obstacles_keeps_the_paper_stack() -> None:
    sc = loads(BASE)
    assert sc.obstacles == () and sc.stack is qpucm.PAPER_STACK and sc.tool_diameter is None
    assert loads("obstacle = []\n" + BASE).obstacles == ()


def test_tool_diameter() -> None:
    sc = loads(BASE.replace("length_mm = 100", "length_mm = 100\ndiameter_mm = 1.2"))
    assert sc.tool_diameter == pytest.approx((1.2e-3, 1.2e-3))
    text = BASE.replace("length_mm = 100", "length_mm = 100\nbase_diameter_mm = 3\ntip_diameter_mm = 0.8")
    sc = loads(text)
    assert sc.tool_diameter == pytest.approx((3e-3, 0.8e-3))
    assert sc.tool_body.diameters == pytest.approx((3e-3, 0.8e-3))
    curved = loads(
        BASE.replace('kind = "straight"\nlength_mm = 100', 'kind = "curved"\nradius_mm = 25\narc_length_mm = 40')
    )
    assert curved.tool_diameter is None  # the paper's 1 mm
    assert curved.tool_body.diameters == pytest.approx((1e-3, 1e-3))


@pytest.fixture
def anatomy_base(monkeypatch: pytest.MonkeyPatch) -> qpucm.Scenario:
    """A built-in scenario with two obstacles and a tool diameter, as ``base = "with-anatomy"``."""
    sc = scenarios.load("paper-rcm-helix").replace(
        obstacles=(Sphere(3 * MM, [6 * MM, 18 * MM, 0], "tumour"), Capsule(1 * MM, [-5e-3, 0.03, 0], [5e-3, 0.03, 0])),
        tool_diameter=(2e-3, 0.6e-3),
    )
    monkeypatch.setitem(scenarios._REGISTRY, "with-anatomy", lambda: sc)
    return sc


def test_base_obstacles_kept_replaced_or_removed(anatomy_base: qpucm.Scenario) -> None:
    kept = loads('base = "with-anatomy"\n[gains]\nlam = 2.0\n')
    assert kept.obstacles == anatomy_base.obstacles and kept.tool_diameter == anatomy_base.tool_diameter
    assert kept.stack is qpucm.CLEARANCE_STACK and kept.lam == 2.0

    replaced = loads('base = "with-anatomy"\n' + SPHERE.replace("[6, 18, 0]", "[-6, 18, 0]"))
    assert len(replaced.obstacles) == 1  # as a whole, not appended
    assert_same(replaced.obstacles[0], Sphere(3 * MM, [-6 * MM, 18 * MM, 0], "sphere 0"))
    assert replaced.tool_diameter == anatomy_base.tool_diameter and replaced.path is anatomy_base.path

    removed = loads('base = "with-anatomy"\nobstacle = []\n')
    assert removed.obstacles == () and removed.stack is qpucm.PAPER_STACK

    retooled = loads('base = "with-anatomy"\n[tool]\nkind = "straight"\nlength_mm = 100\n')
    assert retooled.tool_diameter is None  # [tool] replaces the base's tool, its diameter with it
    assert retooled.obstacles == anatomy_base.obstacles


def test_round_trip_through_the_python_api(tmp_path: pathlib.Path) -> None:
    sc = load_file(write(tmp_path, BASE + SPHERE + CAPSULE))
    again = sc.replace(name="again")
    assert again.obstacles == sc.obstacles and again.stack is qpucm.CLEARANCE_STACK


MANY = "".join(
    f'[[obstacle]]\nkind = "sphere"\nradius_mm = 0.5\ncenter_mm = [{x}, {y}, 30]\n'
    for x in range(16)
    for y in range(16)
)


def tool(keys: str, obstacles: str = "") -> str:
    """BASE with ``keys`` in its [tool] table, then ``obstacles``."""
    return BASE.replace("length_mm = 100", "length_mm = 100\n" + keys) + obstacles


# (id, obstacle tables (after BASE) or a whole file, field, fragments of the message after the field)
BAD = [
    ("radius-zero", SPHERE.replace("radius_mm = 3", "radius_mm = 0"), "obstacle[0].radius_mm", ["a number > 0"]),
    ("radius-nan", SPHERE.replace("radius_mm = 3", "radius_mm = nan"), "obstacle[0].radius_mm", ["a number"]),
    ("radius-inf", CAPSULE.replace("radius_mm = 1", "radius_mm = inf"), "obstacle[0].radius_mm", ["a number"]),
    ("radius-huge", SPHERE.replace("radius_mm = 3", "radius_mm = 1e6"), "obstacle[0].radius_mm", ["10000] mm"]),
    ("radius-in-m", SPHERE.replace("radius_mm = 3", "radius_mm = 0.003"), "obstacle[0].radius_mm", ["that is 3 mm"]),
    ("radius-string", CYLINDER.replace("radius_mm = 1.5", 'radius_mm = "1.5"'), "obstacle[0].radius_mm", ["number"]),
    ("center-far", SPHERE.replace("[6, 18, 0]", "[6, 1e5, 0]"), "obstacle[0].center_mm", ["within 10000 mm of O_r"]),
    ("center-short", SPHERE.replace("[6, 18, 0]", "[6, 18]"), "obstacle[0].center_mm", ["an array of 3 numbers"]),
    ("center-missing", SPHERE.replace("center_mm = [6, 18, 0]\n", ""), "obstacle[0].center_mm", ["required"]),
    ("unknown-key", SPHERE.replace("center_mm", "centre_mm"), "obstacle[0].centre_mm", ["sphere [[obstacle]]"]),
    ("key-of-other-kind", SPHERE + "a_mm = [0, 1, 0]\n", "obstacle[0].a_mm", ["radius_mm, center_mm"]),
    ("unknown-kind", SPHERE.replace('"sphere"', '"torus"'), "obstacle[0].kind", ["'sphere', 'capsule'", "'file'"]),
    ("missing-kind", SPHERE.replace('kind = "sphere"\n', ""), "obstacle[0].kind", ["required"]),
    ("empty-name", SPHERE + 'name = " "\n', "obstacle[0].name", ["a non-empty name"]),
    ("capsule-a-is-b", CAPSULE.replace("[5, 30, 4]", "[-5, 30, 4]"), "obstacle[0].b_mm", ["distinct from a_mm"]),
    ("capsule-b-far", CAPSULE.replace("[5, 30, 4]", "[5, 30, 4e9]"), "obstacle[0].b_mm", ["within 10000 mm"]),
    ("box-side-zero", BOX.replace("[2, 3, 4]", "[2, 0, 4]"), "obstacle[0].size_mm", ["3 side lengths in [0.01"]),
    ("box-sides-two", BOX.replace("[2, 3, 4]", "[2, 3]"), "obstacle[0].size_mm", ["an array of 3 numbers"]),
    ("box-rpy", BOX.replace("[10, 20, 30]", "[10, 20]"), "obstacle[0].rpy_deg", ["an array of 3 numbers"]),
    (
        "mesh-3-points",
        MESH.replace("[0, 0, 4], [1, 1, 1]", "[0, 0, 4]").replace("[0, 4, 0], ", ""),
        "obstacle[0].vertices_mm",
        ["4 to 10^6 points"],
    ),  # fmt: skip
    (
        "mesh-flat",
        MESH.replace("[0, 0, 4], [1, 1, 1]", "[4, 4, 0], [1, 2, 0]"),
        "obstacle[0].vertices_mm",
        ["spanning a volume"],
    ),
    ("mesh-far", MESH.replace("[1, 1, 1]", "[1, 1, 2e4]"), "obstacle[0].vertices_mm", ["within 10000 mm"]),
    ("mesh-bad-point", MESH.replace("[1, 1, 1]", "[1, 1]"), "obstacle[0].vertices_mm", ["3 numbers each"]),
    ("file-missing", FILE.replace("tet.obj", "nowhere.stl"), "obstacle[0].file", ["an existing mesh file", "nowhere"]),
    ("file-folder", FILE.replace("tet.obj", "."), "obstacle[0].file", ["an existing mesh file"]),
    ("file-not-a-mesh", FILE.replace("tet.obj", "notes.stl"), "obstacle[0].file", ["coal can read", "notes.stl: "]),
    ("file-too-large", FILE.replace("tet.obj", "huge.stl"), "obstacle[0].file", ["at most 64 MiB", "huge.stl is"]),
    (
        "file-flat",
        FILE.replace("tet.obj", "flat.obj"),
        "obstacle[0].file",
        ["a mesh of 4 to 10^6 vertices", "scale = 0.2 mm", "flat.obj: shape (3, 3)"],
    ),
    ("file-scale-zero", FILE.replace("scale = 0.2", "scale = 0"), "obstacle[0].scale", ["a number > 0"]),
    (
        "file-scale-huge",
        FILE.replace("scale = 0.2", "scale = 1e5"),
        "obstacle[0].file",
        ["within 10 m", "scale = 100000 mm"],
    ),
    ("file-not-string", FILE.replace('"tet.obj"', "3"), "obstacle[0].file", ["a string"]),
    (
        "contains-incision",
        SPHERE + SPHERE.replace("[6, 18, 0]", "[0, 1, 0]"),
        "obstacle[1]",
        ["leaves the incision point O_r free", "Sphere(name='sphere 1')"],
    ),
    (
        "tool-inside-at-start",
        CAPSULE + BOX.replace("[0, 35, 0]", "[0, -30, 0]"),
        "obstacle[1]",
        ["clear of the tool at start", "mm inside it", "Box(name='box 1')"],
    ),
    ("too-many", MANY + SPHERE.replace("radius_mm = 3", "radius_mm = -1"), "obstacle", ["at most 256", "257 tables"]),
    ("not-an-array", "[obstacle]\nkind = 'sphere'\n", "obstacle", ["[[obstacle]] tables (an array of tables)"]),
    ("array-of-numbers", "obstacle = [1, 2]\n" + BASE, "obstacle", ["[[obstacle]] tables"]),
    ("diameter-zero", tool("diameter_mm = 0"), "tool.diameter_mm", ["a number > 0"]),
    ("diameter-in-m", tool("diameter_mm = 0.0024"), "tool.diameter_mm", ["[0.05, 50] mm", "that is 2.4 mm"]),
    ("diameter-huge", tool("diameter_mm = 60"), "tool.diameter_mm", ["a tool diameter in [0.05, 50] mm"]),
    ("diameter-and-tip", tool("diameter_mm = 1\ntip_diameter_mm = 1"), "tool.tip_diameter_mm", ["either diameter_mm"]),
    ("base-without-tip", tool("base_diameter_mm = 2"), "tool.tip_diameter_mm", ["required"]),
    ("diameter-typo", tool("diametre_mm = 2"), "tool.diametre_mm", ["diameter_mm, base_diameter_mm, tip_diameter_mm"]),
    # a thicker tool than the obstacle allows: the tool's body penetrates it at start
    ("diameter-penetrates", tool("diameter_mm = 40", CAPSULE.replace("30, 4]", "-20, 15]")), "obstacle[0]", ["start"]),
]


@pytest.mark.parametrize(("case", "text", "field", "fragments"), BAD, ids=[b[0] for b in BAD])
def test_bad_obstacles(tmp_path: pathlib.Path, case: str, text: str, field: str, fragments: list[str]) -> None:
    (tmp_path / "tet.obj").write_text(TET_OBJ)
    (tmp_path / "flat.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    (tmp_path / "notes.stl").write_text("not a mesh\n")
    with open(tmp_path / "huge.stl", "wb") as f:  # sparse: no 64 MiB written, and never read
        f.truncate(64 * 2**20 + 1)
    text = text if "[tool]" in text else BASE + text
    file = tmp_path / "bad.toml"
    file.write_text(text)
    with pytest.raises(ScenarioFileError) as info:
        load_file(file)
    err, message = info.value, str(info.value)
    assert "\n" not in message
    assert message.startswith(f"{file}: {field}: expected "), message
    assert ", got " in message
    for fragment in fragments:
        assert fragment in message, (fragment, message)
    assert err.field == field and err.file == str(file)


def test_too_many_obstacles_are_refused_before_any_is_built(monkeypatch: pytest.MonkeyPatch) -> None:
    built = []
    original = Sphere.__init__

    def counting(self: Sphere, *args: object, **kwargs: object) -> None:
        built.append(1)
        original(self, *args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(Sphere, "__init__", counting)
    with pytest.raises(ScenarioFileError, match=r"obstacle: expected at most 256 \[\[obstacle\]\] tables"):
        loads(BASE + MANY + SPHERE)
    assert built == []
    assert len(loads(BASE + MANY).obstacles) == 256 and len(built) == 256


def test_mesh_vertex_budget(tmp_path: pathlib.Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """More than MAX_VERTICES (10^6; made 4 here) vertices: inline, counted before they are read, and in a file."""
    import qpucm.obstacles.shapes
    import qpucm.scenario_file

    monkeypatch.setattr(qpucm.scenario_file, "MAX_VERTICES", 4)
    inline = r"obstacle\[0\]\.vertices_mm: expected at most 4 vertices, got '6 points'$"
    with pytest.raises(ScenarioFileError, match=inline):
        loads(BASE + MESH.replace("[1, 1, 1]", "[1, 1, 1], [1, 1, 1e400]"))  # 6 points, one not even finite
    (tmp_path / "organ.stl").write_text((EXAMPLES / "meshes" / "organ.stl").read_text())
    text = BASE + '[[obstacle]]\nkind = "file"\nfile = "organ.stl"\ncenter_mm = [0, 30, 0]\n'
    monkeypatch.setattr(qpucm.obstacles.shapes, "MAX_VERTICES", 11)  # organ.stl has 12
    in_file = r"obstacle\[0\]\.file: expected a mesh of 4 to 11 vertices .*got 'organ.stl: shape \(12, 3\)'"
    with pytest.raises(ScenarioFileError, match=in_file):
        load_file(write(tmp_path, text))
    monkeypatch.setattr(qpucm.obstacles.shapes, "MAX_VERTICES", 12)
    assert len(load_file(write(tmp_path, text)).obstacles[0].vertices) == 12


def test_anatomy_example_loads_with_its_mesh() -> None:
    sc, run = load_file_with_run(EXAMPLES / "anatomy.toml")
    assert run.backend == "hqp" and run.robot is None
    assert sc.name == "anatomy" and sc.description and sc.stack is qpucm.CLEARANCE_STACK
    assert sc.tool_diameter == pytest.approx((2.4e-3, 0.5e-3))
    kinds = {o.name: type(o) for o in sc.obstacles}
    assert kinds == {"tumour": Sphere, "vessel": Capsule, "organ": Mesh}
    organ = next(o for o in sc.obstacles if o.name == "organ")
    want = mesh_file(EXAMPLES / "meshes" / "organ.stl", 1e-3, organ.placement.translation, [0, 0, 30 * DEG], "organ")
    assert_same(organ, want)
    assert len(organ.vertices) == 12 and 3e-3 < organ.bounding_radius < 5e-3  # an icosahedron in mm, not m
    assert sc.d_safety == pytest.approx(0.5e-3) and sc.d_influence == pytest.approx(5e-3)
    for ob in sc.obstacles:  # near the path (within d_influence of it somewhere), not on it
        d = [ob.signed_distance(sc.path.point(s)) for s in np.linspace(0, sc.path.length, 200)]
        assert 0.5e-3 < min(d) < 5e-3, (ob.name, min(d))


def test_readme_obstacle_block() -> None:
    """The README's [[obstacle]] example: three obstacles, the file found next to the README."""
    blocks = [b.split("```")[0] for b in (EXAMPLES / "README.md").read_text().split("```toml\n")[1:]]
    (block,) = [b for b in blocks if "[[obstacle]]" in b]
    sc = loads(block, source=str(EXAMPLES / "README.md"))
    assert [o.name for o in sc.obstacles] == ["tumour", "vessel", "organ"]
    assert sc.stack is qpucm.CLEARANCE_STACK and sc.paper is None


def test_anatomy_example_runs_briefly() -> None:
    sc = load_file(EXAMPLES / "anatomy.toml")
    result = qpucm.simulate(sc.replace(duration=1.0), backend="hqp")
    assert result.metrics["clearance_mm"]["min"] >= 0.499
    assert result.metrics["collision_steps"] == 0


def test_placement_is_in_the_incision_frame() -> None:
    """Obstacles are in R_r, whatever the incision's pose in the world."""
    moved = BASE + "[incision]\nposition_mm = [10, 20, 30]\nrpy_deg = [-90, 0, 45]\n" + SPHERE
    sc = loads(moved)
    assert_same(sc.obstacles[0], Sphere(3 * MM, [6 * MM, 18 * MM, 0], "sphere 0"))
    incision = pin.SE3(pin.rpy.rpyToMatrix(-math.pi / 2, 0, math.pi / 4), np.array([0.01, 0.02, 0.03]))
    assert sc.incision.isApprox(incision)
