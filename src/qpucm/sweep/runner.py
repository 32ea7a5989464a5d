"""Run a sweep's cases on a local process pool or on a Dask cluster, recording each as it finishes.

The client (this process) writes every record the moment its case returns, atomically, so an
interrupted or crashed sweep keeps what it finished, and running it again skips those cases. The
workers only compute: they need qpucm installed, not access to the output folder. On Dask, a
worker lost mid-case has its cases rescheduled by the scheduler on another worker. A local
worker ends with the sweep's process, even when that is killed with SIGKILL (no cleanup runs).

:func:`run_sweep` runs a :class:`~qpucm.sweep.SweepSpec`'s simulations; :func:`run_cases` is the
engine under it, for any kind of case: a case is any picklable object with a ``key`` (its record's
file name), run on a worker by a module-level ``job(case, payload) -> record`` (a reach map's
points, :mod:`qpucm.reach`, are such cases).
"""

from __future__ import annotations

import ctypes
import multiprocessing
import os
import pathlib
import signal
import sys
import threading
import time
from collections.abc import Callable, Generator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from typing import Any

from tqdm import tqdm

from ..errors import InvalidArgumentError, QpucmError
from . import store
from .cases import Case, expand, load_base
from .spec import SweepSpec
from .worker import failed_record, run_case

__all__ = ["Job", "SweepInterrupted", "SweepOutcome", "dask_client", "run_cases", "run_sweep"]

DASK_HINT = "pip install 'qpucm[dask]'"
#: How often a local worker checks that the sweep's process still lives, where Linux's
#: PR_SET_PDEATHSIG does not end it at once [s].
WATCHDOG_PERIOD = 0.5
_PR_SET_PDEATHSIG = 1  # <linux/prctl.h>


class SweepInterrupted(QpucmError):
    """The sweep stopped before its end (Ctrl-C, or a local worker process died); what finished is recorded."""


@dataclass
class SweepOutcome:
    """What a call of :func:`run_sweep` did: counts of cases, and the table it wrote.

    ``failed`` and ``failed_keys``: the sweep's cases recorded as failed, in this call or earlier.
    ``seconds``: wall time of the cases run in this call [s].
    """

    total: int
    skipped: int = 0
    ran: int = 0
    failed: int = 0
    table: pathlib.Path | None = None
    failed_keys: list[str] = field(default_factory=list)
    seconds: float = 0.0

    @property
    def rate(self) -> float:
        """Cases run per second of wall time [1/s]."""
        return self.ran / self.seconds if self.seconds > 0 else 0.0


def _manifest(spec: SweepSpec, cases: list[Case]) -> dict[str, Any]:
    return {
        "spec": spec.source,
        "scenario": cases[0].scenario if cases else spec.scenario,
        "backends": list(spec.backends),
        "robots": list(spec.robots),
        "grid": list(spec.grid),
        "random": list(spec.random.ranges) if spec.random else [],
        "replicates": spec.replicates,
        "cases": [c.key for c in cases],
    }


# -- local process pool -------------------------------------------------------------------------

#: A worker's job: ``job(case, payload) -> record``; module-level (it is pickled by reference),
#: and it returns a record for a case's own error rather than raising.
Job = Callable[[Any, Any], dict[str, Any]]

_BASE: Any = None
_JOB: Job | None = None


def _init_worker(job: Job, base: Any, parent: int) -> None:
    global _BASE, _JOB
    _BASE, _JOB = base, job
    _die_with(parent)


def _die_with(parent: int) -> None:
    """End this worker process when the sweep's process ``parent`` ends, however it ends.

    On Linux the kernel sends SIGKILL at once (``prctl(PR_SET_PDEATHSIG)``; it fires when the
    thread that started the worker ends: the pool's processes are started by the thread that
    submits, the sweep's, which outlives the pool). Everywhere, a daemon thread also polls
    ``os.getppid()`` every :data:`WATCHDOG_PERIOD` seconds: an orphan is adopted by another process.
    """
    if sys.platform.startswith("linux"):
        try:
            ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent:  # it ended before the prctl
        os._exit(1)

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(WATCHDOG_PERIOD)
        os._exit(1)

    threading.Thread(target=watch, name="qpucm-parent-watchdog", daemon=True).start()


def _run_local(case: Any) -> dict[str, Any]:
    assert _JOB is not None, "the pool's initializer sets the job and its payload"
    return _JOB(case, _BASE)


def _inline(job: Job, base: Any, todo: list[Any]) -> Generator[tuple[Any, dict[str, Any]], None, None]:
    """Records computed one by one in this process (``workers=0`` of :func:`run_cases`)."""
    for case in todo:
        yield case, job(case, base)


