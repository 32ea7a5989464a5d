"""The command line, through ``python -m qpucm`` in a subprocess."""

from __future__ import annotations

import dataclasses
import json
import pathlib
import re
import shlex
import subprocess
import sys

import numpy as np
import pytest

import qpucm
from qpucm.cli import main, why_not_done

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
    assert out.returncode == 1  # a 3 s run does not reach the end of the path: each run says why, in one line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["lam=0.1", "lam=1", "lam=10"]
    why = [line for line in out.stderr.splitlines() if "did not reach the end of its path" in line]
    assert [line.split(" did not")[0] for line in why] == [
        f"qpucm: paper-rcm-helix lam={v}" for v in ("0.1", "1", "10")
    ]
    assert all("time limit 3 s reached" in line and "--duration" in line for line in why), why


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
    assert "59.1/59.1 mm of the path" in out.stderr  # the progress bar, over the path
    header = (tmp_path / "timeseries.csv").read_text().splitlines()[0].split(",")
    for column in ("t_s", "rcm_angle_deg", "d_pf_mm", "tip_x_mm", "q0", "dq6"):
        assert column in header
    assert (tmp_path / "joints.png").stat().st_size > 10_000


def _readme_compare() -> list[str]:
    """The README's ``qpucm compare`` example, as arguments."""
    readme = (pathlib.Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
    (line,) = re.findall(r"^qpucm compare .*$", readme, flags=re.M)
    return shlex.split(line.split("#")[0])[1:]


def test_compare_puts_backends_side_by_side(tmp_path: pathlib.Path) -> None:
    args = _readme_compare()
    assert args == ["compare", "bench-rcm-spiral", "--backends", "projection,projection:paper,hqp:quadprog"]
    out = _qpucm(*args, "--out", str(tmp_path))
    # the README's example: the paper's projector stalls on the spiral, the controller stops it and says why
    assert out.returncode == 3
    (why,) = [line for line in out.stderr.splitlines() if "did not reach" in line]
    assert why.startswith("qpucm: bench-rcm-spiral with projection:paper did not reach the end of its path: ")
    assert "stalled: no progress for 5 s (inside, at 40.03 of 59.07 mm of the path)" in why, why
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


def test_overrides_are_in_the_scenario_files_units_and_help_says_so(
    tmp_path: pathlib.Path, capsys: pytest.CaptureFixture[str]
) -> None:
    for command in ("run", "drive"):
        with pytest.raises(SystemExit):
            main([command, "--help"])
        text = " ".join(capsys.readouterr().out.split())
        for option, unit in (("--v-tis", "mm/s"), ("--d-min", "mm"), ("--d-cri", "mm"), ("--angle-tolerance", "deg")):
            assert re.search(rf"{option} \S+ .*?\[{unit}\]", text), (command, option)
    run_dir = tmp_path / "run"
    args = ["run", "paper-rcm-helix", "--single", "--v-tis", "3", "--d-min", "0.5", "--duration", "0.3"]
    assert main([*args, "--out", str(run_dir)]) == 1
    overrides = json.loads((run_dir / "run.json").read_text())["overrides"]
    assert overrides == pytest.approx({"v_tis": 0.003, "d_min": 0.0005, "duration": 0.3})  # recorded in SI
    err = capsys.readouterr().err
    assert "0.0/42.0 mm of the path" in err  # the progress bar counts the path, not the steps
    assert "ucm_lateral_mm" not in json.loads((run_dir / "metrics.json").read_text())  # an RCM run
    assert main(["run", "paper-rcm-helix", "--single", "--beta", "2", "--out", str(run_dir)]) == 2
    assert "--beta: expected a finite number < 0, got 2 1/s" in capsys.readouterr().err


def test_the_progress_callback_gets_the_arc_length_and_the_path_length() -> None:
    sc = qpucm.scenarios.load("bench-rcm-spiral")
    calls: list[tuple[float, float]] = []
    r = qpucm.simulate(sc, progress=lambda s, length: calls.append((s, length)))
    assert r.completed and len(calls) == len(r.trajectory)
    assert {length for _, length in calls} == {sc.path.length}
    assert calls[0][0] == 0.0 and calls[-1][0] == pytest.approx(sc.path.length, abs=1e-6)


def test_version_and_argparse_errors_are_one_line_and_a_hint(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0 and capsys.readouterr().out == f"qpucm {qpucm.__version__}\n"
    for argv, error, hint in (
        (["run", "--lamm", "2"], "qpucm run: error: unrecognized arguments: --lamm", "did you mean --lam?"),
        (["rn"], "qpucm: error: argument command: invalid choice: 'rn'", "did you mean run?"),
        (["view"], "qpucm view: error: the following arguments are required: run_dir", "'qpucm view --help'"),
    ):
        with pytest.raises(SystemExit) as info:
            main(argv)
        lines = capsys.readouterr().err.splitlines()
        assert info.value.code == 2 and len(lines) == 2, lines
        assert lines[0].startswith(error) and lines[1].startswith("hint: ") and hint in lines[1], lines


def test_view_finds_the_run_under_a_folder_or_lists_them(
    tmp_path: pathlib.Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    assert main(["run", "bench-rcm-spiral", "--duration", "0.5", "--out", str(out / "a")]) == 1
    html = tmp_path / "replay.html"
    capsys.readouterr()
    assert main(["view", str(out), "--html", str(html)]) == 0  # the one run under out/
    printed = capsys.readouterr().out
    assert html.stat().st_size > 10_000 and str(out / "a") in printed
    assert "http" not in printed  # the viewer's server ends with the command: no URL to a dead server
    assert main(["run", "bench-rcm-spiral", "--duration", "0.5", "--out", str(out / "b")]) == 1
    capsys.readouterr()
    assert main(["view", str(out), "--html", str(html)]) == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert "holds 2" in line and str(out / "a") in line and str(out / "b") in line
    assert main(["view", str(tmp_path / "nothing")]) == 2


@pytest.fixture(scope="module")
def short_runs() -> dict[str, qpucm.Result]:
    return {
        "rcm": qpucm.simulate(qpucm.scenarios.load("bench-rcm-spiral", duration=8.0), robot="hexapod"),
        "ucm": qpucm.simulate(qpucm.scenarios.load("bench-ucm-spiral-straight", duration=4.0)),
    }


def _with(r: qpucm.Result, metrics: dict[str, object] | None = None, **columns: np.ndarray) -> qpucm.Result:
    return dataclasses.replace(
        r, trajectory=dataclasses.replace(r.trajectory, **columns), metrics={**r.metrics, **(metrics or {})}
    )


def test_why_a_run_did_not_reach_the_end_of_its_path(short_runs: dict[str, qpucm.Result]) -> None:
    rcm, ucm = short_runs["rcm"], short_runs["ucm"]
    assert not rcm.completed and rcm.robot is not None
    why = why_not_done(rcm)
    assert why.startswith("time limit 8 s reached at ") and "mm of the path (" in why and "\n" not in why
    stopped = _with(rcm, {"outcome": "stalled", "stop_reason": "no path progress for 5 s"})
    assert why_not_done(stopped) == "stalled: no path progress for 5 s"  # the run's own reason first
    tr = rcm.trajectory
    still = np.where(tr.t > 6.0, tr.progress[np.searchsorted(tr.t, 6.0)], tr.progress)
    assert "stalled: no path progress for the last 2 s" in why_not_done(_with(rcm, progress=still))
    q = tr.q.copy()
    q[-1, 2] = rcm.robot.q_max[2]
    assert f"joint {rcm.robot.model.names[3]} at its upper limit" in why_not_done(_with(rcm, q=q))
    region = ucm.trajectory.region.astype("<U8")
    region[-1] = "critical"
    assert "the tool against the UCM wall" in why_not_done(_with(ucm, region=region))


def test_an_rcm_run_reports_no_lateral_error(short_runs: dict[str, qpucm.Result]) -> None:
    from qpucm.metrics import compute_metrics, for_mode

    r = short_runs["rcm"]
    rcm = compute_metrics(r.trajectory, r.completed, r.robot, mode="rcm")
    ended = {"outcome", "stop_reason", "fault_steps"}  # how the run ended: simulate's (sim.run_outcome)
    assert set(rcm) == set(r.metrics) - {"ucm_lateral_mm"} - ended
    assert rcm == {k: v for k, v in for_mode(r.metrics, "rcm").items() if k not in ended}
    every = compute_metrics(r.trajectory, r.completed, r.robot, mode="ucm")
    assert every == {k: r.metrics[k] for k in every}
    with pytest.raises(ValueError, match="mode"):
        for_mode(r.metrics, "rcn")


def test_a_stalled_run_exits_3_and_says_why(tmp_path: pathlib.Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A slow approach (gamma 0.01 / s) with a stall time of 0.5 s: the controller stops the run."""
    args = ["run", "paper-rcm-helix", "--single", "--gamma", "0.01", "--stall-time", "0.5", "--out", str(tmp_path)]
    assert main(args) == 3
    err = capsys.readouterr().err
    assert "did not reach the end of its path: stalled: no progress for 0.5 s (outside, the tip " in err, err
    assert json.loads((tmp_path / "metrics.json").read_text())["outcome"] == "stalled"
