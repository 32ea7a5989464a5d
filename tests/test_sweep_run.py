"""Sweeps on the local process pool: records, resumption after a crash, failing cases, the CLI."""

from __future__ import annotations

import csv
import dataclasses
import os
import pathlib
import signal
import subprocess
import sys
import time

import pytest
from sweep_helpers import COMMAND, qpucm, records, results, spec_text

import qpucm as q
from qpucm.errors import InvalidArgumentError
from qpucm.sweep import expand, loads_spec, run_sweep
from qpucm.sweep.runner import dask_client
from qpucm.sweep.store import locked, write_atomic
from qpucm.sweep.worker import run_case


def test_a_case_record_holds_the_simulation_metrics_and_the_versions() -> None:
    spec = loads_spec(spec_text("[1.0]"))
    (case,) = expand(spec)
    record = run_case(case, q.scenarios.load("paper-rcm-helix"))
    direct = q.simulate(q.scenarios.load("paper-rcm-helix", lam=1.0, duration=6.0))
    assert record["status"] == "ok" and record["error"] is None
    assert record["metrics"] == direct.metrics and record["metrics"]["inside_steps"] > 0
    assert (record["key"], record["seed"], record["params"]) == (case.key, case.seed, {"lam": 1.0, "duration": 6.0})
    for package in ("qpucm", "pin", "daqp", "proxsuite", "osqp", "quadprog", "python"):
        assert record["versions"][package] not in ("", "-"), package


def test_a_case_that_raises_is_recorded_with_its_error_and_the_sweep_goes_on(tmp_path: pathlib.Path) -> None:
    spec = loads_spec(spec_text("[1.0]", duration=2.0))
    # lam = -1 passes no validation; built in code, it reaches the worker and raises there
    bad = dataclasses.replace(spec, grid={"lam": (-1.0, 1.0), "duration": (2.0,)})
    outcome = run_sweep(bad, tmp_path, workers=1, progress=False)
    assert (outcome.total, outcome.ran, outcome.failed) == (2, 2, 1)
    by_lam = {r["params"]["lam"]: r for r in records(tmp_path).values()}
    assert by_lam[1.0]["status"] == "ok"
    assert by_lam[-1.0]["status"] == "failed" and by_lam[-1.0]["metrics"] is None
    assert by_lam[-1.0]["error"].startswith("InvalidArgumentError: lam: expected a finite number > 0")
    again = run_sweep(bad, tmp_path, workers=1, progress=False)  # a failed case is done: not rerun ...
    assert (again.ran, again.skipped, again.failed) == (0, 2, 1)
    retry = run_sweep(bad, tmp_path, workers=1, progress=False, retry_failed=True)  # ... unless asked
    assert (retry.ran, retry.skipped, retry.failed) == (1, 1, 1)


