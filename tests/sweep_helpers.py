"""Shared by the sweep tests: short specs, the console script, and how to read a sweep folder."""

from __future__ import annotations

import contextlib
import json
import pathlib
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from typing import Any

# the console script installed beside this interpreter (pip install -e .), else the module
_SCRIPT = pathlib.Path(sys.executable).with_name("qpucm")
COMMAND = [str(_SCRIPT)] if _SCRIPT.is_file() else [sys.executable, "-m", "qpucm"]

# 6 s of paper-rcm-helix: the approach, then about 70 steps inside (so the inside metrics are numbers)
SHORT = 'scenario = "paper-rcm-helix"\nbackends = {backends}\n[grid]\nlam = {lams}\nduration = [{duration}]\n'


def spec_text(lams: str = "[0.1, 1.0, 10.0]", backends: str = '["projection"]', duration: float = 6.0) -> str:
    return SHORT.format(lams=lams, backends=backends, duration=duration)


def qpucm(*args: str, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*COMMAND, *args], capture_output=True, text=True, timeout=timeout)


def records(out: pathlib.Path) -> dict[str, dict[str, Any]]:
    """The case records of a sweep folder, by key."""
    return {p.stem: json.loads(p.read_text()) for p in sorted((out / "cases").glob("*.json"))}


def results(out: pathlib.Path) -> dict[str, dict[str, Any]]:
    """What must not depend on where a case ran: everything but ``run`` (host, pid, wall time), as JSON text."""
    return {k: json.dumps({f: v for f, v in r.items() if f != "run"}, sort_keys=True) for k, r in records(out).items()}


def _start(args: list[str], log: pathlib.Path) -> subprocess.Popen[bytes]:
    with open(log, "wb") as f:
        return subprocess.Popen([sys.executable, "-m", *args], stdout=f, stderr=subprocess.STDOUT)


@contextlib.contextmanager
def bare_cluster(tmp_path: pathlib.Path) -> Iterator[tuple[str, Any, list[subprocess.Popen[bytes]]]]:
    """A Dask scheduler and two workers "w1", "w2" without a nanny (a killed worker stays dead), started
    here: ``(address, client, [scheduler, w1, w2])``; every process ends with the block."""
    import distributed

    scheduler_file = tmp_path / "scheduler.json"
    scheduler = ["distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard"]
    procs = [_start([*scheduler, "--scheduler-file", str(scheduler_file)], tmp_path / "scheduler.log")]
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
        try:
            yield address, client, procs
        finally:
            client.close()
    finally:
        for p in reversed(procs):
            if p.poll() is None:
                p.terminate()
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()


def run_killing_w1(
    client: Any, procs: list[subprocess.Popen[bytes]], args: list[str], out: pathlib.Path
) -> tuple[set[str], subprocess.CompletedProcess[str]]:
    """Run the console script with ``args`` and SIGKILL the worker "w1" once a case is recorded in ``out`` and
    w1 holds some: ``(the task keys w1 held, the finished command)``."""
    workers = {w["name"]: a for a, w in client.scheduler_info()["workers"].items()}
    victim, victim_proc = workers["w1"], procs[1]
    run = subprocess.Popen([*COMMAND, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        in_flight: set[str] = set()
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline and run.poll() is None:
            done = len(list((out / "cases").glob("*.json"))) if (out / "cases").is_dir() else 0
            in_flight = set(client.processing(workers=[victim]).get(victim, ()))
            if done >= 1 and in_flight:
                victim_proc.send_signal(signal.SIGKILL)
                break
            time.sleep(0.05)
        victim_proc.wait(timeout=30)
        stdout, stderr = run.communicate(timeout=120)
        return in_flight, subprocess.CompletedProcess(run.args, run.returncode, stdout, stderr)
    finally:
        if run.poll() is None:
            run.kill()
