"""Gather everything a report shows: the typed evaluation (metrics, signal pairs, responses), the
report analysis (verdict, vibration, spectra, motors, power, step responses, parameters) and replay.

:func:`analyse` runs the analysis packages (``evaluation``, optionally ``replay``) once on a log and
returns a :class:`ReportInputs` holding their typed results; :func:`flightlog.app.report.context.build_context` turns that into
the template context. No I/O here except what the replay needs to read a ``--vehicle`` file.
"""

from __future__ import annotations

import logging
from pathlib import Path
from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable, Sequence

from flightlog.errors import MissingMessageError, UsageError
from flightlog.evaluation import analysis as report_analysis
from flightlog.evaluation.analysis import ReportAnalysis
from flightlog.evaluation.document import Evaluation, evaluate
from flightlog.evaluation.verdict import DEFAULT_THRESHOLDS, VerdictThresholds
from flightlog.evaluation.phases import segment_log
from flightlog.evaluation.signals import data_sufficiency
from flightlog.evaluation.stepresponse import StepResponses, step_responses
from flightlog.jsonout import json_safe
from flightlog.log import FlightLog

if TYPE_CHECKING:
    from flightlog.replay.log_replay import ReplayResult

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class StepBaseline:
    """The rate-loop step responses of another log, to compare this log's against.

    Attributes
    ----------
    name : str
        The other log's file name (shown on the plots; untrusted, escaped by the template).
    sha256 : str or None
    responses : flightlog.evaluation.stepresponse.StepResponses
    """

    name: str
    sha256: str | None
    responses: StepResponses

    def to_dict(self) -> dict:
        return {"log": self.name, "sha256": self.sha256, **self.responses.to_dict()}


def step_baseline(other: FlightLog) -> StepBaseline:
    """The step responses of ``other`` over its own flights (the same gates as this log's)."""
    flights = segment_log(other).flights
    try:
        sha256 = other.source.sha256
    except OSError:
        sha256 = None
    return StepBaseline(Path(other.source.path).name, sha256, step_responses(other, flights))


@dataclass(frozen=True)
class ReportInputs:
    """What :func:`build_context` needs besides the log: the typed results of one analysis.

    Attributes
    ----------
    evaluation : flightlog.evaluation.Evaluation
        The evaluation of the log (flights, phases, metrics, responses, aligned pairs); a log
        without any desired/actual pair has flights without metrics and a ``no_pairs`` issue.
    sufficiency : tuple
        :class:`flightlog.evaluation.signals.SufficiencyRow` per axis.
    sha256 : str or None
        The log file's SHA-256 (taken while the file was there; None if it could not be read).
    replay_requested : tuple of str
        Replay run names asked for (empty: no replay section).
    replay : flightlog.replay.log_replay.ReplayResult or None
        The replay, None when none was asked or the log cannot drive one (``notes`` says why).
    notes : tuple of str
        Why something could not be computed (shown in the report).
    analysis : flightlog.evaluation.analysis.ReportAnalysis or None
        Verdict per flight, vibration, spectra, filters, motors, power, rate step responses and
        the parameter table (None: not computed, e.g. a hand-built input in a test).
    step_baseline : StepBaseline or None
        Another log's rate-loop step responses, drawn on the same plots and compared metric by
        metric (``flightlog report --steps-against OTHER``).
    """

    evaluation: Evaluation
    sufficiency: tuple = ()
    sha256: str | None = None
    replay_requested: tuple[str, ...] = ()
    replay: ReplayResult | None = None
    notes: tuple[str, ...] = ()
    analysis: ReportAnalysis | None = None
    step_baseline: StepBaseline | None = None

    @property
    def pairs(self) -> dict:
        """Axis -> :class:`flightlog.evaluation.signals.SignalPair` of the recorded log."""
        return self.evaluation.pairs

    @property
    def replay_pairs(self) -> dict:
        """Run name -> (axis -> SignalPair) of each simulated run, for overlays."""
        if self.replay is None:
            return {}
        return {run.name: dict(run.evaluation.pairs) for run in self.replay.runs}

    def document(self) -> dict:
        """The report's JSON: the ``flightlog.metrics/1`` document, with the ``flightlog.analysis/1``
        document (the verdict per flight first) under ``"analysis"``, and the replay document under
        ``"replay"`` when a replay was asked (None when it could not run)."""
        doc = self.evaluation.to_dict()
        if self.analysis is not None:
            doc["analysis"] = self.analysis.to_dict()
        if self.replay_requested:
            doc["replay"] = self.replay.to_dict() if self.replay is not None else None
        if self.step_baseline is not None:
            doc["step_response_baseline"] = self.step_baseline.to_dict()
        return json_safe(doc)