def _local(job: Job, base: Any, todo: list[Any], workers: int) -> Generator[tuple[Any, dict[str, Any]], None, None]:
    """Records as the pool finishes them; at most ``2 * workers`` cases queued at a time."""
    context = multiprocessing.get_context("spawn")  # no fork of a process with threads (tqdm's monitor)
    initargs = (job, base, os.getpid())
    pool = ProcessPoolExecutor(workers, mp_context=context, initializer=_init_worker, initargs=initargs)
    pending: dict[Future[dict[str, Any]], Any] = {}
    queue = iter(todo)
    try:
        while True:
            for case in queue:
                pending[pool.submit(_run_local, case)] = case
                if len(pending) >= 2 * workers:
                    break
            if not pending:
                break
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                yield pending.pop(fut), fut.result()
    except BrokenProcessPool:
        raise SweepInterrupted("a local worker process died; run the same command again to resume") from None
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


# -- Dask ---------------------------------------------------------------------------------------


def dask_client(address: str, timeout: float = 10.0) -> Any:
    """A ``distributed.Client`` on the scheduler at ``address`` (``tcp://host:8786``)."""
    try:
        from distributed import Client
    except ImportError:
        raise InvalidArgumentError(
            "--dask", f"the optional dependency dask.distributed ({DASK_HINT})", address
        ) from None
    try:
        return Client(address, timeout=timeout, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as e:
        expected = f"the address of a running Dask scheduler, e.g. tcp://host:8786 ({type(e).__name__}: {e})"
        raise InvalidArgumentError("--dask", expected, address) from None


def _dask(job: Job, base: Any, todo: list[Any], client: Any) -> Generator[tuple[Any, dict[str, Any]], None, None]:
    """Records as the cluster finishes them; a case whose task failed on the cluster
    (e.g. ``KilledWorker``: it killed its workers again and again) is recorded as failed."""
    from distributed import as_completed

    address = client.scheduler.address
    try:
        scattered = client.scatter(base, broadcast=True, hash=False)
        futures = {client.submit(job, c, scattered, key=f"qpucm-case-{c.key}", pure=False): c for c in todo}
        for fut in as_completed(futures, loop=client.loop):
            case = futures[fut]
            try:
                record = fut.result()
            except Exception as e:
                record = failed_record(case, e, where=f"dask scheduler {address}")
            fut.release()
            yield case, record
    finally:
        client.close()


# -- the sweep ----------------------------------------------------------------------------------


def run_sweep(
    spec: SweepSpec,
    out: str | os.PathLike[str],
    workers: int | None = None,
    dask: str | None = None,
    retry_failed: bool = False,
    progress: bool = True,
    on_record: Callable[[dict[str, Any]], None] | None = None,
) -> SweepOutcome:
    """Run the cases of ``spec`` that ``out`` has no record of, and gather every record into ``out/results.csv``.

    ``workers``: processes of the local pool (default: every core); ``dask``: the address of a Dask
    scheduler to run on instead. ``retry_failed`` also reruns the cases recorded as failed.
    ``on_record`` is called with each new record after it is written. A progress bar on stderr
    shows cases done, failed and the rate. Ctrl-C stops the sweep (:class:`SweepInterrupted`)
    with every finished case recorded.

    The local pool starts its processes with ``spawn`` (no fork of a process that has threads), so a
    script that calls this must guard its entry point with ``if __name__ == "__main__":``. Its
    workers end with this process. ``out`` must be a folder (or not exist yet) that no other sweep
    is running in; temp files a crash left there are removed.
    """
    _check_workers(workers, dask, least=1)
    cases = expand(spec)
    return run_cases(
        cases,
        out,
        run_case,
        lambda: load_base(spec),
        _manifest(spec, cases),
        workers=workers,
        dask=dask,
        retry_failed=retry_failed,
        progress=progress,
        on_record=on_record,
    )


def run_cases(
    cases: Sequence[Any],
    out: str | os.PathLike[str],
    job: Job,
    payload: Callable[[], Any],
    manifest: dict[str, Any],
    table: Callable[[pathlib.Path, list[dict[str, Any]]], pathlib.Path | None] = store.write_table,
    workers: int | None = None,
    dask: str | None = None,
    retry_failed: bool = False,
    progress: bool = True,
    on_record: Callable[[dict[str, Any]], None] | None = None,
    unit: str = "case",
) -> SweepOutcome:
    """The engine of :func:`run_sweep`, for any cases: run those of ``cases`` that ``out`` has no
    record of, each as ``job(case, payload())`` on a worker, and write each record as it returns.

    ``cases``: picklable objects with a distinct ``key`` each (the record's file name; a record
    holds its ``key`` and a ``status``, "ok" or not). ``job``: a module-level function (pickled by
    reference) that returns a case's record, also for the case's own error. ``payload``: called
    once, only if a case is to run, for what every worker shares (sent to each worker once).
    ``manifest``: written to ``out/sweep.json`` (the engine adds nothing; ``cases`` should list
    the keys). ``table(out, records)``: called at the end with every case's record in the order of
    ``cases`` (default: ``out/results.csv``). ``workers=0`` runs the cases in this process, one by
    one (no pool); else as :func:`run_sweep`. ``unit`` names a case on the progress bar.
    """
    _check_workers(workers, dask, least=0)
    keys = [c.key for c in cases]
    if len(set(keys)) != len(keys):
        raise InvalidArgumentError("cases", "cases with distinct keys", f"{len(keys) - len(set(keys))} repeated keys")
    folder = _out_folder(out)
    with store.locked(folder):
        store.remove_temp_files(folder)  # what a crash left: no other sweep writes here
        options = (workers, dask, retry_failed, progress, on_record, unit)
        return _run(list(cases), folder, job, payload, manifest, table, *options)


def _check_workers(workers: int | None, dask: str | None, least: int) -> None:
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < least):
        raise InvalidArgumentError("--workers", f"an integer >= {least}", workers)
    if workers is not None and dask is not None:
        raise InvalidArgumentError("--workers", "no --workers with --dask (the cluster has its own)", workers)


