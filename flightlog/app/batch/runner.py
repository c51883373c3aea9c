"""Run :func:`~flightlog.app.batch.worker.evaluate_log` over many logs and store each result.

Workers only compute; this (client) process writes every result to the store as soon as it
arrives, one transaction per log. Logs whose runs are all stored already (same sha256 and tool
version) are skipped before any work is sent out.
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
import threading
import time
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from typing import Callable, Iterable, Sequence

from flightlog import __version__
from flightlog.app.batch.discover import Discovery, report_beside
from flightlog.app.batch.results import RECORDED, LogFailure, LogResult, LogTask, split_run_key
from flightlog.app.batch.store import ResultStore
from flightlog.app.batch.worker import evaluate_log, warm_up
from flightlog.fileio import file_sha256

#: called after each log: (outcome, done so far, total to evaluate)
ProgressCallback = Callable[[LogResult | LogFailure, int, int], None]


@dataclass(frozen=True)
class BatchSummary:
    """How a batch went: counts, the failures and the wall time.

    Attributes
    ----------
    failures : tuple of (path, error)
        Logs that failed as a whole (unreadable, not evaluable, rejected paths): one per log.
    run_failures : tuple of (path, run, error)
        Replay runs that failed on logs whose recorded metrics were stored.
    """

    evaluated: int
    skipped: int
    failures: tuple[tuple[str, str], ...]
    ignored_files: int
    elapsed_s: float
    workers: str = ""
    logs: tuple[str, ...] = field(default=())
    run_failures: tuple[tuple[str, str, str], ...] = ()

    @property
    def ok(self) -> bool:
        return not self.failures and not self.run_failures

    @property
    def logs_per_s(self) -> float:
        return self.evaluated / self.elapsed_s if self.elapsed_s > 0 else float("nan")


def plan_tasks(discovery: Discovery, store: ResultStore, *, tool_version: str, runs: Sequence[str],
               label: str | None) -> tuple[list[LogTask], int, list[LogFailure]]:
    """(tasks to run, number skipped as already stored, failures found before running)."""
    tasks: list[LogTask] = []
    failures: list[LogFailure] = []
    skipped = 0
    for rejected in discovery.rejected:
        task = LogTask(path=rejected.path, sha256="", tool_version=tool_version, runs=(), label=label)
        failures.append(LogFailure(task, "UnreadableLogError", f"{rejected.path}: {rejected.reason}"))
    for found in discovery.logs:
        base = LogTask(path=found.path, sha256="", tool_version=tool_version, runs=(), label=label)
        try:
            sha = file_sha256(found.path)
        except OSError as exc:
            failures.append(LogFailure(base, "UnreadableLogError", f"{found.path}: cannot be read ({exc})"))
            continue
        stored = store.stored_run_keys(sha, tool_version)
        missing = tuple(key for key in runs if not _is_stored(key, stored))
        if not missing:
            skipped += 1
            continue
        tasks.append(LogTask(path=found.path, sha256=sha, tool_version=tool_version, runs=missing,
                             label=label, report_path=report_beside(found.path)))
    return tasks, skipped, failures


def _is_stored(key: str, stored: set[tuple[str, str]]) -> bool:
    """Whether the run ``key`` (:func:`~flightlog.app.batch.results.run_key`) is among the stored
    (name, tuning) pairs. The recorded run matches by name (its tuning, for a simulated log,
    comes from the log's truth); a replay run stored before runs stated their tuning (``""``)
    counts as ``as_logged``."""
    name, tuning = split_run_key(key)
    if name == RECORDED:
        return any(n == RECORDED for n, _ in stored)
    return (name, tuning) in stored or (tuning in ("", "as_logged") and
                                        ((name, "") in stored or (name, "as_logged") in stored))


def run_batch(
    discovery: Discovery,
    store: ResultStore,
    *,
    jobs: int | None = None,
    label: str | None = None,
    replay: Iterable[str] = (),
    scheduler: str | None = None,
    tool_version: str | None = None,
    on_result: ProgressCallback | None = None,
    on_planned: Callable[[int, int], None] | None = None,
) -> BatchSummary:
    """Evaluate every log of ``discovery`` not yet in ``store`` and store each outcome.

    Parameters
    ----------
    jobs : int, optional
        Worker processes of the local pool (default: the number of cores); ``0`` evaluates in
        this process (no pool). Ignored with ``scheduler``.
    label : str, optional
        A user label stored with every log evaluated in this batch.
    replay : iterable of str
        Replay runs to add (``"hybrid"``, ``"cascade_pid"``, or with a tuning
        ``"hybrid@matched"``, :func:`~flightlog.app.batch.results.run_key`) beside the recorded
        metrics.
    scheduler : str, optional
        Address of a running Dask distributed scheduler (``tcp://host:port``): the work runs on
        its workers; results still come back here to be written.
    on_result : callable, optional
        Called after each log is stored (or has failed) with (outcome, done, total).
    on_planned : callable, optional
        Called once with (logs to evaluate, logs skipped) before work starts.
    """
    start = time.perf_counter()
    version = tool_version or __version__
    runs = (RECORDED, *[name for name in replay if name != RECORDED])
    tasks, skipped, early_failures = plan_tasks(discovery, store, tool_version=version, runs=runs, label=label)
    total = len(tasks) + len(early_failures)
    if on_planned is not None:
        on_planned(total, skipped)
    failures: list[tuple[str, str]] = []
    run_failures: list[tuple[str, str, str]] = []
    done = 0

    def record(outcome: LogResult | LogFailure) -> None:
        nonlocal done
        if isinstance(outcome, LogResult):
            store.write_result(outcome)
            run_failures.extend((outcome.task.path, run, error) for run, _, error in outcome.run_failures)
        else:
            store.write_failure(outcome)
            failures.append((outcome.task.path, outcome.error))
        done += 1
        if on_result is not None:
            on_result(outcome, done, total)

    for failure in early_failures:
        record(failure)
    workers = evaluate_tasks(tasks, record, jobs=jobs, scheduler=scheduler)
    return BatchSummary(
        evaluated=len(tasks),
        skipped=skipped,
        failures=tuple(failures),
        ignored_files=discovery.ignored,
        elapsed_s=time.perf_counter() - start,
        workers=workers,
        logs=tuple(t.path for t in tasks),
        run_failures=tuple(run_failures),
    )


def evaluate_tasks(tasks: Sequence[LogTask], record: Callable[[LogResult | LogFailure], None], *,
                   jobs: int | None = None, scheduler: str | None = None) -> str:
    """Evaluate ``tasks`` and hand each outcome to ``record`` (in this process) as it arrives.

    Big files are sent first so the last worker is not left alone with the largest log.
    Returns a description of the workers used.
    """
    ordered = sorted(tasks, key=_size, reverse=True)
    if scheduler:
        _run_dask(ordered, scheduler, record)
        return f"dask {scheduler}"
    if jobs == 0:
        for task in ordered:
            record(evaluate_log(task))
        return "in-process"
    n = jobs or os.cpu_count() or 1
    if ordered:
        warm_up(replay=any(name != RECORDED for task in ordered for name in task.runs))
    _run_pool(ordered, n, record)
    return f"{n} process{'es' if n != 1 else ''}"


def _size(task: LogTask) -> int:
    try:
        return os.path.getsize(task.path)
    except OSError:
        return 0


def _lost(task: LogTask, exc: BaseException) -> LogFailure:
    """A log whose worker died (or was lost) before returning anything."""
    return LogFailure(task, type(exc).__name__,
                      f"{task.path}: the worker process died while evaluating this log ({exc or type(exc).__name__})")


def _run_pool(tasks: Sequence[LogTask], jobs: int, record: Callable[[LogResult | LogFailure], None]) -> None:
    """Evaluate in a process pool. When a worker dies (a crash in native code), the pool breaks
    and every unfinished log comes back lost; those are then retried one per fresh single-worker
    pool, so only the log that kills its worker is recorded as failed."""
    lost = _pool_pass(tasks, jobs, record)
    for task in lost:
        if _pool_pass([task], 1, record):
            record(_lost(task, BrokenProcessPool("worker exited")))


def _pool_pass(tasks: Sequence[LogTask], jobs: int,
               record: Callable[[LogResult | LogFailure], None]) -> list[LogTask]:
    """One pool over ``tasks``; returns the tasks lost to a broken pool (not recorded)."""
    if not tasks:
        return []
    pool = ProcessPoolExecutor(max_workers=min(jobs, len(tasks)), initializer=die_with_parent,
                               initargs=(os.getpid(),))
    lost: list[LogTask] = []
    try:
        futures: dict[Future, LogTask] = {pool.submit(evaluate_log, task): task for task in tasks}
        for future in as_completed(futures):
            exc = future.exception()
            if isinstance(exc, BrokenProcessPool):
                lost.append(futures[future])
            elif exc is not None:
                record(_lost(futures[future], exc))
            else:
                record(future.result())
    except BaseException:
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown()
    return lost


#: how often a pool worker checks that the batch process is still there, s
PARENT_CHECK_S = 0.5


def die_with_parent(parent_pid: int) -> None:
    """Pool-worker initializer: the worker ends when the batch process ends, even by SIGKILL.

    On Linux the kernel sends the worker SIGKILL when its parent dies (``PR_SET_PDEATHSIG``);
    everywhere a daemon thread also checks every :data:`PARENT_CHECK_S` seconds that the
    parent is still ``parent_pid`` and exits the worker otherwise.
    """
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, signal.SIGKILL)  # 1 = PR_SET_PDEATHSIG
        except (OSError, AttributeError):  # no prctl: the thread below still watches
            pass
    if os.getppid() != parent_pid:  # the batch died before the signal was armed
        os._exit(1)
    threading.Thread(target=_watch_parent, args=(parent_pid,), name="flightlog-parent-watch", daemon=True).start()


def _watch_parent(parent_pid: int) -> None:
    while os.getppid() == parent_pid:
        time.sleep(PARENT_CHECK_S)
    os._exit(1)


def _run_dask(tasks: Sequence[LogTask], address: str, record: Callable[[LogResult | LogFailure], None]) -> None:
    from distributed import Client
    from distributed import as_completed as dask_completed

    if not tasks:
        return
    with Client(address, set_as_default=False) as client:
        futures = client.map(evaluate_log, list(tasks), pure=False)
        by_key = {future.key: task for future, task in zip(futures, tasks)}
        try:
            for future in dask_completed(futures, loop=client.loop):
                exc = future.exception()
                record(_lost(by_key[future.key], exc) if exc is not None else future.result())
        except BaseException:
            client.cancel(futures)
            raise
