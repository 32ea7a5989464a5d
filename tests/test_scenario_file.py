"""Scenario files (TOML): the examples load and run, and every bad file gives one clear line."""

from __future__ import annotations

import pathlib

import numpy as np
import pytest

import qpucm
from qpucm.errors import InvalidArgumentError
from qpucm.scenario_file import RunOptions, ScenarioFileError, load_file, load_file_with_run, loads

EXAMPLES = pathlib.Path(__file__).resolve().parents[1] / "examples"

MINIMAL = """\
name = "t"
mode = "ucm"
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
[gains]
v_tis_mm_s = 2.0
beta = -3.0
[ucm]
d_min_mm = 1.0
d_max_mm = 1.25
d_cri_mm = 1.5
"""


def edit(old: str, new: str) -> str:
    assert old in MINIMAL, old
    return MINIMAL.replace(old, new)


CSV_SEGMENT = '[[path]]\nkind = "csv"\nfile = "{csv}"\n'

# (id, file text, field, fragments of the message after the field)
BAD = [
    ("syntax", edit('name = "t"', "name = = 1"), "line 1", ["valid TOML", "column"]),
    ("unclosed-table", edit("[tool]", "[tool"), "line 3", ["valid TOML"]),
    ("unknown-key", edit('name = "t"', 'nmae = "t"'), "nmae", ["a known key, one of name, description"]),
    ("unknown-table", MINIMAL + "[gian]\nlam = 1\n", "gian", ["a known table, one of tool", "gains"]),
    ("unknown-tool-key", edit("length_mm = 100", "lenght_mm = 100"), "tool.lenght_mm", ["length_mm"]),
    ("unknown-gain", MINIMAL.replace("beta = -3.0", "betta = -3.0"), "gains.betta", ["beta", "v_tis_mm_s"]),
    ("missing-tool", edit('[tool]\nkind = "straight"\nlength_mm = 100\n', ""), "tool", ["required"]),
    ("missing-path", MINIMAL.split("[[path]]")[0] + "[gains]\nlam = 1.0\n", "path", ["required"]),
    ("missing-length", edit("length_mm = 100", ""), "tool.length_mm", ["required", "got nothing"]),
    ("unknown-tool-kind", edit('kind = "straight"', 'kind = "bent"'), "tool.kind", ["'straight', 'curved', 'spline'"]),
    ("negative-length", edit("length_mm = 100", "length_mm = -5"), "tool.length_mm", ["a number > 0", "got -5"]),
    ("zero-turns", edit("turns = 4", "turns = 0"), "path[1].turns", ["a number > 0", "got 0"]),
    ("unknown-path-kind", edit('kind = "helix"', 'kind = "zigzag"'), "path[1].kind", ["'line', 'helix'", "'csv'"]),
    ("path-key-of-other-kind", edit("turns = 4", "turns = 4\nend_mm = [0, 1, 0]"), "path[1].end_mm", ["helix"]),
    ("path-not-array", edit('[[path]]\nkind = "line"', '[path]\nkind = "line"').split("[[path]]")[0], "path", []),
    ("d_min>=d_max", edit("d_min_mm = 1.0", "d_min_mm = 1.25"), "ucm.d_max_mm", ["a distance > d_min = 1.25 mm"]),
    ("d_cri<d_max", edit("d_cri_mm = 1.5", "d_cri_mm = 1.2"), "ucm.d_cri_mm", ["a distance >= d_max = 1.25 mm"]),
    ("v_tis<=0", edit("v_tis_mm_s = 2.0", "v_tis_mm_s = 0"), "gains.v_tis_mm_s", ["a number > 0", "got 0"]),
    ("beta>=0", edit("beta = -3.0", "beta = 3.0"), "gains.beta", ["a number < 0", "got 3.0"]),
    ("given-twice", edit("beta = -3.0", "beta = -3.0\nv_tis = 0.002"), "gains.v_tis", ["also as gains.v_tis_mm_s"]),
    ("string-for-number", edit("length_mm = 100", 'length_mm = "100"'), "tool.length_mm", ["a number", "'100'"]),
    ("bool-for-number", edit("pitch_mm = 3.0", "pitch_mm = true"), "path[1].pitch_mm", ["a number", "True"]),
    ("bad-vector", edit("end_mm = [0, 13, 0]", "end_mm = [0, 13]"), "path[0].end_mm", ["an array of 3 numbers"]),
    ("line-of-zero-length", edit("end_mm = [0, 13, 0]", "end_mm = [0, 0, 0]"), "path[0].end_mm", ["distinct"]),
    ("helix-radii-zero", edit("radius_end_mm = 2.0", "radius_end_mm = 0.0"), "path[1].radius_mm", ["not both 0"]),
    (
        "curved-too-long",
        edit('kind = "straight"\nlength_mm = 100', 'kind = "curved"\nradius_mm = 1\narc_length_mm = 9'),
        "tool.arc_length_mm",
        ["2*pi*radius"],
    ),
    ("empty-word", MINIMAL + '[[path]]\nkind = "text"\nword = " "\nheight_mm = 2\n', "path[2].word", ["non-empty"]),
    ("unknown-mode", edit('mode = "ucm"', 'mode = "bcm"'), "mode", ["'rcm', 'ucm'"]),
    ("unknown-weight", edit("[ucm]", '[ucm]\nweight = "soft"'), "ucm.weight", ["'smooth', 'paper'"]),
    ("bad-rpy", MINIMAL + "[incision]\nrpy_deg = [0, 0]\n", "incision.rpy_deg", ["an array of 3 numbers"]),
    ("start-both", MINIMAL + "[start]\noffset_mm = 2\nposition_mm = [0, 0, 0]\n", "start.offset_mm", ["either"]),
    ("start-too-deep", MINIMAL + "[start]\noffset_mm = -200\n", "start.offset_mm", ["-tool.length"]),
    ("unknown-robot", MINIMAL + '[run]\nrobot = "kuka"\n', "run.robot", ["'none', 'hexapod', 'panda'"]),
    ("solver-without-hqp", MINIMAL + '[run]\nsolver = "osqp"\n', "run.solver", ["backend = 'hqp'"]),
    ("unknown-base", 'base = "paper-rcm-spiral"\n', "base", ["'paper-rcm-helix'"]),
    ("csv-missing", MINIMAL + CSV_SEGMENT.format(csv="nowhere.csv"), "path[2].file", ["an existing CSV file"]),
    ("csv-bad-row", MINIMAL + CSV_SEGMENT.format(csv="bad_row.csv"), "path[2].file", ["bad_row.csv line 3"]),
    ("csv-short-row", MINIMAL + CSV_SEGMENT.format(csv="short_row.csv"), "path[2].file", ["short_row.csv line 2"]),
    ("csv-bad-header", MINIMAL + CSV_SEGMENT.format(csv="bad_header.csv"), "path[2].file", ["x_mm, y_mm, z_mm"]),
    (
        "stack-unknown-task",
        MINIMAL + '[stack]\nsafe = [["ucm"], ["plane"]]\n',
        "stack.safe[1]",
        ["a built-in task", "posture"],
    ),
    ("stack-unknown-key", MINIMAL + '[stack]\nbefore = [["rcm"]]\n', "stack.before", ["outside, inside, free"]),
    ("stack-not-levels", MINIMAL + '[stack]\ninside = "rcm"\n', "stack.inside", ["an array of levels"]),
    ("stack-bad-level", MINIMAL + "[stack]\ninside = [[1]]\n", "stack.inside[0]", ["a task name or an array"]),
    ("stack-twice", MINIMAL + '[stack]\ninside = ["rcm", "rcm"]\n', "stack.inside", ["each task in one level only"]),
    # what escaped as another exception (OverflowError, RecursionError, MemoryError, UnicodeDecodeError, FreeType's)
    ("int-400-digits", edit("length_mm = 100", "length_mm = " + "9" * 400), "tool.length_mm", ["range of a float"]),
    ("int-5000-digits", edit("pitch_mm = 3.0", "pitch_mm = " + "9" * 5000), "file", ["the limit (4300 digits)"]),
    ("helix-radius-1e308", edit("radius_end_mm = 2.0", "radius_end_mm = 1e308"), "path[1].radius_end_mm", ["1000 m"]),
    ("helix-1e9-turns", edit("turns = 4", "turns = 1e9"), "path[1].turns", ["a number of turns <= 10000"]),
    ("helix-vertices", edit("turns = 4", "turns = 1e4"), "path[1].turns", ["at most 10^6 vertices", "50 m"]),
    (
        "spiral-turns",
        MINIMAL + '[[path]]\nkind = "spiral"\nradius_mm = 2\nturns = 1e5\n',
        "path[2].turns",
        ["<= 10000"],
    ),
    ("nested-arrays", MINIMAL + "x = " + "[" * 2000 + "]" * 2000 + "\n", "line 22", ["nested at most 32 deep"]),
    ("nested-tables", MINIMAL + "x = " + "{a=" * 2000 + "1" + "}" * 2000 + "\n", "line 22", ["nested at most 32"]),
    ("csv-latin-1", MINIMAL + CSV_SEGMENT.format(csv="latin1.csv"), "path[2].file", ["a UTF-8 CSV file", "latin1.csv"]),
    (
        "font-not-a-font",
        MINIMAL + '[[path]]\nkind = "text"\nword = "ab"\nheight_mm = 2\nfont = "{font}"\n',
        "path[2].font",
        ["a font file FreeType can read"],
    ),
    (
        "text-too-long",
        MINIMAL + '[[path]]\nkind = "text"\nword = "' + "a" * 101 + '"\nheight_mm = 2\n',
        "path[2].word",
        [],
    ),
    # plausibility and budgets, with the unit and the likely mistake
    ("dt-tiny", edit("beta = -3.0", "beta = -3.0\ndt = 1e-12"), "gains.dt", ["a control period in [1e-05, 1] s"]),
    ("dt-in-ms", edit("beta = -3.0", "beta = -3.0\ndt = 10"), "gains.dt", ["is 10 in ms? that is 0.01 s"]),
    ("steps", edit("beta = -3.0", "beta = -3.0\ndt = 1e-5"), "gains.dt", ["duration / 10^7 = 1.2e-05 s"]),
    ("v_tis-in-mm/s", edit("v_tis_mm_s = 2.0", "v_tis = 1.5"), "gains.v_tis", ["<= 0.1 m/s", "write v_tis_mm_s = 1.5"]),
    ("v_tis_mm_s", edit("v_tis_mm_s = 2.0", "v_tis_mm_s = 1500"), "gains.v_tis_mm_s", ["a tissue speed <= 100 mm/s"]),
    ("lam-1e308", edit("beta = -3.0", "beta = -3.0\nlam = 1e308"), "gains.lam", ["an alignment gain <= 1000 1/s"]),
    ("speed-1e308", MINIMAL + "max_linear_speed = 1e308\n", "ucm.max_linear_speed", ["a key of [ucm]"]),
    (
        "speed-bound-1e308",
        edit("beta = -3.0", "beta = -3.0\nmax_angular_speed_deg_s = 1e308"),
        "gains.max_angular_speed_deg_s",
        ["<= 572.958 deg/s"],
    ),
    ("angle-in-deg", edit("beta = -3.0", "beta = -3.0\nangle_tolerance = 5"), "gains.angle_tolerance", ["_deg = 5"]),
    ("d_min-in-m", edit("d_min_mm = 1.0", "d_min = 1.0"), "ucm.d_min", ["<= 0.05 m", "write d_min_mm = 1"]),
    (
        "radius-in-m",
        edit('kind = "straight"\nlength_mm = 100', 'kind = "curved"\nradius_mm = 0.025\narc_length_mm = 40'),
        "tool.radius_mm",
        [">= 1 mm", "is 0.025 in m? that is 25 mm"],
    ),
    ("length-in-m", edit("length_mm = 100", "length_mm = 0.1"), "tool.length_mm", ["that is 100 mm"]),
]

