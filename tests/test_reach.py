"""Reachability maps: the verdicts where the answer is evident (a straight tool's length, an obstacle's
shadow), the exact screen, resumption, the same map on Dask as on the local pool, a worker killed
mid-map, the outputs of ``qpucm reach``, and bad specs refused before any work, naming their field."""

from __future__ import annotations

import csv
import dataclasses
import json
import pathlib
import time
from collections.abc import Iterator

import distributed  # in the dev extra, as for tests/test_sweep_dask.py
import numpy as np
import pytest
from sweep_helpers import bare_cluster, records, results, run_killing_w1

from qpucm.cli import main
from qpucm.errors import InvalidArgumentError
from qpucm.reach import BoxRegion, PlaneRegion, ReachSpec, loads_spec, reach_map, reach_point
from qpucm.scenario_file import ScenarioFileError

MM = 1e-3

# A straight tool 20 mm long under RCM, r_y down; short fast runs (10 mm/s, dt 0.02 s, 1 s to stall).
SETUP = """
mode = "{mode}"
[tool]
kind = "straight"
length_mm = {length}
diameter_mm = 1.0
[incision]
rpy_deg = [-90, 0, 0]
[gains]
dt = {dt}
stall_time = 1.0
[run]
backend = "{backend}"
"""
# 5 x 5 cells: u = -8, -4, 0, 4, 8 mm and v (depth along r_y) = 3, 9, 15, 21, 27 mm
REGION = """
[region]
kind = "plane"
u_range_mm = [-10, 10]
v_range_mm = [0, 30]
cells = [5, 5]
"""
SPHERE = """
[[obstacle]]
kind = "sphere"
name = "tumour"
radius_mm = 3
center_mm = [0, 15, 0]
"""


def spec_text(
    length: float = 20, backend: str = "projection", mode: str = "rcm", dt: float = 0.02, extra: str = "", region=REGION
) -> str:
    return SETUP.format(length=length, backend=backend, mode=mode, dt=dt) + extra + region


def distances(m) -> np.ndarray:  # noqa: ANN001
    return np.linalg.norm(np.array([r["point_mm"] for r in m.records]), axis=1).reshape(m.shape)


def test_a_straight_tool_reaches_every_point_within_its_length_and_none_beyond() -> None:
    spec = loads_spec(spec_text())
    m = reach_map(spec, workers=0)
    d = distances(m)
    assert m.shape == (5, 5) and m.cell_area_mm2 == pytest.approx(4.0 * 6.0)
    assert np.array_equal(m.reachable, d <= 20.0)  # no cell centre lies within 0.6 mm of 20 mm
    assert 0 < m.reachable_cells < 25 and m.reachable_area_mm2 == pytest.approx(24.0 * m.reachable_cells)
    assert np.array_equal(m.screened, d > spec.reach_bound / MM)  # beyond 20 + 0.1 + 0.5 mm: no run
    for r in m.records:
        assert r["status"] == "ok" and r["reachable"] == (not r["why"])
        if r["reachable"]:
            assert r["outcome"] == "completed" and r["tip_error_mm"] <= 0.5 and r["incision_error_mm"] <= 0.1
            assert r["insertion_mm"] <= 20.0 and r["steps"] > 0 and np.isnan(r["joint_margin"])
            assert np.isnan(r["min_clearance_mm"]) and r["collision_steps"] == 0
    # the screen only skips what a run would refuse: without it the runs find the same map, and say why
    unscreened = reach_map(dataclasses.replace(spec, screen=False), workers=0)
    assert np.array_equal(unscreened.reachable, m.reachable) and not unscreened.screened.any()
    beyond = [r for r in unscreened.records if not r["reachable"]]
    assert beyond and all(any("beyond its length 20 mm" in w for w in r["why"]) for r in beyond)


def test_a_point_above_the_skin_is_not_reached_through_the_incision() -> None:
    spec = loads_spec(spec_text())
    r = reach_point(spec, np.array([0.0, -5.0, 0.0]) * MM)
    assert r["status"] == "ok" and not r["reachable"] and not r["screened"]
    assert any("back out through the incision" in w for w in r["why"])
    r = reach_point(spec, np.array([3.0, 10.0, 1.0]) * MM)
    assert r["reachable"] and r["point_mm"] == [3.0, 10.0, 1.0] and r["run"]["seconds"] > 0