def _out_folder(out: str | os.PathLike[str]) -> pathlib.Path:
    """``out`` as a folder with its ``cases`` subfolder, created if need be; a file is bad input."""
    folder = pathlib.Path(out)
    if folder.exists() and not folder.is_dir():
        raise InvalidArgumentError(
            "--out", "a folder for the sweep's records (new or an earlier one), not a file", os.fspath(out)
        )
    try:
        (folder / store.CASES).mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise InvalidArgumentError("--out", f"a folder that can be created ({e.strerror})", os.fspath(out)) from None
    return folder


def _run(
    cases: list[Any],
    folder: pathlib.Path,
    job: Job,
    payload: Callable[[], Any],
    manifest: dict[str, Any],
    table: Callable[[pathlib.Path, list[dict[str, Any]]], pathlib.Path | None],
    workers: int | None,
    dask: str | None,
    retry_failed: bool,
    progress: bool,
    on_record: Callable[[dict[str, Any]], None] | None,
    unit: str,
) -> SweepOutcome:
    """:func:`run_cases` in its prepared, locked folder."""
    store.write_manifest(folder, manifest)
    done = store.read_records(folder, [c.key for c in cases])
    if retry_failed:
        done = {k: r for k, r in done.items() if r.get("status") == "ok"}
    todo = [c for c in cases if c.key not in done]
    outcome = SweepOutcome(total=len(cases), skipped=len(cases) - len(todo))
    t0 = time.perf_counter()
    if todo:
        base = payload()
        n = workers if workers is not None else os.cpu_count() or 1
        if dask is not None:  # connect before anything starts: a wrong address is bad input
            records = _dask(job, base, todo, dask_client(dask))
        elif n == 0:
            records = _inline(job, base, todo)
        else:
            records = _local(job, base, todo, min(n, len(todo)))
        bar = tqdm(
            total=len(cases),
            initial=outcome.skipped,
            unit=unit,
            desc=manifest.get("kind", "sweep"),
            file=sys.stderr,
            disable=not progress,
            mininterval=0.5,
            smoothing=0.1,
        )
        try:
            for _case, record in records:
                store.write_record(folder, record)
                outcome.ran += 1
                if record["status"] != "ok":
                    outcome.failed += 1
                bar.update(1)
                bar.set_postfix(failed=outcome.failed, skipped=outcome.skipped, refresh=False)
                if on_record is not None:
                    on_record(record)
        except KeyboardInterrupt:
            raise SweepInterrupted(
                f"interrupted: {outcome.skipped + outcome.ran} of {len(cases)} {unit}s recorded in {folder}; "
                "run the same command again to resume"
            ) from None
        finally:
            records.close()
            bar.close()
            outcome.seconds = time.perf_counter() - t0
    gathered = store.read_records(folder, [c.key for c in cases])
    outcome.failed_keys = [c.key for c in cases if gathered.get(c.key, {}).get("status", "ok") != "ok"]
    outcome.failed = len(outcome.failed_keys)
    outcome.table = table(folder, [gathered[c.key] for c in cases if c.key in gathered])
    return outcome