CSV_FILES = {
    "bad_row.csv": "x_mm,y_mm,z_mm\n0,13,0\n1,oops,0\n",
    "short_row.csv": "x_mm,y_mm,z_mm\n0,13\n1,13,0\n",
    "bad_header.csv": "x,y,z\n0,13,0\n1,13,0\n",
}


@pytest.mark.parametrize("name", ["helix", "ucm_word", "from_csv"])
def test_examples_load(name: str) -> None:
    sc, run = load_file_with_run(EXAMPLES / f"{name}.toml")
    assert isinstance(sc, qpucm.Scenario)
    assert isinstance(run, RunOptions) and run.backend == "projection" and run.robot is None
    assert sc.path.length > 0.013 and sc.description


def test_helix_example_matches_the_builtin() -> None:
    sc = load_file(str(EXAMPLES / "helix.toml"))
    ref = qpucm.scenarios.load("paper-rcm-helix")
    assert type(sc.tool) is type(ref.tool) and abs(sc.tool.length - ref.tool.length) < 1e-9
    assert abs(sc.path.length - ref.path.length) < 1e-9
    assert sc.path.points.shape == ref.path.points.shape
    assert np.abs(sc.path.points - ref.path.points).max() < 1e-9
    assert sc.mode == ref.mode
    for field in ("lam", "gamma", "v_tis", "beta", "d_min", "d_max", "d_cri", "dt", "duration", "max_linear_speed"):
        assert abs(getattr(sc, field) - getattr(ref, field)) < 1e-9, field
    assert np.abs(sc.start.homogeneous - ref.start.homogeneous).max() < 1e-9
    assert np.abs(sc.incision.homogeneous - ref.incision.homogeneous).max() < 1e-9


