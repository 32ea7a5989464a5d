"""Sweep specs: parsing, validation with one clear line per error, expansion into content-hashed cases."""

from __future__ import annotations

import hashlib
import pathlib

import pytest

from qpucm.scenario_file import ScenarioFileError
from qpucm.sweep import GRID_FIELDS, expand, load_spec, loads_spec
from qpucm.sweep.cases import parameter_points

EXAMPLES = pathlib.Path(__file__).resolve().parents[1] / "examples"

SPEC = """\
scenario = "paper-rcm-helix"
backends = ["projection", "hqp:daqp"]
robots = ["none"]
[grid]
lam = [0.1, 1.0, 10.0]
v_tis = [0.001, 0.002]
[random]
n = 4
seed = 0
beta = { low = -8.0, high = -2.0 }
"""


def test_the_issue_example_expands_to_the_full_factorial() -> None:
    spec = loads_spec(SPEC)
    assert spec.backends == ("projection:exact", "hqp:daqp") and spec.parameters == ("lam", "v_tis", "beta")
    cases = expand(spec)
    assert len(cases) == 2 * 3 * 2 * 4
    assert len({c.key for c in cases}) == len(cases) and len({c.seed for c in cases}) == len(cases)
    assert {c.params["lam"] for c in cases} == {0.1, 1.0, 10.0}
    betas = [p["beta"] for p in parameter_points(spec)]
    assert all(-8.0 <= b < -2.0 for b in betas) and len(set(betas)) == 4  # 4 draws, repeated for each grid point
    assert betas[:4] == betas[4:8]


def test_keys_are_stable_over_runs_and_machines() -> None:
    """A golden key: the SHA-256 of the canonical JSON, not Python's hash(); a change here breaks resumption."""
    spec = loads_spec('scenario = "paper-rcm-helix"\n[grid]\nlam = [0.1]\nduration = [6.0]\n')
    (case,) = expand(spec)
    assert case.params == {"lam": 0.1, "duration": 6.0}
    canonical = (
        '{"backend":"projection:exact","params":{"duration":6.0,"lam":0.1},'
        '"replicate":0,"robot":"none","scenario":"paper-rcm-helix"}'
    )
    digest = hashlib.sha256(canonical.encode()).hexdigest()
    assert (case.key, case.seed) == (digest[:16], int(digest[16:24], 16))
    assert case.key == "252b33b978bd4bb2"  # the same on every machine and Python run
    again = loads_spec('scenario = "paper-rcm-helix"\n[grid]\nduration = [6]\nlam = [0.1]\n')  # int, other order
    assert expand(again)[0].key == case.key


def test_random_draws_are_reproducible_and_depend_on_the_seed() -> None:
    draw = [c.params for c in expand(loads_spec(SPEC))]
    assert draw == [c.params for c in expand(loads_spec(SPEC))]
    other = [c.params for c in expand(loads_spec(SPEC.replace("seed = 0", "seed = 1")))]
    assert draw != other
    log = loads_spec('scenario = "paper-rcm-helix"\n[random]\nn = 50\nlam = { low = 0.1, high = 10.0, log = true }\n')
    lams = [c.params["lam"] for c in expand(log)]
    assert all(0.1 <= x < 10.0 for x in lams)
    assert 0.25 < sum(x < 1.0 for x in lams) / 50 < 0.75  # log-uniform: about half below the geometric mean


def test_replicates_differ_only_by_their_seed() -> None:
    cases = expand(loads_spec('scenario = "paper-rcm-helix"\nreplicates = 3\n[grid]\nlam = [1.0]\n'))
    assert [c.replicate for c in cases] == [0, 1, 2] and len({c.seed for c in cases}) == 3
    assert all(c.params == {"lam": 1.0} for c in cases)


def test_a_scenario_file_is_found_next_to_the_spec_and_hashed_by_content(tmp_path: pathlib.Path) -> None:
    text = (EXAMPLES / "helix.toml").read_text()
    (tmp_path / "helix.toml").write_text(text)
    (tmp_path / "s.toml").write_text('scenario = "helix.toml"\n[grid]\nlam = [1.0]\n')
    spec = load_spec(tmp_path / "s.toml")
    assert spec.scenario == str((tmp_path / "helix.toml").resolve())
    key = expand(spec)[0].key
    assert expand(spec)[0].scenario.startswith("file:helix:")
    (tmp_path / "helix.toml").write_text(text.replace("lam = 1.0 ", "lam = 2.0 "))
    assert expand(load_spec(tmp_path / "s.toml"))[0].key != key  # an edited scenario is another case


def test_the_example_spec_loads() -> None:
    spec = load_spec(EXAMPLES / "sweep_lam.toml")
    assert "lam" in spec.grid and len(expand(spec)) >= 6


