"""Picklable records passed between the batch client and its workers."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

from flightlog.app.choices import REPLAY_RUNS  # noqa: F401 - re-exported

#: name of the run holding the metrics of the logged flight itself
RECORDED = "recorded"


@dataclass(frozen=True)
class LogTask:
    """One log to evaluate: ``runs`` lists the run names still missing from the store."""

    path: str
    sha256: str
    tool_version: str
    runs: tuple[str, ...] = (RECORDED,)
    label: str | None = None
    report_path: str | None = None


@dataclass(frozen=True)
class RunResult:
    """One evaluated run of a log: the recorded flight or a replay through one controller.

    ``document`` holds ``{"flights": [...]}`` in the flightlog.metrics/1 shape (a replay run's
    flights also carry ``fidelity`` and ``spread`` per axis, and the document its ``role`` and
    ``vehicle``: :func:`flightlog.app.batch.replayrows.run_document`); ``gains`` the controller
    gains the run used; ``fidelity`` (replay only) over all flights ``{axis: {"rmse", "ratio", ...}}``.
    ``tuning`` names how the run's gains were chosen (e.g. ``"as_logged"``, ``"matched"``) and
    ``robustness`` the plant variant it flew (e.g. ``"mass+20%"``); ``""`` = not stated / nominal.
    A log holds one run per (name, tuning, robustness); comparisons group by them.
    """

    name: str
    document: Mapping[str, Any]
    gains: Mapping[str, float] = field(default_factory=dict)
    fidelity: Mapping[str, Any] | None = None
    tuning: str = ""
    robustness: str = ""


@dataclass(frozen=True)
class LogResult:
    """Everything the store keeps about one successfully evaluated log."""

    task: LogTask
    format: str
    size_bytes: int
    vehicle: str
    firmware: str
    firmware_version: str
    params: Mapping[str, float]
    param_hash: str
    gains_hash: str
    runs: tuple[RunResult, ...]
    issues: tuple[Mapping[str, Any], ...] = ()
    elapsed_s: float = 0.0
    #: runs that could not be computed although the log was read: (run, error_type, error)
    run_failures: tuple[tuple[str, str, str], ...] = ()
    #: what the log replicates when it is not itself the unit of replication (a simulated
    #: mission: its scenario and seed, see :mod:`flightlog.app.batch.replicate`); "" for a real log
    replicate: str = ""

    @property
    def ok(self) -> bool:
        return True


@dataclass(frozen=True)
class LogFailure:
    """A log that could not be evaluated, with the error text (``error``) and its type."""

    task: LogTask
    error_type: str
    error: str
    detail: str = ""
    elapsed_s: float = 0.0

    @property
    def ok(self) -> bool:
        return False