def test_helix_example_runs_briefly() -> None:
    sc = load_file(EXAMPLES / "helix.toml").replace(duration=2.0)
    result = qpucm.simulate(sc)
    assert 150 <= result.metrics["steps"] <= 201
    assert np.all(np.isfinite(result.trajectory.twist))


def test_units_and_base(tmp_path: pathlib.Path) -> None:
    si = loads(edit("v_tis_mm_s = 2.0", "v_tis = 0.002").replace("d_min_mm = 1.0", "d_min = 0.001"))
    mm = loads(MINIMAL)
    assert abs(si.v_tis - mm.v_tis) < 1e-15 and abs(si.d_min - mm.d_min) < 1e-15
    ref = qpucm.scenarios.load("paper-ucm-murocs")
    renamed = loads('base = "paper-ucm-murocs"\nname = "mine"\n')
    assert renamed.name == "mine" and renamed.paper == ref.paper and renamed.variants == ref.variants
    tuned = loads('base = "paper-ucm-murocs"\n[gains]\nlam = 0.5\n[ucm]\nd_cri_mm = 2\n')
    assert tuned.lam == 0.5 and tuned.d_cri == pytest.approx(2e-3) and tuned.d_max == ref.d_max
    assert tuned.path is ref.path or tuned.path.length == pytest.approx(ref.path.length)
    assert tuned.paper is None and tuned.variants == {}  # the paper's sweep would override lam
    longer = loads('base = "paper-rcm-helix"\n[tool]\nkind = "straight"\nlength_mm = 120\n')
    assert longer.tool.length == pytest.approx(0.12)
    tip = longer.incision.actInv(longer.start.act(longer.tool.tip))
    assert tip == pytest.approx([0.0, -2e-3, 0.0], abs=1e-12)  # re-aligned on the new tool
    bad = tmp_path / "bad_base.toml"
    bad.write_text('base = "paper-rcm-helix"\n[ucm]\nd_max_mm = 0.5\n')
    with pytest.raises(ScenarioFileError, match=r"ucm\.d_max_mm: expected a distance > d_min = 1 mm, got 0\.5"):
        load_file(bad)