def test_the_cells_in_an_obstacles_shadow_are_unreachable() -> None:
    """A sphere of 3 mm on the axis, 15 mm deep: a straight tool under RCM (0.5 mm radius, kept 0.5 mm
    clear by the hqp clearance task) reaches a point only along the segment from O_r to it."""
    m = reach_map(loads_spec(spec_text(length=40, backend="hqp", extra=SPHERE)), workers=0)
    points = np.array([r["point_mm"] for r in m.records])
    centre = np.array([0.0, 15.0, 0.0])
    t = np.clip(points @ centre / np.sum(points**2, axis=1), 0.0, 1.0)
    gap = np.linalg.norm(points * t[:, None] - centre, axis=1).reshape(m.shape)  # segment to the centre
    shadowed, clear = gap < 3.0, gap > 4.5  # through the sphere / clear of it by 1 mm more than needed
    assert shadowed.sum() >= 4 and clear.sum() >= 10
    assert not m.reachable[shadowed].any() and m.reachable[clear].all()
    clearance = m.field("min_clearance_mm")
    assert np.all(clearance[m.reachable] >= 0.0) and np.isfinite(clearance).any()
    blocked = [r for r, s in zip(m.records, shadowed.ravel(), strict=True) if s]
    assert all(r["why"] for r in blocked) and not any(r["screened"] for r in blocked)


def test_a_robot_map_records_the_joint_margin_and_a_start_it_cannot_reach() -> None:
    """The hexapod (+-5 deg of tilt, 100 mm travel along its axis), placed for the start aligned on r_y."""
    spec = loads_spec(spec_text(length=100, backend="hqp", extra='[robot]\nname = "hexapod"\n'))
    near = reach_point(spec, np.array([0.0, 10.0, 0.0]) * MM)
    assert near["reachable"] and 0.0 < near["joint_margin"] < 0.1 and near["joint_limit_violation"] == 0.0
    tilted = reach_point(spec, np.array([10.0, 20.0, 0.0]) * MM)  # aimed at it, the tool tilts 27 deg
    assert not tilted["reachable"] and tilted["outcome"] == "no start"
    assert "the robot cannot reach the start" in tilted["why"][0]


def test_a_rerun_does_nothing_and_a_deleted_record_is_all_it_computes(tmp_path: pathlib.Path) -> None:
    spec = loads_spec(spec_text())
    first = reach_map(spec, tmp_path, workers=0)
    assert (first.outcome.ran, first.outcome.skipped) == (25, 0)
    before = records(tmp_path)
    again = reach_map(spec, tmp_path, workers=0)
    assert (again.outcome.ran, again.outcome.skipped) == (0, 25) and records(tmp_path) == before
    key = first.records[7]["key"]
    (tmp_path / "cases" / f"{key}.json").unlink()
    ran: list[str] = []
    third = reach_map(spec, tmp_path, workers=0, on_record=lambda r: ran.append(r["key"]))
    assert ran == [key] and (third.outcome.ran, third.outcome.skipped) == (1, 24)
    assert np.array_equal(third.reachable, first.reachable)
    rows = list(csv.DictReader((tmp_path / "reach.csv").open()))
    assert len(rows) == 25 and [r["key"] for r in rows] == [r["key"] for r in first.records]
    manifest = json.loads((tmp_path / "sweep.json").read_text())
    assert manifest["kind"] == "reach" and manifest["cases"] == [r["key"] for r in first.records]


def test_a_box_region_and_its_csv_and_heat_map(tmp_path: pathlib.Path) -> None:
    box = '[region]\nkind = "box"\nmin_mm = [-4, 2, -4]\nmax_mm = [4, 26, 4]\ncells = [2, 2, 2]\n'
    m = reach_map(loads_spec(spec_text(region=box)), tmp_path, workers=0)
    assert m.shape == (2, 2, 2) and m.reachable_volume_mm3 == pytest.approx(m.reachable_cells * 4 * 12 * 4)
    header = (tmp_path / "reach.csv").read_text().splitlines()[0].split(",")
    assert header[:6] == ["i_x", "i_y", "i_z", "x_mm", "y_mm", "z_mm"]
    assert m.save_png(tmp_path / "reach.png").stat().st_size > 10_000


