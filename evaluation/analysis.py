"""Everything the report shows beyond the tracking tables, computed once per log: the verdict per
flight, vibration, spectra and filters, motors, battery, rate-loop step responses and the
parameter table (the ``flightlog.analysis/1`` document).

Typical use::

    from flightlog.evaluation import evaluate
    from flightlog.evaluation.analysis import analyse

    ev = evaluate(log)
    result = analyse(ev)
    result.verdict.flights[0].headline     # "FAIL: crash at 812.3 s: ..."
    result.to_dict()                       # the JSON sidecar's "analysis" block

Each flight is measured over its own windows (:class:`~flightlog.evaluation.logseries.FlightWindow`):
vibration, spectra, motors and EKF over the airborne time before any crash, the battery over the
armed interval (the rest before liftoff is its resting voltage).
"""

from __future__ import annotations

from dataclasses import dataclass

from flightlog.evaluation.ekfvariance import EkfVariance, ekf_variance
from flightlog.evaluation.filters import FilterSettings, NotchTrack, filter_settings, notch_tracks
from flightlog.evaluation.flags import Flag
from flightlog.evaluation.logseries import FlightWindow, flight_window
from flightlog.evaluation.motors import Motors, motors
from flightlog.evaluation.parameters import ParameterTable, parameter_table
from flightlog.evaluation.power import Power, PowerParameters, power
from flightlog.evaluation.spectra import (DEFAULT_SPECTRUM_PARAMETERS, Spectrogram, Spectrum, SpectrumParameters,
                                          batch_blocks, spectra, spectrogram)
from flightlog.evaluation.stepresponse import DEFAULT_STEP_PARAMETERS, StepResponseParameters, StepResponses, step_responses
from flightlog.evaluation.verdict import (DEFAULT_THRESHOLDS, FlightVerdict, LogVerdict, VerdictThresholds,
                                          flight_verdict, log_verdict)
from flightlog.evaluation.vibration import Vibration, vibration
from flightlog.log import FlightLog

SCHEMA = "flightlog.analysis/1"


@dataclass(frozen=True, eq=False)
class FlightAnalysis:
    """The analyses of one flight."""

    flight: object
    window: FlightWindow
    verdict: FlightVerdict
    vibration: Vibration
    spectra: tuple[Spectrum, ...]
    notch_tracks: tuple[NotchTrack, ...]
    motors: Motors
    power: Power
    ekf: EkfVariance

    @property
    def index(self) -> int:
        return self.window.index

    def to_dict(self) -> dict:
        return {"flight": self.index, "window": self.window.to_dict(), "verdict": self.verdict.to_dict(),
                "vibration": self.vibration.to_dict(), "spectra": [s.to_dict() for s in self.spectra],
                "notch_tracks": [t.to_dict() for t in self.notch_tracks], "motors": self.motors.to_dict(),
                "power": self.power.to_dict(), "ekf": self.ekf.to_dict()}


@dataclass(frozen=True, eq=False)
class ReportAnalysis:
    """The analyses of a log (see the module docstring)."""

    log: FlightLog
    flights: tuple[FlightAnalysis, ...]
    verdict: LogVerdict
    filters: FilterSettings
    parameters: ParameterTable
    step_response: StepResponses
    spectrum_params: SpectrumParameters = DEFAULT_SPECTRUM_PARAMETERS

    def flight(self, index: int) -> FlightAnalysis | None:
        return next((f for f in self.flights if f.index == index), None)

    def spectrogram(self, flight: int, *, sensor: str = "gyro", instance: int = 0, source: str = "auto",
                    stage: str | None = None) -> Spectrogram:
        """Spectrogram of one sensor over a flight's airborne time (computed on demand: it is
        large, and not part of :meth:`to_dict`)."""
        fa = self.flight(flight)
        if fa is None:
            raise KeyError(f"no flight {flight} (flights: {[f.index for f in self.flights]})")
        lo, hi = fa.window.measured
        return spectrogram(self.log, lo, hi, sensor=sensor, instance=instance, source=source, stage=stage,
                           params=self.spectrum_params)

    def to_dict(self) -> dict:
        """The ``flightlog.analysis/1`` document (JSON-ready: no NaN)."""
        return {"schema": SCHEMA, "verdict": self.verdict.to_dict(), "flights": [f.to_dict() for f in self.flights],
                "filters": self.filters.to_dict(), "parameters": self.parameters.to_dict(),
                "step_response": self.step_response.to_dict()}


def _ground_tests(flags: tuple[Flag, ...]) -> int:
    return sum(1 for f in flags if f.kind == "ground_test")


def analyse_log(log: FlightLog, flights, *, pairs=None, log_flags: tuple[Flag, ...] = (),
                thresholds: VerdictThresholds = DEFAULT_THRESHOLDS,
                step_params: StepResponseParameters = DEFAULT_STEP_PARAMETERS,
                spectrum_params: SpectrumParameters = DEFAULT_SPECTRUM_PARAMETERS) -> ReportAnalysis:
    """The analyses of ``log`` for ``flights`` (``Flight`` objects); ``pairs`` the already
    extracted signal pairs (reused for the rate step response), ``log_flags`` the flags outside
    flights (ground tests are counted for the verdict's note)."""
    settings = filter_settings(log)
    blocks = batch_blocks(log)
    out = []
    for flight in flights:
        w = flight_window(flight)
        lo, hi = w.measured
        vib = vibration(log, lo, hi, percentile=thresholds.vibration_percentile)
        mot = motors(log, lo, hi)
        pw = power(log, w.armed_start_s, w.armed_end_s, liftoff_s=lo, touchdown_s=hi,
                   params=PowerParameters(hold_s=thresholds.battery_hold_s))
        var = ekf_variance(log, lo, hi, thresholds.ekf_variance)
        verdict = flight_verdict(log, flight, thresholds=thresholds, window=w, vibration=vib, motors=mot, power=pw,
                                 ekf=var)
        out.append(FlightAnalysis(flight, w, verdict, vib, spectra(log, lo, hi, spectrum_params, blocks),
                                  notch_tracks(log, settings, lo, hi), mot, pw, var))
    verdict = log_verdict(log, flights, thresholds=thresholds, verdicts=[f.verdict for f in out],
                          ground_tests=_ground_tests(log_flags))
    return ReportAnalysis(log, tuple(out), verdict, settings, parameter_table(log, flights),
                          step_responses(log, flights, pairs=pairs, params=step_params), spectrum_params)


def analyse(evaluation, *, thresholds: VerdictThresholds = DEFAULT_THRESHOLDS,
            step_params: StepResponseParameters = DEFAULT_STEP_PARAMETERS,
            spectrum_params: SpectrumParameters = DEFAULT_SPECTRUM_PARAMETERS) -> ReportAnalysis:
    """The analyses of an :class:`~flightlog.evaluation.document.Evaluation` (its flights, pairs
    and flags: nothing is segmented twice)."""
    flights = [f.flight for f in evaluation.flights]
    return analyse_log(evaluation.log, flights, pairs=evaluation.pairs, log_flags=tuple(evaluation.flags),
                       thresholds=thresholds, step_params=step_params, spectrum_params=spectrum_params)