BASE = 'scenario = "paper-rcm-helix"\n'
# (id, spec text, the message's start after "<string>: ", fragments)
BAD = [
    ("unknown-key", BASE + "backend = []\n", "backend: expected a known key", ["backends", "random"]),
    ("no-scenario", "[grid]\nlam = [1.0]\n", "scenario: expected a value (required)", []),
    ("unknown-scenario", 'scenario = "helix"\n', "scenario: expected a built-in scenario", ["paper-rcm-helix"]),
    ("missing-file", 'scenario = "nope.toml"\n', "scenario: expected a built-in scenario", ["existing file"]),
    ("bad-backend", BASE + 'backends = ["qp"]\n', "backends: expected entries projection[:paper]", ["'qp'"]),
    ("bad-solver", BASE + 'backends = ["hqp:gurobi"]\n', "backends: expected hqp:SOLVER", ["daqp", "'hqp:gurobi'"]),
    ("dup-backend", BASE + 'backends = ["projection", "projection:exact"]\n', "backends: expected distinct", []),
    ("bad-robot", BASE + 'robots = ["ur55"]\n', "robots: expected entries none, hexapod, panda, ur3", ["'ur55'"]),
    ("empty-robots", BASE + "robots = []\n", "robots: expected a non-empty array", []),
    ("replicates", BASE + "replicates = 0\n", "replicates: expected an integer >= 1", []),
    ("grid-field", BASE + "[grid]\nlamb = [1.0]\n", "grid.lamb: expected a Scenario field", ["lam", "v_tis", "mode"]),
    ("grid-tool", BASE + "[grid]\ntool = [1.0]\n", "grid.tool: expected a Scenario field", []),
    ("grid-scalar", BASE + "[grid]\nlam = 1.0\n", "grid.lam: expected a non-empty array", []),
    ("grid-type", BASE + '[grid]\nlam = [1.0, "2"]\n', "grid.lam: expected an array of finite numbers", []),
    ("grid-bool", BASE + "[grid]\nlam = [true]\n", "grid.lam: expected an array of finite numbers", []),
    ("grid-dup", BASE + "[grid]\nlam = [1.0, 1]\n", "grid.lam: expected distinct values", []),
    ("grid-range", BASE + "[grid]\nlam = [1.0, -1.0]\n", "grid.lam: expected a finite number > 0", ["case lam=-1"]),
    ("grid-mode", BASE + '[grid]\nmode = ["rcm", "bilateral"]\n', "grid.mode: expected one of", ["bilateral"]),
    (
        "grid-radii",
        BASE + "[grid]\nd_max = [0.002]\n",
        "grid.d_max: expected a distance <= d_cri",
        ["case d_max=0.002"],
    ),
    (
        "grid-radii-both",
        BASE + "[grid]\nd_max = [0.002]\nd_cri = [0.003, 0.0015]\n",
        "grid.d_cri: expected a distance >= d_max = 0.002 m",
        ["case d_max=0.002, d_cri=0.0015"],
    ),
    # plausibility (item 6) at spec load, before any case runs: dt = [1e-12] hung the sweep
    (
        "grid-dt",
        BASE + "[grid]\nlam = [1.0, 2.0]\ndt = [0.01, 1e-12]\n",
        "grid.dt: expected a control period",
        ["in [1e-05, 1] s (in the case lam=1, dt=1e-12)"],
    ),
    ("grid-v_tis", BASE + "[grid]\nv_tis = [1.5]\n", "grid.v_tis: expected a tissue speed <= 0.1 m/s", ["mm/s"]),
    ("grid-steps", BASE + "[grid]\ndt = [1e-5]\nduration = [1000.0]\n", "grid.duration: expected a time limit", []),
    ("random-dt", BASE + "[random]\nn = 2\ndt = { low = 1e-12, high = 0.01 }\n", "random.dt.low: expected a range", []),
    ("random-lam", BASE + "[random]\nn = 2\nlam = { low = 1, high = 1e308 }\n", "random.lam.high", ["<= 1000 1/s"]),
    (
        "random-n",
        BASE + "[random]\nn = 0\nbeta = { low = -8.0, high = -2.0 }\n",
        "random.n: expected an integer >= 1",
        [],
    ),
    ("random-no-n", BASE + "[random]\nbeta = { low = -8.0, high = -2.0 }\n", "random.n: expected a value", []),
    (
        "random-field",
        BASE + "[random]\nn = 2\nbetta = { low = 1, high = 2 }\n",
        "random.betta: expected n, seed",
        ["beta"],
    ),
    ("random-mode", BASE + "[random]\nn = 2\nmode = { low = 1, high = 2 }\n", "random.mode: expected n, seed", []),
    (
        "random-order",
        BASE + "[random]\nn = 2\nbeta = { low = -2, high = -8 }\n",
        "random.beta.high: expected a number > low",
        [],
    ),
    (
        "random-inf",
        BASE + "[random]\nn = 2\nbeta = { low = -inf, high = -2 }\n",
        "random.beta.low: expected a number",
        [],
    ),
    ("random-key", BASE + "[random]\nn = 2\nbeta = { lo = -8, high = -2 }\n", "random.beta.lo: expected a key", []),
    ("random-table", BASE + "[random]\nn = 2\nbeta = [-8, -2]\n", "random.beta: expected a table", []),
    (
        "random-log",
        BASE + "[random]\nn = 2\nlam = { low = 0, high = 1, log = true }\n",
        "random.lam.low: expected a number > 0",
        [],
    ),
    (
        "random-ends",
        BASE + "[random]\nn = 2\nbeta = { low = -2, high = 1 }\n",
        "random.beta.high: expected a range",
        ["< 0"],
    ),
    ("random-empty", BASE + "[random]\nn = 2\n", "random.n: expected at least one field", []),
    (
        "both",
        BASE + "[grid]\nlam = [1.0]\n[random]\nn = 2\nlam = { low = 1, high = 2 }\n",
        "random.lam: expected a field not also",
        [],
    ),
    ("syntax", BASE + "[grid\n", "line 2: expected valid TOML", []),
]


