"""The command line, through ``python -m qpucm`` in a subprocess."""

from __future__ import annotations

import json
import pathlib
import subprocess
import sys

# the console script installed beside this interpreter (pip install -e .), else the module
_SCRIPT = pathlib.Path(sys.executable).with_name("qpucm")
_COMMAND = [str(_SCRIPT)] if _SCRIPT.is_file() else [sys.executable, "-m", "qpucm"]


def _qpucm(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*_COMMAND, *args], capture_output=True, text=True, timeout=300)


def test_list_names_every_scenario() -> None:
    out = _qpucm("list")
    assert out.returncode == 0
    for name in ("paper-outside", "paper-rcm-helix", "paper-ucm-murocs", "bench-ucm-spiral-curved"):
        assert name in out.stdout


def test_run_prints_the_table_and_writes_metrics_and_plots(tmp_path: pathlib.Path) -> None:
    out = _qpucm("run", "paper-rcm-helix", "--single", "--out", str(tmp_path))
    assert out.returncode == 0, out.stderr
    assert "ours / paper" in out.stdout and "Table II" in out.stdout
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["completed"] and metrics["pf_mm"]["median"] < 0.01
    for png in ("path_3d.png", "errors.png"):
        assert (tmp_path / png).stat().st_size > 10_000


def test_run_sweeps_the_paper_parameter_into_sub_folders(tmp_path: pathlib.Path) -> None:
    out = _qpucm("run", "paper-rcm-helix", "--duration", "3", "--out", str(tmp_path))
    assert out.returncode == 1  # a 3 s run does not reach the end of the path
    assert sorted(p.name for p in tmp_path.iterdir()) == ["lam=0.1", "lam=1", "lam=10"]


def test_bad_input_is_one_line_and_exit_code_2(tmp_path: pathlib.Path) -> None:
    out = _qpucm("run", "no-such-scenario", "--out", str(tmp_path))
    assert out.returncode == 2
    assert out.stderr.strip().startswith("qpucm: error: name: expected one of")
    assert "Traceback" not in out.stderr
    out = _qpucm("run", "--beta", "2", "--single", "--out", str(tmp_path))
    assert out.returncode == 2 and "beta: expected" in out.stderr


def test_run_on_a_robot_writes_the_time_series_and_the_joint_plot(tmp_path: pathlib.Path) -> None:
    out = _qpucm("run", "bench-rcm-spiral", "--backend", "hqp", "--robot", "panda", "--out", str(tmp_path))
    assert out.returncode == 0, out.stderr
    assert "step" in out.stderr  # the progress bar
    header = (tmp_path / "timeseries.csv").read_text().splitlines()[0].split(",")
    for column in ("t_s", "rcm_angle_deg", "d_pf_mm", "tip_x_mm", "q0", "dq6"):
        assert column in header
    assert (tmp_path / "joints.png").stat().st_size > 10_000


def test_compare_puts_backends_side_by_side(tmp_path: pathlib.Path) -> None:
    out = _qpucm(
        "compare", "bench-rcm-spiral", "--backends", "projection,projection:paper,hqp:quadprog", "--out", str(tmp_path)
    )
    assert out.returncode == 1  # the paper's projector does not reach the end of the spiral
    for label in ("[exact]", "[paper]", "[hqp:quadprog]"):
        assert label in out.stdout
    assert json.loads((tmp_path / "compare.json").read_text()).keys() == {
        "projection:exact",
        "projection:paper",
        "hqp:quadprog",
    }
    assert (tmp_path / "compare_errors.png").stat().st_size > 10_000


def test_bad_backend_list_is_exit_code_2_and_debug_shows_the_traceback(tmp_path: pathlib.Path) -> None:
    out = _qpucm("compare", "bench-rcm-spiral", "--backends", "magic", "--out", str(tmp_path))
    assert out.returncode == 2 and "Traceback" not in out.stderr and "--backends: expected" in out.stderr
    out = _qpucm("--debug", "compare", "bench-rcm-spiral", "--backends", "magic", "--out", str(tmp_path))
    assert out.returncode == 2 and "Traceback" in out.stderr


def test_every_command_has_help() -> None:
    for command in ([], ["list"], ["run"], ["compare"], ["view"], ["tables"], ["sweep"]):
        out = _qpucm(*command, "--help")
        assert out.returncode == 0 and "usage: qpucm" in out.stdout


def test_tables_prints_markdown_beside_the_paper() -> None:
    out = _qpucm("tables", "--scenario", "bench-rcm-spiral", "--projector", "exact")
    assert out.returncode == 0, out.stderr
    assert "| bench-rcm-spiral [exact] |" in out.stdout and "Section 7.2" in out.stdout


def test_a_scenario_file_with_a_wrong_field_is_one_line_and_exit_code_2(tmp_path: pathlib.Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text(
        'name = "bad"\n[tool]\nkind = "straight"\nlength_mm = -5\n[[path]]\nkind = "line"\nend_mm = [0, 5, 0]\n'
    )
    out = _qpucm("run", str(bad), "--out", str(tmp_path / "out"))
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "bad.toml" in lines[0] and "length_mm" in lines[0] and "expected" in lines[0]