def test_an_interrupted_sweep_resumes_and_ends_with_every_case_exactly_once(tmp_path: pathlib.Path) -> None:
    lams = "[" + ", ".join(f"{0.5 + 0.1 * i:.1f}" for i in range(8)) + "]"
    spec, out = tmp_path / "spec.toml", tmp_path / "out"
    spec.write_text(spec_text(lams, duration=4.0))
    # a crash: the whole process group (the CLI and its pool) killed with SIGKILL, mid-sweep
    proc = subprocess.Popen(
        [*COMMAND, "sweep", str(spec), "--out", str(out), "--workers", "1"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 90
        while len(list((out / "cases").glob("*.json"))) < 3 and time.monotonic() < deadline:
            time.sleep(0.05)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    before = {p.name: p.stat().st_mtime_ns for p in (out / "cases").glob("*.json")}
    assert 3 <= len(before) < 8, "killed mid-sweep"
    assert not (out / "results.csv").exists()
    # a half-written temp file, as a crash during a write leaves it, is ignored, then removed
    (out / "cases" / ".deadbeefdeadbeef.x1.tmp").write_text('{"key": "deadbe')
    rerun = qpucm("sweep", str(spec), "--out", str(out), "--workers", "2")
    assert rerun.returncode == 0, rerun.stderr
    assert not list(out.rglob("*.tmp"))
    assert f"8 cases: {8 - len(before)} run now, {len(before)} already recorded (skipped), 0 failed" in rerun.stdout
    after = records(out)
    assert sorted(after) == sorted(c.key for c in expand(loads_spec(spec.read_text(), str(spec))))
    assert {p.name: p.stat().st_mtime_ns for p in (out / "cases").glob("*.json") if p.name in before} == before
    with open(out / "results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert sorted(r["key"] for r in rows) == sorted(after) and all(r["status"] == "ok" for r in rows)
    assert sorted(float(r["lam"]) for r in rows) == [round(0.5 + 0.1 * i, 1) for i in range(8)]
    # and once more: nothing left to do
    third = qpucm("sweep", str(spec), "--out", str(out))
    assert third.returncode == 0 and "0 run now, 8 already recorded" in third.stdout


def test_the_same_sweep_gives_the_same_records_on_1_and_2_workers(tmp_path: pathlib.Path) -> None:
    spec = loads_spec(spec_text("[0.1, 10.0]", backends='["projection", "hqp:daqp"]'))
    run_sweep(spec, tmp_path / "one", workers=1, progress=False)
    run_sweep(spec, tmp_path / "two", workers=2, progress=False)
    assert results(tmp_path / "one") == results(tmp_path / "two") and len(results(tmp_path / "one")) == 4


def test_atomic_write_leaves_the_old_file_and_no_temp_file_when_it_fails(
    tmp_path: pathlib.Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    target = tmp_path / "r.json"
    target.write_text("old")

    def crash(src: str, dst: str) -> None:
        raise OSError("disk gone")

    monkeypatch.setattr(os, "replace", crash)
    with pytest.raises(OSError, match="disk gone"):
        write_atomic(target, "new")
    assert target.read_text() == "old" and [p.name for p in tmp_path.iterdir()] == ["r.json"]
    monkeypatch.undo()
    write_atomic(target, "new")
    assert target.read_text() == "new" and [p.name for p in tmp_path.iterdir()] == ["r.json"]


def test_bad_workers_and_dask_options() -> None:
    spec = loads_spec(spec_text("[1.0]"))
    with pytest.raises(InvalidArgumentError, match="--workers: expected an integer >= 1"):
        run_sweep(spec, "unused", workers=0)
    with pytest.raises(InvalidArgumentError, match="--workers: expected no --workers with --dask"):
        run_sweep(spec, "unused", workers=2, dask="tcp://127.0.0.1:1")


def test_cli_bad_spec_is_one_line_and_exit_code_2(tmp_path: pathlib.Path) -> None:
    spec = tmp_path / "s.toml"
    spec.write_text(spec_text("[1.0, -1.0]"))
    out = qpucm("sweep", str(spec), "--out", str(tmp_path / "out"))
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert (
        out.stderr.strip()
        == f"qpucm: error: {spec}: grid.lam: expected a finite number > 0 (in the case lam=-1, duration=6), got -1.0"
    )
    out = qpucm("sweep", str(spec))
    assert out.returncode == 2 and "sweep: expected SPEC --out DIR (run a sweep) or --report DIR" in out.stderr
    out = qpucm("sweep", "--report", str(tmp_path))
    assert out.returncode == 2 and "--report: expected a folder written by 'qpucm sweep'" in out.stderr


def test_cli_dask_unreachable_and_dask_missing(tmp_path: pathlib.Path) -> None:
    spec = tmp_path / "s.toml"
    spec.write_text(spec_text("[1.0]"))
    with pytest.raises(InvalidArgumentError, match="--dask: expected the address of a running Dask scheduler"):
        dask_client("tcp://127.0.0.1:9", timeout=0.5)
    # without the optional dependency: say how to install it (distributed hidden from the import system)
    hide = "import sys; sys.modules['distributed'] = None; from qpucm.cli import main; sys.exit(main())"
    args = ["sweep", str(spec), "--out", str(tmp_path / "out"), "--dask", "tcp://127.0.0.1:9"]
    out = subprocess.run([sys.executable, "-c", hide, *args], capture_output=True, text=True, timeout=60)
    assert out.returncode == 2, out.stderr
    assert "--dask: expected the optional dependency dask.distributed (pip install 'qpucm[dask]')" in out.stderr


def test_ctrl_c_stops_with_exit_code_130_and_every_finished_case_recorded(tmp_path: pathlib.Path) -> None:
    spec, out = tmp_path / "spec.toml", tmp_path / "out"
    spec.write_text(spec_text("[" + ", ".join(f"{0.5 + 0.1 * i:.1f}" for i in range(6)) + "]", duration=4.0))
    proc = subprocess.Popen(
        [*COMMAND, "sweep", str(spec), "--out", str(out), "--workers", "1"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 90
    while len(list((out / "cases").glob("*.json"))) < 2 and time.monotonic() < deadline:
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    done = len(records(out))
    assert f"qpucm: interrupted: {done} of 6 cases recorded in {out}; run the same command again" in stderr
    assert 2 <= done < 6 and "Traceback" not in stderr
    rerun = qpucm("sweep", str(spec), "--out", str(out), "--workers", "1")
    assert rerun.returncode == 0 and f"{6 - done} run now, {done} already recorded" in rerun.stdout


def test_stale_temp_files_are_removed_on_resume_and_a_second_sweep_in_the_folder_is_refused(
    tmp_path: pathlib.Path,
) -> None:
    spec = loads_spec(spec_text("[1.0]", duration=2.0))
    (tmp_path / "cases").mkdir()
    stale = [tmp_path / "cases" / ".0123456789abcdef.k2j4.tmp", tmp_path / ".results.x9.tmp", tmp_path / ".sweep.a.tmp"]
    for path in stale:
        path.write_text("half a record")
    outcome = run_sweep(spec, tmp_path, workers=1, progress=False)
    assert outcome.ran == 1 and not list(tmp_path.rglob("*.tmp"))
    with locked(tmp_path), pytest.raises(InvalidArgumentError, match="^--out: expected a folder no other sweep"):
        run_sweep(spec, tmp_path, workers=1, progress=False)
    assert run_sweep(spec, tmp_path, workers=1, progress=False).skipped == 1  # the lock is released


def test_cli_out_naming_a_file_and_max_cases_are_exit_code_2(tmp_path: pathlib.Path) -> None:
    spec, file = tmp_path / "s.toml", tmp_path / "taken.txt"
    spec.write_text(spec_text("[1.0, 2.0, 3.0]"))
    file.write_text("not a folder")
    out = qpucm("sweep", str(spec), "--out", str(file))
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert out.stderr.strip() == (
        "qpucm: error: --out: expected a folder for the sweep's records (new or an earlier one), not a file, "
        f"got '{file}'"
    )
    out = qpucm("sweep", str(spec), "--out", str(file / "sub"))
    assert out.returncode == 2 and "--out: expected a folder that can be created" in out.stderr
    out = qpucm("sweep", str(spec), "--out", str(tmp_path / "out"), "--max-cases", "2")
    assert out.returncode == 2 and f"{spec}: grid: expected at most 2 cases" in out.stderr
    assert not (tmp_path / "out").exists()  # refused before anything is written


def _children(pid: int) -> list[int]:
    """The processes whose parent is ``pid`` (Linux /proc)."""
    found = []
    for stat in pathlib.Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            found.append(int(stat.parent.name))
    return found


def _alive(pid: int) -> bool:
    try:
        state = pathlib.Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="finds the workers in /proc")
def test_the_pool_workers_exit_within_seconds_when_the_sweep_is_killed_with_sigkill(tmp_path: pathlib.Path) -> None:
    """Orphaned workers stayed, 385 MB each, until their case ended; a case here lasts about a minute."""
    spec, out = tmp_path / "spec.toml", tmp_path / "out"
    spec.write_text(spec_text("[0.5, 1.0, 2.0, 4.0]", duration=60.0) + "dt = [1e-4]\n")
    proc = subprocess.Popen(
        [*COMMAND, "sweep", str(spec), "--out", str(out), "--workers", "2"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    workers: list[int] = []
    try:
        deadline = time.monotonic() + 60
        while len(workers) < 2 and time.monotonic() < deadline:
            workers = [
                p for p in _children(proc.pid) if b"spawn_main" in pathlib.Path(f"/proc/{p}/cmdline").read_bytes()
            ]
            time.sleep(0.1)
        assert len(workers) == 2, "the pool started"
        time.sleep(4.0)  # the workers import qpucm and start their cases
        assert not list((out / "cases").glob("*.json")), "the cases are still running"
        os.kill(proc.pid, signal.SIGKILL)  # the sweep only, not its process group
        proc.wait()
        t0 = time.monotonic()
        while any(map(_alive, workers)) and time.monotonic() - t0 < 10:
            time.sleep(0.05)
        seconds = time.monotonic() - t0
        assert not any(map(_alive, workers)), f"workers still alive {seconds:.1f} s after the sweep was killed"
        assert seconds < 3.0, seconds
    finally:
        for pid in workers:
            if _alive(pid):
                os.kill(pid, signal.SIGKILL)
