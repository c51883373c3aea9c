"""The typed evaluation of a log (:func:`evaluate`) and its ``flightlog.metrics/1`` document.

:func:`evaluate` segments the log into flights and phases (or takes explicit phases), finds the
signal pairs and computes the metrics of every pair in every phase. Each flight carries its
``ending`` and ``flags``; crash windows (loss of control to the end of a flight) are excluded
from every pair before anything is measured. Percentages use one denominator per flight (the
paper's convention) unless ``percent_basis="phase"``. The result keeps the aligned series so
reports can plot exactly the samples that were measured.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Iterable, Sequence

import numpy as np

from dataclasses import replace

from flightlog.errors import MissingMessageError, UsageError

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd
from flightlog.evaluation.flags import Flag, sort_flags
from flightlog.evaluation.metrics import (DEFAULT_METRIC_PARAMETERS, AxisMetrics, MetricParameters, mean_abs_actual,
                                          window_metrics)
from flightlog.evaluation.phases import (DEFAULT_PHASE_PARAMETERS, Flight, Phase, PhaseParameters, Segmentation,
                                         flights_from_phases, parse_phase_spec, segment_log)
from flightlog.evaluation.response import AxisResponse, axis_response
from flightlog.evaluation.signals import (CANDIDATES, DEFAULT_SIGNAL_PARAMETERS, Interval, SignalPair,
                                          SignalParameters, discover, extract_once, in_intervals, is_mavlink, pair_flags,
                                          rate_shortfall)
from flightlog.log import FlightLog

SCHEMA = "flightlog.metrics/1"
PERCENT_BASES = ("flight", "phase")


@dataclass(frozen=True)
class Issue:
    """Something the evaluation wants the reader to know (``kind`` is a short key)."""

    kind: str
    message: str

    def to_dict(self) -> dict:
        return {"kind": self.kind, "message": self.message}


@dataclass(frozen=True)
class PhaseEvaluation:
    """The metrics of every pair in one phase."""

    phase: Phase
    metrics: tuple[AxisMetrics, ...]

    def axis(self, name: str) -> AxisMetrics | None:
        return next((m for m in self.metrics if m.axis == name), None)

    def to_dict(self) -> dict:
        out = self.phase.to_dict()
        out["metrics"] = [m.to_dict() for m in self.metrics]
        return out


@dataclass(frozen=True)
class FlightEvaluation:
    """One flight: its phases with metrics, and the step/bandwidth analysis per axis."""

    flight: Flight
    phases: tuple[PhaseEvaluation, ...]
    responses: tuple[AxisResponse, ...] = ()

    @property
    def index(self) -> int:
        return self.flight.index

    def phase(self, name: str) -> PhaseEvaluation | None:
        return next((p for p in self.phases if p.phase.name == name), None)

    @property
    def ending(self) -> str | None:
        return self.flight.ending

    @property
    def flags(self) -> tuple[Flag, ...]:
        return self.flight.flags

    def to_dict(self) -> dict:
        out = self.flight.to_dict()
        out["phases"] = [p.to_dict() for p in self.phases]
        out["response"] = [r.to_dict() for r in self.responses]
        return out


@dataclass(frozen=True, eq=False)
class Evaluation:
    """Everything :func:`evaluate` found. ``pairs`` holds the aligned series per axis."""

    log: FlightLog
    flights: tuple[FlightEvaluation, ...]
    pairs: dict[str, SignalPair]
    issues: tuple[Issue, ...] = ()
    phases_overridden: bool = False
    flags: tuple[Flag, ...] = ()
    percent_basis: str = "flight"

    def flight(self, index: int) -> FlightEvaluation:
        return next(f for f in self.flights if f.index == index)

    def pair(self, axis: str) -> SignalPair | None:
        return self.pairs.get(axis)

    def log_info(self) -> dict:
        src = self.log.source
        try:
            sha = src.sha256
        except OSError:
            sha = None
        fw = self.log.firmware
        return {"path": src.path, "sha256": sha, "format": src.format, "vehicle": self.log.vehicle,
                "firmware": fw.string if fw is not None else None,
                "firmware_version": fw.version if fw is not None else None,
                "duration_s": self.log.duration_s}

    def to_dict(self) -> dict:
        """The ``flightlog.metrics/1`` document (may still hold NaN: dump with jsonout.dumps)."""
        issues = [i.to_dict() for i in self.issues]
        issues += [{"kind": p.kind, "message": p.message} for p in self.log.issues]
        return {"schema": SCHEMA, "log": self.log_info(), "phases_source": "override" if self.phases_overridden
                else "auto", "percent_basis": self.percent_basis, "percent_convention": _PERCENT_WORDS[self.percent_basis],
                "pairs": [_pair_summary(p) for p in self.pairs.values()],
                "flights": [f.to_dict() for f in self.flights], "flags": [f.to_dict() for f in self.flags],
                "issues": issues}

    def to_frame(self) -> "pd.DataFrame":
        """One row per flight, phase and axis with every metric (long format)."""
        import pandas as pd

        rows = []
        for f in self.flights:
            for pe in f.phases:
                for m in pe.metrics:
                    row = {"flight": f.index, "ending": f.flight.ending, "phase": pe.phase.name,
                           "phase_start_s": pe.phase.start_s, "phase_end_s": pe.phase.end_s, "source": pe.phase.source,
                           "flags": "; ".join(sorted({g.kind for g in f.flight.flags}))}
                    d = m.to_dict()
                    d["excluded_s"] = _union_length(m.excluded)
                    for key in ("excluded", "excluded_reasons", "gaps"):
                        d.pop(key)
                    for key in ("percent_frame_dependent", "withheld", "percent_withheld"):
                        d[key] = d[key] or ""
                    row.update(d)
                    rows.append(row)
        columns = ["flight", "ending", "flags", "phase", "phase_start_s", "phase_end_s", "source", "axis", "quantity",
                   "unit", "desired", "actual", "scale", "desired_scale", "n", "coverage", "excluded_s",
                   "mean_abs_error", "std_error", "percent_of_mean_actual", "percent_basis", "percent_denominator",
                   "percent_frame_dependent", "bias", "rmse", "max_abs_error", "p95_abs_error", "mean_abs_actual",
                   "withheld", "percent_withheld"]
        return pd.DataFrame(rows, columns=columns)


_PERCENT_WORDS = {
    "flight": "error as % of the mean |actual| over the whole flight: one denominator for all its phases "
              "(the paper's Tables I-II)",
    "phase": "error as % of the mean |actual| within each phase",
}


def _union_length(intervals) -> float:
    """Total length (s) covered by possibly overlapping intervals."""
    total, end = 0.0, -np.inf
    for iv in sorted(intervals, key=lambda i: i.start_s):
        start = max(iv.start_s, end)
        if iv.end_s > start:
            total += iv.end_s - start
        end = max(end, iv.end_s)
    return float(total)


def _pair_summary(pair: SignalPair) -> dict:
    s = pair.spec
    return {"axis": s.axis, "quantity": s.quantity, "unit": s.unit, "desired": s.desired, "actual": s.actual,
            "scale": s.actual_scale, "desired_scale": s.desired_scale, "n": int(pair.time_s.size),
            "n_valid": int(pair.valid.sum()), "rate_hz": pair.rate_hz, "note": s.note}


def _needed(log: FlightLog) -> list[str]:
    """One ``desired vs actual`` description per setpoint message that would do, for this format."""
    tlog = log.source.format == "tlog"
    seen: dict[str, str] = {}
    for specs in CANDIDATES.values():
        for spec in specs:
            if is_mavlink(spec.desired_message) == tlog and spec.desired_message not in seen:
                seen[spec.desired_message] = f"{spec.desired} vs {spec.actual}"
    return list(seen.values())


def evaluate(
    log: FlightLog,
    *,
    overrides: str | Sequence[Phase] | None = None,
    axes: Iterable[str] | None = None,
    phase_params: PhaseParameters = DEFAULT_PHASE_PARAMETERS,
    signal_params: SignalParameters = DEFAULT_SIGNAL_PARAMETERS,
    metric_params: MetricParameters = DEFAULT_METRIC_PARAMETERS,
    responses: bool = True,
    require_pairs: bool = True,
    percent_basis: str = "flight",
) -> Evaluation:
    """Evaluate the tracking of every setpoint in ``log`` per flight, phase and axis.

    Parameters
    ----------
    log : FlightLog
    overrides : str or sequence of Phase, optional
        Explicit phases (``"takeoff=A:B,flight=B:C,land=C:D"``, seconds since boot); the log is
        then one flight with exactly those phases (crash windows found in it are still excluded).
    axes : iterable of str, optional
        Restrict to these axes (see :data:`flightlog.evaluation.signals.AXES`).
    responses : bool
        Also detect setpoint steps and estimate the tracking bandwidth per flight and axis.
    require_pairs : bool
        When False, a log without any desired/actual pair still gives an Evaluation: its
        flights and phases without metrics, and a ``no_pairs`` issue saying what is missing.
    percent_basis : {"flight", "phase"}
        Denominator of the percentages: the flight's mean |actual| for all its phases (the
        paper's convention, default) or each phase's own.

    Raises
    ------
    flightlog.errors.MissingMessageError
        The log holds no desired/actual pair at all (and ``require_pairs`` is True).
    flightlog.errors.UsageError
        ``overrides`` is malformed, lies outside the log's time span or selects no sample.
    """
    if percent_basis not in PERCENT_BASES:
        raise UsageError(f"percent basis {percent_basis!r}: use {' or '.join(PERCENT_BASES)}")
    issues: list[Issue] = []
    override_phases = None
    if overrides is not None:
        override_phases = parse_phase_spec(overrides) if isinstance(overrides, str) else tuple(overrides)
        _check_within_log(log, override_phases)
    specs = discover(log, axes)
    if not specs:
        missing = MissingMessageError(_needed(log), log.messages.keys(),
                                      what=f"{log.source.path}: no desired/actual pair for tracking metrics")
        if require_pairs:
            raise missing
        issues.append(Issue("no_pairs", str(missing)))
    log_end = log.time_range_s[1]
    pairs = {axis: extract_once(log, spec, signal_params, log_end_s=log_end) for axis, spec in specs.items()}
    seg = segment_log(log, phase_params)
    unscored = tuple(w for f in seg.flights for w in f.unscored) + on_the_ground(seg.flights)
    pairs = {axis: without(pair, unscored) for axis, pair in pairs.items()}
    extra = pair_flags(pairs, signal_params)
    if override_phases is not None:
        flights = _override_flight(override_phases, seg, extra)
        if pairs:
            _check_samples(log, flights[0], pairs)
        outside: tuple[Flag, ...] = ()
    else:
        flights, outside = _with_pair_flags(seg, extra)
        issues += [Issue("phases", note) for note in seg.notes]
        if not flights and specs:  # (without pairs the no_pairs issue already says there is nothing to score)
            issues.append(Issue("no_flight", "no flight found; give explicit phases to evaluate a time window"))
    for axis, pair in pairs.items():
        if not pair.valid.any():
            issues.append(Issue("pair_inactive", f"{pair.spec.desired} vs {pair.spec.actual}: no sample with "
                                                  f"the {pair.spec.loop} loop in control"))
    # a pair too slow for its loop gets no number (the low_rate flag says so): its samples describe
    # the samples, not the loop, and a cross-message pair's interpolation error is then of the
    # size of the tracking error itself
    withheld = {a: (f"{p.spec.desired} vs {p.spec.actual} {why}" if (why := rate_shortfall(p, signal_params)) else "")
                for a, p in pairs.items()}
    results = []
    for flight in flights:
        denominators = {a: mean_abs_actual(pairs[a], flight.phases) for a in pairs} if percent_basis == "flight" \
            else {a: None for a in pairs}
        phase_results = tuple(
            PhaseEvaluation(ph, tuple(window_metrics(pairs[a], ph.start_s, ph.end_s, metric_params,
                                                     denominator=denominators[a], withheld=withheld[a])
                                      for a in pairs))
            for ph in flight.phases)
        resp = tuple(axis_response(pairs[a], flight.start_s, flight.end_s) for a in pairs) if responses else ()
        results.append(FlightEvaluation(flight, phase_results, resp))
    return Evaluation(log=log, flights=tuple(results), pairs=pairs, issues=tuple(issues),
                      phases_overridden=overrides is not None, flags=outside, percent_basis=percent_basis)


def on_the_ground(flights: Sequence[Flight]) -> tuple[Interval, ...]:
    """The ground time inside each flight's phases: from the flight's start to its liftoff (the
    takeoff phase opens before it) and from its touchdown to its end (the land phase closes after
    it). The ground, not the controller, holds the vehicle there: a height target below the
    ground, an attitude target against the legs are not tracking errors, so no pair is scored
    there (a touchdown bounce included)."""
    out = []
    for f in flights:
        if np.isfinite(f.liftoff_s) and f.liftoff_s > f.start_s:
            out.append(Interval(f.start_s, f.liftoff_s, f"on the ground before the liftoff at {f.liftoff_s:.1f} s"))
        if np.isfinite(f.touchdown_s) and f.end_s > f.touchdown_s:
            out.append(Interval(f.touchdown_s, f.end_s, f"on the ground after the touchdown at {f.touchdown_s:.1f} s"))
    return tuple(out)


def without(pair: SignalPair, windows: Sequence[Interval]) -> SignalPair:
    """``pair`` with the samples inside ``windows`` excluded (each window keeps its reason)."""
    if not windows:
        return pair
    hit = in_intervals(pair.time_s, windows)
    if not hit.any():
        return pair
    excluded = tuple(sorted(pair.excluded + tuple(windows), key=lambda i: (i.start_s, i.end_s)))
    return replace(pair, valid=pair.valid & ~hit, excluded=excluded)


def _span_text(log: FlightLog) -> str:
    t0, t1 = log.time_range_s
    return f"{t0:.2f}-{t1:.2f} s since boot" if np.isfinite(t0) else "no timed records"


def _check_within_log(log: FlightLog, phases: Sequence[Phase]) -> None:
    t0, t1 = log.time_range_s
    for ph in phases:
        if not (np.isfinite(t0) and ph.end_s > t0 and ph.start_s < t1):
            raise UsageError(f"{log.source.path}: phase {ph.name} {ph.start_s:g}-{ph.end_s:g} s lies outside the "
                             f"log's time span ({_span_text(log)})")


def _check_samples(log: FlightLog, flight: Flight, pairs: dict[str, SignalPair]) -> None:
    for ph in flight.phases:
        if not any((p.window(ph.start_s, ph.end_s) & p.valid).any() for p in pairs.values()):
            raise UsageError(f"{log.source.path}: phase {ph.name} {ph.start_s:g}-{ph.end_s:g} s selects no valid "
                             f"sample of any pair (the log spans {_span_text(log)})")


def _override_flight(phases: tuple[Phase, ...], seg: Segmentation, extra: list[Flag]) -> list[Flight]:
    """The one flight of explicit phases, with the flags and crash window that fall inside it."""
    (flight,) = flights_from_phases(phases)
    flags = [f for f in list(seg.flags) + [g for fl in seg.flights for g in fl.flags] + extra
             if f.overlaps(flight.start_s, flight.end_s)]
    crash = next((f.crash_window for f in seg.flights if f.crash_window is not None
                  and f.crash_window.start_s < flight.end_s and f.crash_window.end_s > flight.start_s), None)
    return [replace(flight, flags=sort_flags(flags), crash_window=crash)]


def _with_pair_flags(seg: Segmentation, extra: list[Flag]) -> tuple[list[Flight], tuple[Flag, ...]]:
    flights, used = [], set()
    for f in seg.flights:
        mine = [g for g in extra if g.overlaps(f.start_s, f.end_s)]
        used.update(mine)
        flights.append(replace(f, flags=sort_flags(f.flags + tuple(mine))))
    return flights, sort_flags(list(seg.flags) + [g for g in extra if g not in used])


def metrics_document(log: FlightLog, *, phases_spec: str | None = None, **kwargs) -> dict:
    """The ``flightlog.metrics/1`` dict of ``log`` (see :func:`evaluate` for the arguments)."""
    return evaluate(log, overrides=phases_spec, **kwargs).to_dict()