@pytest.mark.parametrize(("text", "start", "fragments"), [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_bad_specs_give_one_line_naming_the_field(text: str, start: str, fragments: list[str]) -> None:
    with pytest.raises(ScenarioFileError) as info:
        loads_spec(text)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"<string>: {start}"), message
    for fragment in fragments:
        assert fragment in message, message


def test_every_grid_field_is_a_scenario_field() -> None:
    import dataclasses

    from qpucm import Scenario

    names = {f.name for f in dataclasses.fields(Scenario)}
    assert set(GRID_FIELDS) <= names and {"lam", "v_tis", "beta", "mode"} <= set(GRID_FIELDS)


def test_the_readme_spec_is_valid() -> None:
    readme = (EXAMPLES.parent / "README.md").read_text(encoding="utf-8")
    block = readme.split("## Sweeps", 1)[1].split("```toml\n", 1)[1].split("```", 1)[0]
    spec = loads_spec(block)
    assert len(expand(spec)) == 2 * 5 * 3 * 200


def _values(n: int, start: float, step: float) -> str:
    return "[" + ", ".join(f"{start + i * step:.9g}" for i in range(n)) + "]"


def test_a_grid_of_10_7_cases_is_refused_within_a_second_before_anything_is_expanded() -> None:
    """It used 3.5 GB and died with an empty MemoryError."""
    import time
    import tracemalloc

    text = BASE + f"[grid]\nlam = {_values(10_000, 0.1, 1e-4)}\nv_tis = {_values(1_000, 1e-3, 1e-6)}\n"
    tracemalloc.start()
    t0 = time.perf_counter()
    with pytest.raises(ScenarioFileError) as info:
        loads_spec(text)
    seconds = time.perf_counter() - t0
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert str(info.value) == (
        "<string>: grid: expected at most 10^6 cases (qpucm sweep --max-cases N raises the limit), not "
        "1 (backends) x 1 (robots) x 10000000 (grid) x 1 (random.n) x 1 (replicates) cases, got 10000000"
    )
    assert seconds < 1.0 and peak < 50e6, (seconds, peak)


@pytest.mark.parametrize(
    ("text", "field"),
    [
        (BASE + "[random]\nn = 1000000000000\nbeta = { low = -8.0, high = -2.0 }\n", "random.n"),
        (BASE + "replicates = " + "9" * 400 + "\n", "replicates"),
    ],
    ids=["draws", "replicates"],
)
def test_huge_draws_or_replicates_are_refused_naming_the_key(text: str, field: str) -> None:
    with pytest.raises(ScenarioFileError, match=rf"^<string>: {field}: expected at most 10\^6 cases"):
        loads_spec(text)


def test_max_cases_raises_or_lowers_the_limit() -> None:
    text = BASE + "[grid]\nlam = [0.1, 1.0, 10.0]\n"
    with pytest.raises(ScenarioFileError, match=r"grid: expected at most 2 cases"):
        loads_spec(text, max_cases=2)
    spec = loads_spec(text, max_cases=3)
    assert spec.cases == 3 and len(expand(spec)) == 3
    import dataclasses

    from qpucm.errors import InvalidArgumentError

    with pytest.raises(InvalidArgumentError, match=r"^--max-cases: expected at most 2 cases to expand"):
        expand(dataclasses.replace(spec, max_cases=2))  # a spec built in code is counted too
    with pytest.raises(InvalidArgumentError, match=r"^--max-cases: expected an integer >= 1"):
        loads_spec(text, max_cases=0)


def test_a_sweep_of_10_5_points_is_checked_in_seconds() -> None:
    import time

    text = BASE + f"[grid]\nlam = {_values(1_000, 0.1, 1e-3)}\nv_tis = {_values(100, 1e-3, 1e-5)}\nd_max = [0.0012]\n"
    t0 = time.perf_counter()
    spec = loads_spec(text)
    assert spec.cases == 100_000 and time.perf_counter() - t0 < 3.0