def parse_replay_list(text: str | None) -> tuple[str, ...]:
    """``"hybrid,cascade-pid"`` -> ``("hybrid", "cascade_pid")`` (the replay's controller registry)."""
    from flightlog.replay.registry import parse_controller_list

    try:
        return parse_controller_list(text)
    except UsageError as exc:
        raise UsageError(f"--replay: {exc}") from None


#: the run that says whether the model explains the flight; the report always flies it first
SELF_REPLAY = "as_flown"


def with_self_replay(runs: Sequence[str]) -> tuple[str, ...]:
    """``runs`` with the self-replay (``as_flown``) first, as ``flightlog replay`` runs it by
    default: without it nothing says whether the counterfactual numbers mean anything. Empty
    stays empty (no replay asked)."""
    return tuple(dict.fromkeys((SELF_REPLAY,) + tuple(runs))) if runs else ()


def analyse(log: FlightLog, *, phases_spec: str | None = None, replay: Sequence[str] = (),
            vehicle_file: str | None = None, disturbance: str | None = None,
            thresholds: VerdictThresholds = DEFAULT_THRESHOLDS,
            progress: Callable[[str], None] | None = None,
            steps_against: FlightLog | None = None) -> ReportInputs:
    """Evaluate ``log`` once (and replay it when asked), keeping the typed results.

    A log without any desired/actual pair still gets a report: its flights come from the phase
    segmentation alone, with no metrics, and the report says why. A replay always includes the
    self-replay (:func:`with_self_replay`). ``thresholds`` are the
    verdict's (:class:`~flightlog.evaluation.verdict.VerdictThresholds`). ``steps_against``: another
    log whose rate-loop step responses are drawn beside this one's (:func:`step_baseline`).
    """
    say = progress or (lambda stage: None)
    say("metrics")
    sufficiency = data_sufficiency(log)
    ev = evaluate(log, overrides=phases_spec, require_pairs=False)
    say("verdict and analysis")
    extra = report_analysis.analyse(ev, thresholds=thresholds)
    try:
        sha256 = log.source.sha256
    except OSError:
        sha256 = None
    notes: list[str] = []
    result = None
    replay = with_self_replay(replay)
    if replay:
        say("replay")
        result, replay_notes = _run_replay(log, replay, None if phases_spec else ev, vehicle_file,
                                           disturbance)
        notes += replay_notes
        if phases_spec and result is not None:
            notes.append("the replay tables use the automatically found phases (the --phases override applies to "
                         "the tracking tables above).")
    baseline = None
    if steps_against is not None:
        say("step responses of the other log")
        baseline = step_baseline(steps_against)
    return ReportInputs(evaluation=ev, sufficiency=tuple(sufficiency), sha256=sha256,
                        replay_requested=tuple(replay), replay=result, notes=tuple(notes), analysis=extra,
                        step_baseline=baseline)


def _run_replay(log: FlightLog, runs: tuple[str, ...], recorded: Evaluation | None, vehicle_file: str | None,
                disturbance: str | None = None) -> tuple[ReplayResult | None, list[str]]:
    """The replay of ``log`` through each run (reusing the ``recorded`` evaluation when it has the
    automatic phases), or None and a note when the log cannot drive one (no attitude setpoints),
    so the rest of the report is still written."""
    from flightlog.replay.disturbances import parse_spec
    from flightlog.replay.log_replay import replay_log
    from flightlog.replay.vehicle import load_vehicle

    vehicle = load_vehicle(vehicle_file) if vehicle_file else None
    disturbances = parse_spec(disturbance) if disturbance else None
    try:
        result = replay_log(log, mode="full", controllers=runs, vehicle=vehicle, disturbances=disturbances,
                            recorded=recorded)
    except MissingMessageError as exc:
        return None, [f"the replay cannot run on this log: {exc}"]
    return result, []
