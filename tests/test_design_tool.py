"""Tool design (qpucm.reach.design): the designed tool against a brute-force grid of 25, within the
budget; the same spec (and seed) giving the same tools; resumption; the Pareto front; the insertion
bound; a spline family; ``qpucm design-tool``'s outputs; bad specs refused before any work, naming
their field."""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import pathlib

import numpy as np
import pytest

from qpucm import CurvedTool, SplineTool
from qpucm.cli import main
from qpucm.errors import InvalidArgumentError
from qpucm.reach import (
    CurvedFamily,
    DesignSpec,
    SplineFamily,
    ToolEvaluation,
    design_tool,
    evaluate_tools,
    loads_design,
    pareto_front,
)
from qpucm.scenario_file import ScenarioFileError

MM = 1e-3

# A small Fig. 3: under UCM (d_cri 1 mm), a 1.5 mm "organ" 6 mm deep on r_y in front of a 6 x 6 mm patch
# 12 mm deep (4 x 4 cells); no straight line from the incision to a cell clears the organ by the tool's
# radius and d_safety, so a tool reaches a cell only by sliding around it. Short fast runs (10 mm/s,
# dt 0.02 s, 1 s to stall): each cell's run takes about 0.1 s.
SETUP = """
mode = "ucm"
[tool]
kind = "curved"
radius_mm = 16
arc_length_mm = 20
diameter_mm = 1.0
[incision]
rpy_deg = [-90, 0, 0]
[gains]
dt = 0.02
stall_time = 1.0
d_min_mm = 0.5
d_max_mm = 0.75
d_cri_mm = 1.0
[[obstacle]]
kind = "sphere"
name = "organ"
radius_mm = 1.5
center_mm = [0, 6, 0]
[run]
backend = "hqp"
[region]
kind = "plane"
origin_mm = [0, 12, 0]
u_axis = [1, 0, 0]
v_axis = [0, 0, 1]
u_range_mm = [-3, 3]
v_range_mm = [-3, 3]
cells = [{cells}]
[reach]
incision_tolerance_mm = 1.1   # the UCM's d_cri and 0.1 mm: a run sliding on the UCM's wall stays within it
"""
FAMILY = """
[family]
kind = "curved"
radius_mm = [6, 30]
arc_length_mm = [8, 24]
"""
BUDGET = 20  # the design's budget: fewer tools than the brute force's 25


def spec_text(design: str = "", family: str = FAMILY, cells: str = "4, 4", extra: str = "") -> str:
    return SETUP.format(cells=cells) + extra + family + (f"[design]\n{design}\n" if design else "")


@pytest.fixture(scope="module")
def store(tmp_path_factory: pytest.TempPathFactory) -> pathlib.Path:
    """One folder for every test's cells: a tool's cell is run once (the records are keyed by tool and point)."""
    return tmp_path_factory.mktemp("design")


@pytest.fixture(scope="module")
def brute(store: pathlib.Path) -> list[ToolEvaluation]:
    """The brute force: 5 radii x 5 arc lengths spanning the family's ranges, evaluated in one batch."""
    spec = loads_design(spec_text())
    radii, arcs = np.linspace(6, 30, 5) * MM, np.linspace(8, 24, 5) * MM
    evaluations, outcome = evaluate_tools(spec, [(r, a) for r in radii for a in arcs], store, workers=2)
    assert (outcome.tools, outcome.cells, outcome.failed) == (25, 25 * 16, 0)
    return evaluations


@pytest.fixture(scope="module")
def designed(store: pathlib.Path, brute: list[ToolEvaluation]) -> object:
    spec = loads_design(spec_text(f"budget = {BUDGET}"))
    return design_tool(spec, store, workers=2)


def test_the_designed_tool_reaches_at_least_the_best_of_a_brute_force_grid_of_25(brute, designed) -> None:  # noqa: ANN001
    """Within its budget of 20 evaluations (9 of them the coarse 3 x 3 grid), the grid method's tool
    reaches at least as many cells as the best of the 25; and the landscape is not flat: the coarse
    grid's best alone reaches fewer, so the refinement found it."""
    best_of_25 = max(e.cells for e in brute)
    assert 0 < best_of_25 < 16  # some tool reaches a cell, none reaches all
    assert designed.count <= BUDGET and len({e.key for e in designed.evaluations}) == designed.count
    assert designed.best.cells >= best_of_25
    coarse = designed.evaluations[:9]
    assert [e.batch for e in coarse] == [0] * 9 and max(e.cells for e in coarse) < best_of_25
    assert all(e.batch > 0 for e in designed.evaluations[9:])
    best = designed.best
    assert best.area_mm2 == pytest.approx(best.cells * 1.5 * 1.5) and best.share == best.cells / 16
    assert best.min_clearance_mm >= 0.5 - 1e-3  # the clearance task keeps d_safety = 0.5 mm
    assert isinstance(designed.best_tool, CurvedTool) and designed.best_tool.length == pytest.approx(
        best.length_mm * MM
    )
    # the batches: the coarse grid's 9 tools' 144 cells went together, then each refinement's
    assert designed.batches[0].tools == 9 and designed.batches[0].cells == 144
    assert sum(b.tools for b in designed.batches) == designed.count