@pytest.fixture(scope="module")
def cluster() -> Iterator[str]:
    """A LocalCluster of two single-threaded worker processes; yields the scheduler's address."""
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
    ) as c:
        yield c.scheduler_address


def test_dask_gives_the_same_map_cell_for_cell_as_the_local_pool(tmp_path: pathlib.Path, cluster: str) -> None:
    spec = loads_spec(spec_text(length=40, backend="hqp", extra=SPHERE))
    local = reach_map(spec, tmp_path / "local", workers=2)
    dask = reach_map(spec, tmp_path / "dask", dask=cluster)
    assert (local.outcome.ran, dask.outcome.ran, local.outcome.failed, dask.outcome.failed) == (25, 25, 0, 0)
    assert results(tmp_path / "local") == results(tmp_path / "dask")  # every field but run: the same floats
    assert np.array_equal(local.reachable, dask.reachable) and 0 < local.reachable_cells < 25

    def table(folder: pathlib.Path) -> list[dict[str, str]]:
        return [
            {k: v for k, v in row.items() if k != "wall_s"} for row in csv.DictReader((folder / "reach.csv").open())
        ]

    assert table(tmp_path / "local") == table(tmp_path / "dask")
    assert len({r["run"]["pid"] for r in records(tmp_path / "dask").values()}) == 2


def test_a_worker_killed_mid_map_loses_no_cell(tmp_path: pathlib.Path) -> None:
    """As tests/test_sweep_dask.py: a scheduler and two workers without a nanny, the map run through the
    console script, one worker killed with SIGKILL while it holds cells."""
    spec, out = tmp_path / "spec.toml", tmp_path / "out"
    spec.write_text(spec_text(length=40, dt=0.002) + "[reach]\nspeed_mm_s = 2.0\n")  # about 0.3 s a cell
    with bare_cluster(tmp_path) as (address, client, procs):
        in_flight, run = run_killing_w1(client, procs, ["reach", str(spec), "--out", str(out), "--dask", address], out)
    assert in_flight, "w1 had cells in flight when it was killed"
    assert run.returncode == 0, run.stderr
    assert "25 cells: 25 run now, 0 already recorded (skipped), 0 failed" in run.stdout
    got = records(out)
    assert sorted(got) == sorted(c.key for c in loads_spec(spec.read_text(), str(spec)).cases())
    assert all(r["status"] == "ok" for r in got.values())
    lost = {k.removeprefix("qpucm-case-") for k in in_flight}
    assert lost <= set(got) and {got[k]["run"]["pid"] for k in lost} == {procs[2].pid}
    assert len((out / "reach.csv").read_text().splitlines()) == 26


def test_cli_writes_the_records_the_table_and_the_heat_map(tmp_path: pathlib.Path, capsys) -> None:  # noqa: ANN001
    spec = tmp_path / "spec.toml"
    spec.write_text(spec_text(length=40, backend="hqp", extra=SPHERE))
    assert main(["reach", str(spec), "--out", str(tmp_path / "out"), "--workers", "1"]) == 0
    out = capsys.readouterr().out
    assert "25 cells: 25 run now, 0 already recorded (skipped), 0 failed" in out
    assert "reachable area: " in out and " mm^2 (" in out
    assert (tmp_path / "out" / "reach.png").stat().st_size > 10_000
    assert len(list((tmp_path / "out" / "cases").glob("*.json"))) == 25
    assert main(["reach", str(spec), "--out", str(tmp_path / "out"), "--workers", "0"]) == 0
    assert "0 run now, 25 already recorded (skipped)" in capsys.readouterr().out
    # a reach folder is no sweep's; bad options and specs are one line, exit code 2, before any work
    assert main(["sweep", "--report", str(tmp_path / "out")]) == 2
    assert "not by 'qpucm reach'" in capsys.readouterr().err
    assert main(["reach", str(spec), "--out", str(tmp_path / "o2"), "--workers", "1", "--dask", "tcp://x:1"]) == 2
    assert "--workers: expected no --workers with --dask" in capsys.readouterr().err
    spec.write_text(spec.read_text().replace("cells = [5, 5]", "resolution_mm = 0.001"))
    assert main(["reach", str(spec), "--out", str(tmp_path / "o3")]) == 2
    err = capsys.readouterr().err
    assert (
        err.startswith(f"qpucm: error: {spec}: region.resolution_mm: expected at most 10^6 cells")
        and err.count("\n") == 1
    )
    assert main(["reach", str(spec), "--out", str(tmp_path / "o3"), "--max-cases", "0"]) == 2
    assert "--max-cases: expected an integer >= 1" in capsys.readouterr().err
    assert not (tmp_path / "o2").exists() and not (tmp_path / "o3").exists()


