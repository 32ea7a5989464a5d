"""Sweeps on a real dask.distributed cluster on loopback: the same records as the local pool, and
a worker killed mid-sweep loses no case."""

from __future__ import annotations

import dataclasses
import json
import os
import pathlib
import signal
import subprocess
import sys
import time
from collections.abc import Iterator

import distributed  # in the dev extra: these tests run in CI, never skipped
import pytest
from sweep_helpers import COMMAND, records, results, spec_text

from qpucm.sweep import expand, loads_spec, run_sweep


@pytest.fixture(scope="module")
def cluster() -> Iterator[str]:
    """A LocalCluster of two single-threaded worker processes; yields the scheduler's address."""
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
    ) as c:
        yield c.scheduler_address


def test_the_same_sweep_gives_identical_records_on_the_local_pool_and_on_dask(
    tmp_path: pathlib.Path, cluster: str
) -> None:
    spec = loads_spec(spec_text("[0.1, 1.0, 10.0]", backends='["projection", "hqp:daqp"]'))
    # and one case that raises on the worker (lam = -1 passes no validation when built in code)
    spec = dataclasses.replace(spec, grid={**spec.grid, "lam": (*spec.grid["lam"], -1.0)})
    local = run_sweep(spec, tmp_path / "local", workers=2, progress=False)
    dask = run_sweep(spec, tmp_path / "dask", dask=cluster, progress=False)
    assert (local.ran, local.failed) == (dask.ran, dask.failed) == (8, 2)
    assert results(tmp_path / "local") == results(tmp_path / "dask")  # every metric, the same floats
    ran_on = {r["run"]["pid"] for r in records(tmp_path / "dask").values()}
    assert len(ran_on) == 2 and os.getpid() not in ran_on  # on both workers, not in this process
    assert (tmp_path / "local" / "results.csv").read_text().count("\n") == 9


def _start(args: list[str], log: pathlib.Path) -> subprocess.Popen[bytes]:
    with open(log, "wb") as f:
        return subprocess.Popen([sys.executable, "-m", *args], stdout=f, stderr=subprocess.STDOUT)


def test_a_worker_killed_mid_sweep_loses_no_case(tmp_path: pathlib.Path) -> None:
    """A scheduler and two workers (no nanny: a killed worker stays dead) started here; the sweep
    runs through the console script; one worker is killed with SIGKILL while it runs cases."""
    scheduler_file = tmp_path / "scheduler.json"
    procs = [
        _start(
            [
                "distributed.cli.dask_scheduler",
                "--host",
                "127.0.0.1",
                "--port",
                "0",
                "--no-dashboard",
                "--scheduler-file",
                str(scheduler_file),
            ],
            tmp_path / "scheduler.log",
        )
    ]
    sweep = None
    try:
        deadline = time.monotonic() + 60
        while not scheduler_file.is_file() and time.monotonic() < deadline:
            time.sleep(0.1)
        time.sleep(0.2)
        address = json.loads(scheduler_file.read_text())["address"]
        for name in ("w1", "w2"):
            args = ["distributed.cli.dask_worker", address, "--nthreads", "1", "--no-nanny", "--name", name]
            procs.append(_start([*args, "--no-dashboard"], tmp_path / f"{name}.log"))
        client = distributed.Client(address, timeout=30)
        client.wait_for_workers(2, timeout=60)
        workers = {w["name"]: a for a, w in client.scheduler_info()["workers"].items()}
        victim, victim_proc = workers["w1"], procs[1]

        spec, out = tmp_path / "spec.toml", tmp_path / "out"
        spec.write_text(spec_text("[" + ", ".join(f"{0.5 + 0.1 * i:.1f}" for i in range(10)) + "]"))
        sweep = subprocess.Popen(
            [*COMMAND, "sweep", str(spec), "--out", str(out), "--dask", address],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        # kill w1 once the sweep is under way and w1 is running (or holds) some of its cases
        in_flight: set[str] = set()
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline and sweep.poll() is None:
            done = len(list((out / "cases").glob("*.json"))) if (out / "cases").is_dir() else 0
            in_flight = set(client.processing(workers=[victim]).get(victim, ()))
            if done >= 1 and in_flight:
                victim_proc.send_signal(signal.SIGKILL)
                break
            time.sleep(0.05)
        assert in_flight, "w1 had cases in flight when it was killed"
        victim_proc.wait(timeout=30)
        stdout, stderr = sweep.communicate(timeout=120)
        assert sweep.returncode == 0, stderr
        assert "10 cases: 10 run now, 0 already recorded (skipped), 0 failed" in stdout
        got = records(out)
        assert sorted(got) == sorted(c.key for c in expand(loads_spec(spec.read_text(), str(spec))))
        assert all(r["status"] == "ok" for r in got.values())
        # the cases w1 held when it died were rerun, on the surviving worker
        lost = {k.removeprefix("qpucm-case-") for k in in_flight}
        assert lost <= set(got) and {got[k]["run"]["pid"] for k in lost} == {procs[2].pid}
        client.close()
    finally:
        if sweep is not None and sweep.poll() is None:
            sweep.kill()
        for p in reversed(procs):
            if p.poll() is None:
                p.terminate()
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