def test_the_same_spec_gives_the_same_tools_and_a_rerun_runs_nothing(store: pathlib.Path, designed) -> None:  # noqa: ANN001
    again = design_tool(loads_design(spec_text(f"budget = {BUDGET}")), store, workers=2)
    assert again.ran == 0 and [e.key for e in again.evaluations] == [e.key for e in designed.evaluations]
    assert [e.cells for e in again.evaluations] == [e.cells for e in designed.evaluations]
    assert again.best.key == designed.best.key
    rows = list(csv.DictReader((store / "tools.csv").open()))
    assert [r["key"] for r in rows] == [e.key for e in designed.evaluations]
    assert [r["tool"] for r in rows if r["best"] == "1"] == [designed.best.label]
    summary = json.loads((store / "design.json").read_text())
    assert summary["evaluations"] == designed.count and summary["best"]["key"] == designed.best.key
    assert (store / "best_reach.csv").is_file() and (store / "tools.md").read_text().count("**best**") == 1


def test_differential_evolution_is_deterministic_for_a_seed(tmp_path: pathlib.Path) -> None:
    """popsize 2 over 2 parameters: generations of 5 tools (scipy's least); a budget of 10: the first and one more."""
    spec = loads_design(spec_text("budget = 10\nmethod = 'evolution'\npopsize = 2\nseed = 7"))
    a = design_tool(spec, tmp_path / "a", workers=2)
    b = design_tool(spec, tmp_path / "b", workers=2)
    assert a.count == 10 and [bt.tools for bt in a.batches] == [5, 5]
    assert [e.x for e in a.evaluations] == [e.x for e in b.evaluations]
    assert [e.cells for e in a.evaluations] == [e.cells for e in b.evaluations] and b.ran == a.ran == 10 * 16
    other = design_tool(dataclasses.replace(spec, seed=8, budget=5), tmp_path / "c", workers=2)
    assert other.count == 5 and {e.x for e in other.evaluations}.isdisjoint({e.x for e in a.evaluations[:5]})


def test_dask_gives_the_same_design_as_the_local_pool(tmp_path: pathlib.Path) -> None:
    """A LocalCluster of two single-threaded worker processes (as tests/test_reach.py's), a 2 x 2 region."""
    distributed = pytest.importorskip("distributed")
    spec = loads_design(spec_text("budget = 5\ngrid = 2", cells="2, 2"))
    local = design_tool(spec, tmp_path / "local", workers=2)
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
    ) as cluster:
        dask = design_tool(spec, tmp_path / "dask", dask=cluster.scheduler_address)
    assert dask.count == local.count == 5 and dask.ran == local.ran == 5 * 4
    assert [(e.key, e.cells, e.min_clearance_mm) for e in dask.evaluations] == [
        (e.key, e.cells, e.min_clearance_mm) for e in local.evaluations
    ]
    assert (tmp_path / "dask" / "tools.csv").read_text() == (tmp_path / "local" / "tools.csv").read_text()


def test_the_pareto_front_is_what_no_tool_beats(brute: list[ToolEvaluation]) -> None:
    front = pareto_front(brute)
    keys = {e.key for e in front}

    def beats(a: ToolEvaluation, b: ToolEvaluation) -> bool:
        return all(p >= q for p, q in zip(a.rank, b.rank, strict=True)) and a.rank != b.rank

    assert front and all(e.cells > 0 for e in front)
    assert not any(beats(o, e) for e in front for o in brute)
    assert all(any(beats(f, e) for f in front) for e in brute if e.cells > 0 and e.key not in keys)
    assert max(brute, key=lambda e: e.rank).key in keys  # the best is on it