def test_run_table_and_explicit_start() -> None:
    text = MINIMAL + '[run]\nrobot = "panda"\nbackend = "hqp"\nsolver = "proxqp"\n'
    text += "[incision]\nposition_mm = [10, 0, 0]\nrpy_deg = [0, 0, 90]\n[start]\nposition_mm = [1, 2, 3]\n"
    sc, run = qpucm.scenario_file.loads_with_run(text)
    assert run == RunOptions(robot="panda", backend="hqp", solver="proxqp", projector="exact")
    assert sc.incision.translation == pytest.approx([0.01, 0.0, 0.0])
    assert sc.incision.rotation @ np.array([1.0, 0, 0]) == pytest.approx([0.0, 1.0, 0.0])
    assert sc.start.translation == pytest.approx([1e-3, 2e-3, 3e-3])


def test_csv_relative_to_the_file(tmp_path: pathlib.Path) -> None:
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "pts.csv").write_text("t_s,x_mm,y_mm,z_mm\n0,0,13,0\n1,1,13,0\n\n2,1,14,1\n")
    file = tmp_path / "sub" / "c.toml"
    file.write_text(MINIMAL.split("[[path]]")[0].replace('name = "t"\n', "") + CSV_SEGMENT.format(csv="pts.csv"))
    sc = load_file(file)
    assert sc.name == "c"
    assert sc.path.end == pytest.approx([1e-3, 14e-3, 1e-3])


