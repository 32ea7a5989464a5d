"""Sweeps on a real dask.distributed cluster on loopback: the same records as the local pool, and
a worker killed mid-sweep loses no case."""

from __future__ import annotations

import dataclasses
import os
import pathlib
from collections.abc import Iterator

import distributed  # in the dev extra: these tests run in CI, never skipped
import pytest
from sweep_helpers import bare_cluster, records, results, run_killing_w1, spec_text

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


def test_a_worker_killed_mid_sweep_loses_no_case(tmp_path: pathlib.Path) -> None:
    """A scheduler and two workers (no nanny: a killed worker stays dead) started here; the sweep
    runs through the console script; one worker is killed with SIGKILL while it runs cases."""
    spec, out = tmp_path / "spec.toml", tmp_path / "out"
    spec.write_text(spec_text("[" + ", ".join(f"{0.5 + 0.1 * i:.1f}" for i in range(10)) + "]"))
    with bare_cluster(tmp_path) as (address, client, procs):
        in_flight, sweep = run_killing_w1(
            client, procs, ["sweep", str(spec), "--out", str(out), "--dask", address], out
        )
    assert in_flight, "w1 had cases in flight when it was killed"
    assert sweep.returncode == 0, sweep.stderr
    assert "10 cases: 10 run now, 0 already recorded (skipped), 0 failed" in sweep.stdout
    got = records(out)
    assert sorted(got) == sorted(c.key for c in expand(loads_spec(spec.read_text(), str(spec))))
    assert all(r["status"] == "ok" for r in got.values())
    # the cases w1 held when it died were rerun, on the surviving worker
    lost = {k.removeprefix("qpucm-case-") for k in in_flight}
    assert lost <= set(got) and {got[k]["run"]["pid"] for k in lost} == {procs[2].pid}