# -- bad specs: refused before any work, naming the field ---------------------------------------------


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (
            ("u_range_mm = [-10, 10]", "u_range_mm = [5, 5]"),
            "<string>: region.u_range_mm: expected a range [low, high] "
            "with low < high (a region of zero extent has no cell), got [5, 5]",
        ),
        (("cells = [5, 5]", "resolution_mm = 0"), "<string>: region.resolution_mm: expected cell sizes > 0 mm, got 0"),
        (("cells = [5, 5]", "resolution_mm = -1.0"), "region.resolution_mm: expected cell sizes > 0 mm"),
        (
            ("cells = [5, 5]", "resolution_mm = 0.01"),
            "<string>: region.resolution_mm: expected at most 10^6 cells "
            "(qpucm reach --max-cases N raises the limit), not 2000 x 3000 = 6000000 cells, got 0.01",
        ),
        (("cells = [5, 5]", "cells = [5, 0]"), "region.cells: expected an array of 2 integers >= 1"),
        (("cells = [5, 5]", "cells = [5, 5]\nresolution_mm = 1"), "region.cells: expected either"),
        (("cells = [5, 5]", ""), "region.resolution_mm: expected resolution_mm (a cell size) or cells"),
        (('kind = "plane"', 'kind = "sphere"'), "region.kind: expected one of 'plane', 'box'"),
        (("cells = [5, 5]", "cells = [5, 5]\nv_axis = [1, 1, 0]"), "region.v_axis: expected a direction orthogonal"),
        (("cells = [5, 5]", "cells = [5, 5]\nwidth_mm = 3"), "region.width_mm: expected a key of a plane [region]"),
        (("length_mm = 20", "length_mm = 0.02"), "tool.length_mm: expected a tool dimension >= 1 mm (is 0.02 in m?"),
        (('kind = "straight"', 'kind = "bent"'), "tool.kind: expected one of 'straight', 'curved', 'spline'"),
        (('mode = "rcm"', 'mode = "rcm"\nregoin = 1'), "<string>: regoin: expected a key of a reach spec"),
        (
            ('mode = "rcm"', 'mode = "rcm"\nscenario = "paper-rcm-helix"'),
            "<string>: mode: expected nothing beside scenario",
        ),
        (("[region]", "[reach]\nspeed_mm_s = 500\n[region]"), "reach.speed_mm_s: expected a tissue speed in (0, 100]"),
        (("[region]", '[reach]\nstart = "above"\n[region]'), "reach.start: expected one of 'toward', 'incision'"),
        (("[region]", "[reach]\nmargin_mm = -1\n[region]"), "reach.margin_mm: expected a number >= 0"),
        (("[region]", "[reach]\nspeed = 1\n[region]"), "reach.speed: expected a key of [reach]"),
        (("[region]", "[reach]\nduration = 1e9\n[region]"), "reach.duration: expected a time limit <= 10^7 * dt"),
    ],
)
def test_a_bad_spec_fails_naming_its_field(edit: tuple[str, str], message: str) -> None:
    text = spec_text()
    assert edit[0] in text
    t0 = time.perf_counter()
    with pytest.raises(ScenarioFileError) as info:
        loads_spec(text.replace(edit[0], edit[1], 1))
    assert message in str(info.value) and "\n" not in str(info.value)
    assert time.perf_counter() - t0 < 1.0  # counted, not built