@pytest.mark.parametrize(("case", "text", "field", "fragments"), BAD, ids=[b[0] for b in BAD])
def test_bad_files(tmp_path: pathlib.Path, case: str, text: str, field: str, fragments: list[str]) -> None:
    for csv_name, content in CSV_FILES.items():
        (tmp_path / csv_name).write_text(content)
    (tmp_path / "latin1.csv").write_bytes("x_mm,y_mm,z_mm\n0,13,0\n1,13,0,café\n".encode("latin-1"))
    (tmp_path / "font.ttf").write_text("not a font")
    file = tmp_path / "bad.toml"
    file.write_text(text.replace("{font}", str(tmp_path / "font.ttf")))
    with pytest.raises(ScenarioFileError) as info:
        load_file(file)
    err = info.value
    message = str(err)
    assert isinstance(err, ValueError) and isinstance(err, InvalidArgumentError)
    assert "\n" not in message
    assert message.startswith(f"{file}: {field}: expected "), message
    assert ", got " in message
    for fragment in fragments:
        assert fragment in message, (fragment, message)
    assert err.file == str(file) and err.field == field


def test_stack_table() -> None:
    sc = loads(
        MINIMAL + '[stack]\nsafe = [["rcm"], "path_following"]\non_robot = []\n[stack.hard]\nsafe = ["ucm_wall"]\n'
    )
    assert sc.stack["safe"] == (("rcm",), ("path_following",))
    assert sc.stack["inside"] == qpucm.PAPER_STACK["inside"]  # the keys not given are the paper's
    assert sc.stack.on_robot == () and sc.stack.hard == {"safe": ("ucm_wall",)}
    assert loads(MINIMAL).stack == qpucm.PAPER_STACK


def test_missing_file_and_loads_source(tmp_path: pathlib.Path) -> None:
    with pytest.raises(ScenarioFileError, match="nothing.toml: file: expected a readable"):
        load_file(tmp_path / "nothing.toml")
    with pytest.raises(ValueError, match=r"^mine\.toml: tool\.length_mm: expected a number > 0, got 0$"):
        loads(edit("length_mm = 100", "length_mm = 0"), source="mine.toml")


def test_readme_toml_blocks_load() -> None:
    text = (EXAMPLES / "README.md").read_text()
    blocks = text.split("```toml\n")[1:]
    assert len(blocks) >= 2
    for block in blocks:
        sc = loads(block.split("```")[0], source=str(EXAMPLES / "README.md"))
        assert isinstance(sc, qpucm.Scenario)
