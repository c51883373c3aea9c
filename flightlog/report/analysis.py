"""Gather everything a report shows: metrics document, signal pairs, responses, replay.

:func:`analyse` runs the analysis packages (``evaluation``, optionally ``replay``) on a log and
returns a :class:`ReportInputs`; :func:`flightlog.report.context.build_context` turns that into
the template context. No I/O here except what the replay needs to read a ``--vehicle`` file.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

from flightlog.log import FlightLog

logger = logging.getLogger(__name__)

#: replay runs a report can ask for (CLI spelling -> replay package run name)
REPLAY_RUNS = {"hybrid": "hybrid", "cascade-pid": "cascade_pid", "cascade_pid": "cascade_pid"}


@dataclass(frozen=True)
class ReportInputs:
    """What :func:`build_context` needs besides the log.

    Attributes
    ----------
    metrics : dict
        The ``flightlog.metrics/1`` document (every table value comes from here).
    pairs : dict
        Axis -> :class:`evaluation.signals.SignalPair` (aligned series for the figures).
    sufficiency : list
        :class:`evaluation.signals.SufficiencyRow` per axis.
    evaluation : object or None
        The typed :class:`evaluation.Evaluation` when available (step responses, bandwidth).
    replay_requested : tuple of str
        Replay run names asked for (empty: no replay section).
    replay : dict or None
        The ``flightlog.replay/1`` document.
    replay_logs : dict
        Run name -> FlightLog-shaped simulated result, for overlays.
    notes : list of str
        Why something could not be computed (shown in the report).
    """

    metrics: dict
    pairs: dict = field(default_factory=dict)
    sufficiency: list = field(default_factory=list)
    evaluation: Any = None
    replay_requested: tuple[str, ...] = ()
    replay: dict | None = None
    replay_logs: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)


def parse_replay_list(text: str | None) -> tuple[str, ...]:
    """``"hybrid,cascade-pid"`` -> ``("hybrid", "cascade_pid")``."""
    from flightlog.errors import UsageError

    if not text:
        return ()
    out = []
    for item in (t.strip().lower() for t in text.split(",")):
        if not item:
            continue
        if item not in REPLAY_RUNS:
            raise UsageError(f"--replay: unknown run {item!r}; choose from hybrid, cascade-pid")
        out.append(REPLAY_RUNS[item])
    return tuple(dict.fromkeys(out))


def analyse(log: FlightLog, *, phases_spec: str | None = None, replay: Sequence[str] = (),
            vehicle_file: str | None = None, progress: Callable[[str], None] | None = None) -> ReportInputs:
    """Run the evaluation (and the replay when asked) on ``log``.

    A log without any desired/actual pair still gets a report: its flights come from the phase
    segmentation alone, with no metrics, and the report says why.
    """
    from evaluation import signals
    from evaluation.document import evaluate
    from evaluation.phases import segment_log
    from flightlog.errors import MissingMessageError
    from flightlog.jsonout import json_safe

    say = progress or (lambda stage: None)
    say("metrics")
    sufficiency = signals.data_sufficiency(log)
    try:
        ev = evaluate(log, overrides=phases_spec)
    except MissingMessageError as exc:
        ev = None
        seg = segment_log(log)
        flights = []
        for f in seg.flights:
            d = f.to_dict()
            for ph in d["phases"]:
                ph["metrics"] = []
            d["response"] = []
            flights.append(d)
        doc = {"schema": "flightlog.metrics/1", "log": _log_info(log), "phases_source": "auto", "pairs": [],
               "flights": flights,
               "issues": [{"kind": "no_pairs", "message": str(exc)}] + [{"kind": "phases", "message": n}
                                                                      for n in seg.notes]
               + [{"kind": i.kind, "message": i.message} for i in log.issues]}
        pairs: dict = {}
    else:
        doc = ev.to_dict()
        pairs = dict(ev.pairs)
    doc = json_safe(doc)
    notes: list[str] = []
    replay_doc, replay_logs = None, {}
    if replay:
        say("replay")
        replay_doc, replay_logs, replay_notes = _run_replay(log, tuple(replay), phases_spec, vehicle_file)
        notes += replay_notes
    return ReportInputs(metrics=doc, pairs=pairs, sufficiency=list(sufficiency), evaluation=ev,
                        replay_requested=tuple(replay), replay=replay_doc, replay_logs=replay_logs, notes=notes)


def _log_info(log: FlightLog) -> dict:
    fw = log.firmware
    return {"path": log.source.path, "sha256": log.source.sha256, "format": log.source.format,
            "vehicle": log.vehicle, "firmware": fw.string if fw is not None else None,
            "firmware_version": fw.version if fw is not None else None, "duration_s": log.duration_s}


def _run_replay(log: FlightLog, runs: tuple[str, ...], phases_spec: str | None,
                vehicle_file: str | None) -> tuple[dict | None, dict, list[str]]:
    """The replay document and simulated logs; notes instead of a failure when replay is absent."""
    try:
        from replay import report_api  # type: ignore[attr-defined]
    except ImportError:
        report_api = None
    if report_api is None:
        return None, {}, ["the replay package is not installed in this build, so no simulated runs "
                          "could be compared."]
    doc, logs = report_api.replay_for_report(log, runs=runs, phases_spec=phases_spec, vehicle_file=vehicle_file)
    return doc, logs, []