def test_no_region_too_many_cells_and_max_cases() -> None:
    with pytest.raises(ScenarioFileError, match=r"^<string>: region: expected a \[region\] table"):
        loads_spec(SETUP.format(length=20, backend="projection", mode="rcm", dt=0.02))
    text = spec_text().replace("cells = [5, 5]", "cells = [2000, 1000]")
    with pytest.raises(ScenarioFileError, match=r"region.cells: expected at most 10\^6 cells"):
        loads_spec(text)
    spec = loads_spec(text, max_cases=2_000_000)  # counted, nothing built
    assert spec.region.count == 2_000_000
    with pytest.raises(InvalidArgumentError, match=r"^max_cases: expected at most 10\^6 cells, not 2000 x 1000"):
        reach_map(spec, workers=0)
    with pytest.raises(ScenarioFileError, match=r"region.cells: expected at most 20 cells"):
        loads_spec(spec_text(), max_cases=20)
    with pytest.raises(InvalidArgumentError, match=r"^--max-cases: expected an integer >= 1"):
        loads_spec(spec_text(), max_cases=0)
    huge = spec_text().replace("cells = [5, 5]", "resolution_mm = 1e-300")
    with pytest.raises(ScenarioFileError, match=r"resolution_mm: expected at most 10\^6 cells .* = 10\^602 cells"):
        loads_spec(huge)
    huge = spec_text().replace("cells = [5, 5]", "resolution_mm = 1e-320")
    with pytest.raises(ScenarioFileError, match=r"region.resolution_mm: expected a cell size not vanishingly small"):
        loads_spec(huge)


def test_the_setup_by_name_or_file_and_the_python_api(tmp_path: pathlib.Path) -> None:
    scenario = tmp_path / "setup.toml"
    scenario.write_text(spec_text().split("[region]")[0] + '[[path]]\nkind = "line"\nend_mm = [0, 5, 0]\n')
    by_file = loads_spec(f'scenario = "setup.toml"\n{REGION}', str(tmp_path / "reach.toml"))
    inline = loads_spec(spec_text())
    assert by_file.setup.tool.length == inline.setup.tool.length == 20 * MM
    assert by_file.setup_id.startswith("file:setup:") and inline.setup_id.startswith("inline:")
    builtin = loads_spec(f'scenario = "paper-rcm-helix"\n{REGION}')
    assert builtin.setup_id == "paper-rcm-helix" and builtin.backend == "projection:exact"
    with pytest.raises(ScenarioFileError, match=r"^<string>: scenario: expected a built-in scenario"):
        loads_spec(f'scenario = "nowhere"\n{REGION}')
    # the same point of the same setup and options: the same key, whatever the region around it
    plane = PlaneRegion([0, 0, 0], [1, 0, 0], [0, 1, 0], (-10 * MM, 10 * MM), (0.0, 30 * MM), cells=(5, 5))
    api = ReachSpec(inline.setup, plane, setup_id=inline.setup_id)
    assert [c.key for c in api.cases()] == [c.key for c in inline.cases()]
    assert api.case(np.array([4.0, 9.0, 0.0]) * MM).key == inline.cases()[8].key
    with pytest.raises(InvalidArgumentError, match=r"^u_range: expected a range \[low, high\] with low < high"):
        PlaneRegion([0, 0, 0], [1, 0, 0], [0, 1, 0], (1.0, 1.0), (0.0, 1.0), resolution=0.1)
    with pytest.raises(InvalidArgumentError, match=r"^high: expected a corner with high.y > low.y"):
        BoxRegion([0, 0, 0], [1, 0, 1], cells=(1, 1, 1))
    with pytest.raises(InvalidArgumentError, match=r"^speed: expected"):
        ReachSpec(inline.setup, plane, speed=0.0)
    assert PlaneRegion([0, 0, 0], [1, 0, 0], [0, 1, 0], (0.0, 10.0), (0.0, 1.0), resolution=0.1).cells == (100, 10)