def test_pareto_front_and_rank_on_made_up_tools() -> None:
    def tool(cells: int, clearance: float, length: float) -> ToolEvaluation:
        label = f"{cells}/{clearance}/{length}"
        return ToolEvaluation((0.0,), label, label, {}, length, 0, None, cells, 10, 1.0 * cells, clearance, 1.0)

    a, b, c, d = tool(5, 0.8, 20), tool(5, 0.8, 25), tool(3, 1.2, 15), tool(0, math.nan, 5)
    e = tool(5, 0.803, 20)  # the same clearance to 0.01 mm: a tie with a, not a better tool
    assert [t.label for t in pareto_front([a, b, c, d, e])] == [a.label, c.label, e.label]
    assert a.rank == e.rank and a.rank > b.rank > c.rank and d.rank < c.rank


def test_the_insertion_bound_counts_only_the_cells_reached_with_less_tool_inside(store, brute) -> None:  # noqa: ANN001
    reaching = [e for e in brute if e.cells > 0]
    bound = float(np.median([e.max_insertion_mm for e in reaching]))
    spec = loads_design(spec_text(f"max_insertion_mm = {bound}"))
    bounded, outcome = evaluate_tools(spec, [e.x for e in reaching], store, workers=2)
    assert outcome.ran == 0  # the same cells, judged again: the bound does not change a record
    for e, f in zip(reaching, bounded, strict=True):
        assert f.map is not None and e.map is not None
        expected = e.map.reachable & (e.map.field("insertion_mm") <= bound)
        assert f.cells == int(expected.sum()) <= e.cells and (f.cells == 0 or f.max_insertion_mm <= bound)
    assert sum(f.cells for f in bounded) < sum(e.cells for e in reaching)


def test_a_spline_family_of_two_control_points(tmp_path: pathlib.Path) -> None:
    family = "[family]\nkind = 'spline'\npoints = 2\nspacing_mm = 7\noffset_mm = [[0, 4], [-2, 6]]\n"
    spec = loads_design(spec_text("budget = 6\ngrid = 2", family=family, cells="2, 2"))
    assert spec.family.bounds == ((0.0, 4 * MM), (-2 * MM, 6 * MM)) and len(spec.coarse_grid()) == 4
    result = design_tool(spec, tmp_path, workers=2)
    assert 4 < result.count <= 6 and all(e.total == 4 for e in result.evaluations)
    tool = result.best_tool
    assert isinstance(tool, SplineTool) and tool.length == pytest.approx(result.best.length_mm * MM)
    points = spec.family.control_points(result.best.x) / MM
    assert np.allclose(points[:, 1], [0, 7, 14]) and np.allclose(points[1:, 0], list(result.best.params_mm.values()))


def test_a_tools_reach_spec_keeps_the_setup_but_the_tool(store: pathlib.Path) -> None:
    spec = loads_design(spec_text())
    a, b = spec.tool_spec((12 * MM, 20 * MM)), spec.tool_spec((18 * MM, 20 * MM))
    assert isinstance(a.setup.tool, CurvedTool) and a.setup.tool.radius == pytest.approx(12 * MM)
    assert a.setup.tool_diameter == (1 * MM, 1 * MM) and a.setup.obstacles == spec.reach.setup.obstacles
    assert a.setup_id != b.setup_id and a.options() == spec.reach.options() and a.region is spec.reach.region
    assert {c.key for c in a.cases()}.isdisjoint(c.key for c in b.cases())
    with pytest.raises(InvalidArgumentError) as e:
        spec.tool_spec((6 * MM, 40 * MM))  # 40 mm > 2 pi 6 mm: a closed circle and more
    assert e.value.argument == "x"


