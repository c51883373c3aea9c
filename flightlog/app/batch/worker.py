"""Evaluate one log into a picklable :class:`LogResult` (runs in a worker process).

This is the one place where a bad log is caught: any exception while reading or evaluating
becomes a :class:`LogFailure` carrying the error text, so the batch carries on.
"""

from __future__ import annotations

import importlib
import logging
import time
import traceback
from typing import TYPE_CHECKING, Any, Mapping

import flightlog
from flightlog.app.batch.params import controller_gains, param_set_hash, tuning_params
from flightlog.app.batch.replayrows import run_document
from flightlog.app.batch.replicate import replicate_of
from flightlog.app.batch.results import RECORDED, LogFailure, LogResult, LogTask, RunResult

if TYPE_CHECKING:
    from flightlog.evaluation.document import Evaluation

logger = logging.getLogger(__name__)


def evaluate_log(task: LogTask) -> LogResult | LogFailure:
    """Read ``task.path`` and compute the runs named in ``task.runs``.

    ``"recorded"`` is the metrics document of the logged flight
    (:func:`flightlog.evaluation.document.evaluate`); other names are replay runs through that
    controller (``"hybrid"``, ``"cascade_pid"``), which reuse the recorded evaluation. Never raises
    for a bad log.
    """
    start = time.perf_counter()
    try:
        return _evaluate(task, start)
    except Exception as exc:  # the batch's one catch-all: recorded with its text, batch goes on
        return LogFailure(
            task=task,
            error_type=type(exc).__name__,
            error=str(exc) or type(exc).__name__,
            detail="".join(traceback.format_exception(exc, limit=-4)),
            elapsed_s=time.perf_counter() - start,
        )


def warm_up(replay: bool = False) -> None:
    """Import the reading and evaluation code now (the readers import lazily), so that pool
    workers forked from this process start with it loaded instead of each importing it."""
    modules = ["flightlog.assemble", "flightlog.formats.dataflash", "flightlog.formats.textlog",
               "flightlog.formats.tlog", "flightlog.evaluation.document"]
    if replay:
        modules += ["flightlog.replay.log_replay", "flightlog.replay.mission"]
    for name in modules:
        try:
            importlib.import_module(name)
        except ImportError as exc:  # each log then fails in its worker, recorded with this error
            logger.warning("could not preload %s: %s", name, exc)


def _evaluate(task: LogTask, start: float) -> LogResult:
    from flightlog.evaluation.document import evaluate  # (imported here: scipy is slow to load)

    log = flightlog.read(task.path)
    params = {str(k): float(v) for k, v in log.params.items()}
    gains = controller_gains(params)
    runs: list[RunResult] = []
    recorded = None
    if RECORDED in task.runs:
        recorded = evaluate(log)
        runs.append(RunResult(RECORDED, _flights_only(recorded.to_dict()), gains=gains))
    replays = tuple(name for name in task.runs if name != RECORDED)
    run_failures: list[tuple[str, str, str]] = []
    if replays:
        try:
            runs.extend(_replay_runs(log, replays, recorded))
        except Exception as exc:  # the replay failed, the recorded metrics are kept
            reason = str(exc) or type(exc).__name__
            run_failures.extend((name, type(exc).__name__, f"{task.path}: {name} replay failed: {reason}")
                                for name in replays)
    firmware = log.firmware
    return LogResult(
        task=task,
        format=log.source.format,
        size_bytes=int(log.source.size_bytes),
        vehicle=str(log.vehicle),
        firmware=firmware.string if firmware else "unknown",
        firmware_version=firmware.version if firmware else "",
        params=params,
        param_hash=param_set_hash(tuning_params(params)),
        gains_hash=param_set_hash(gains),
        runs=tuple(runs),
        issues=tuple(issue.to_dict() for issue in log.issues),
        elapsed_s=time.perf_counter() - start,
        run_failures=tuple(run_failures),
        replicate=replicate_of(task.path),
    )


def _flights_only(document: Mapping[str, Any]) -> dict[str, Any]:
    """The part of a metrics document the store keeps per run (the log part is stored once)."""
    return {
        "schema": document.get("schema"),
        "flights": list(document.get("flights", ())),
        "issues": list(document.get("issues", ())),
    }


def _replay_runs(log: Any, names: tuple[str, ...], recorded: Evaluation | None) -> list[RunResult]:
    """Replay runs of ``log`` through each controller in ``names`` (``flightlog.replay.log_replay``, full
    mode where the log has position targets, else attitude mode), with each run's gains; ``recorded``
    is the log's evaluation when it was made already."""
    from flightlog.replay.log_replay import replay_log

    result = replay_log(log, mode="full", controllers=names, recorded=recorded)
    document = result.to_dict()
    by_name = {run.get("name"): run for run in document.get("runs", ())}
    runs = []
    for name in names:
        run = by_name.get(name)
        if run is None:
            raise LookupError(f"replay produced no {name!r} run (it produced {', '.join(map(str, by_name)) or 'none'})")
        runs.append(RunResult(
            name,
            run_document(document, run),
            gains=dict(run.get("gains") or {}),
            fidelity=run.get("fidelity"),
        ))
    return runs