def test_qpucm_design_tool_writes_the_table_the_front_and_the_best_map(
    store: pathlib.Path,
    designed,  # noqa: ANN001
    tmp_path: pathlib.Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    path = tmp_path / "design.toml"
    path.write_text(spec_text(f"budget = {BUDGET}"))
    assert main(["design-tool", str(path), "--out", str(store), "--workers", "2"]) == 0  # the cells are recorded
    out = capsys.readouterr().out
    assert f"{designed.count} tools evaluated (budget {BUDGET}, grid)" in out and ", 0 run now," in out
    assert f"best tool: {designed.best.label} " in out and "Pareto front: " in out
    for name in ("tools.csv", "tools.md", "design.json", "best_reach.csv"):
        assert (store / name).is_file(), name
    for name in ("pareto.png", "best_reach.png"):
        assert (store / name).stat().st_size > 10_000, name


BAD = [
    # a family with no valid member: every arc length >= 2 pi x every radius
    (FAMILY.replace("[6, 30]", "[1, 2]").replace("[8, 24]", "[13, 20]"), "", "family.arc_length_mm", "no curved tool"),
    (FAMILY.replace("[6, 30]", "[30, 6]"), "", "family.radius_mm", "low <= high"),
    (FAMILY.replace("[8, 24]", "[0, 24]"), "", "family.arc_length_mm", "tool dimensions >= 1 mm"),
    (FAMILY.replace("[6, 30]", "[0.006, 0.03]"), "", "family.radius_mm", "(is 0.006 in m? that is 6 mm)"),
    (FAMILY.replace("[8, 24]", "[2, 5]"), "", "family.arc_length_mm", "no member reaches any cell"),
    (FAMILY.replace('"curved"', '"hook"'), "", "family.kind", "'curved', 'spline'"),
    (FAMILY + "points = 3\n", "", "family.points", "a key of a curved [family]"),
    (
        "[family]\nkind = 'spline'\npoints = 1\nspacing_mm = 5\noffset_mm = [-1, 1]\n",
        "",
        "family.points",
        "an integer in [2, 12]",
    ),
    ("[family]\nkind = 'spline'\npoints = 2\nspacing_mm = 5\noffset_mm = [[0, 1]]\n", "", "family.offset_mm", "2 of"),
    (
        "[family]\nkind = 'spline'\npoints = 2\nspacing_mm = 5\noffset_mm = [[0, 1], [2, 1]]\n",
        "",
        "family.offset_mm[1]",
        "low <= high",
    ),  # fmt: skip
    (FAMILY, "budget = 0", "design.budget", "an integer >= 1"),
    (FAMILY, "budget = 5", "design.budget", "the coarse grid's 9 tools"),
    (FAMILY, "budget = 5\nmethod = 'evolution'", "design.budget", "one generation of 10 tools"),
    (FAMILY, "budget = 4\nmethod = 'evolution'\npopsize = 1", "design.budget", "one generation of 5 tools"),
    (FAMILY, "method = 'annealing'", "design.method", "'grid', 'evolution'"),
    (FAMILY, "grid = 1", "design.grid", "an integer >= 2"),
    (FAMILY, "min_step_mm = 0", "design.min_step_mm", "> 0"),
    (FAMILY, "max_insertion_mm = -3", "design.max_insertion_mm", "> 0"),
    (FAMILY, "seed = 1.5", "design.seed", "an integer >= 0"),
    (FAMILY, "budgets = 3", "design.budgets", "a key of [design]"),
    ("", "", "family", "a [family] table"),
]


@pytest.mark.parametrize(("family", "design", "field", "expected"), BAD, ids=[f"{b[2]}-{i}" for i, b in enumerate(BAD)])
def test_a_bad_spec_fails_before_any_work_naming_its_field(
    family: str, design: str, field: str, expected: str, tmp_path: pathlib.Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(spec_text(design, family=family))
    with pytest.raises(ScenarioFileError) as e:
        loads_design(path.read_text(), str(path))
    assert e.value.field == field and expected in str(e.value), str(e.value)
    out = tmp_path / "out"
    assert main(["design-tool", str(path), "--out", str(out), "--workers", "2"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"qpucm: error: {path}: {field}: expected ") and not out.exists()


def test_the_reach_specs_errors_stay_its_own_and_the_setups_start_is_refused() -> None:
    with pytest.raises(ScenarioFileError) as e:
        loads_design(spec_text(cells="4, 0"))
    assert e.value.field == "region.cells"
    with pytest.raises(ScenarioFileError) as e:
        loads_design(spec_text().replace("[reach]\n", '[reach]\nstart = "setup"\n'))
    assert e.value.field == "reach.start" and "the setup's own start is its tool's" in str(e.value)


def test_the_python_api_names_the_argument() -> None:
    with pytest.raises(InvalidArgumentError) as e:
        CurvedFamily((1 * MM, 2 * MM), (13 * MM, 20 * MM))
    assert e.value.argument == "arc_length"
    with pytest.raises(InvalidArgumentError) as e:
        SplineFamily(3, 5 * MM, ((0.0, 1 * MM), (0.0, 1 * MM)))
    assert e.value.argument == "offsets"
    spec = loads_design(spec_text())
    for field, value in (("budget", 0), ("method", "random"), ("grid", 1), ("max_insertion", 0.0)):
        with pytest.raises(InvalidArgumentError) as e:
            dataclasses.replace(spec, **{field: value})
        assert e.value.argument == field
    with pytest.raises(InvalidArgumentError) as e:
        DesignSpec(spec.reach, spec.family, budget=True)  # type: ignore[arg-type]
    assert e.value.argument == "budget"
