"""Flights and their phases (takeoff / flight / land), each boundary with the reason it was chosen,
how each flight ended, and what happened in it (DESIGN.md section 3).

:func:`segment_log` follows these rules; every threshold is a :class:`PhaseParameters` field.

1. **Armed intervals** (:func:`flightlog.arming.armed_intervals`, the model's one rule). Without
   any arming record the whole log is searched for airborne time (with a note).
2. **Airborne spans** inside each interval. Lift needs thrust: the throttle (or motor output) at
   or above half the hover throttle (:mod:`flightlog.evaluation.lift`, the land detector's own
   criterion). A span is a run of lift, bridged where the throttle dips while the vehicle is still
   up, merged over less than ``ground_merge_s`` on the ground (land-detector chatter), and kept
   only if the height rose ``min_flight_height_m`` while lifting. The spans of one armed interval
   are one flight (DESIGN: a flight is an arm -> disarm interval); the ground time between hops is
   flagged ``touch_and_go`` and not scored. Lift without a
   rise, or a height change without lift (baro / EKF drift), is a **ground test**: flagged, not
   flown. Without a throttle signal: EV 28 NOT_LANDED / EV 18 LAND_COMPLETE, else the height.
3. **Liftoff** is where lift began; **touchdown** where the height came back to the ground
   (within ``touchdown_band_m``) at the end of the span, or the throttle fell below lift.
4. **Crash** (:mod:`flightlog.evaluation.crash`): ERR CRASH_CHECK, attitude beyond the lean limit
   or inverted and never recovered, a fall into an impact, a crash-check disarm. The crash window
   (loss of control to the end of the flight) belongs to no phase and is not scored or replayed.
   A disarm while still in the air without such evidence ends the flight ``disarmed_in_air``.
5. **Takeoff** runs from ``takeoff_lead_s`` before liftoff until the initial ascent ends: the
   climb rate stays below a fraction (``climb_fraction``) of the ascent's own peak climb rate for
   ``plateau_hold_s`` (so slow climbs end when *they* level off), never above
   ``plateau_climb_mps``.
6. **Land** is the final descent that ends in touchdown: it starts at the end of the last
   ``plateau_hold_s`` stretch that was not descending faster than a fraction
   (``descent_fraction``) of the final descent's own rate (never above ``descent_mps``), or at the
   entry into LAND mode if that mode was then held until touchdown and the entry is earlier. A
   LAND / RTL entry that is later abandoned opens nothing (it is flagged ``aborted_land``). It ends
   ``land_trail_s`` after touchdown.
7. **Flight** is what lies between.

Every flight gets an ``ending`` (``landed``, ``crash``, ``disarmed_in_air``, ``log_end``) and its
:class:`~flightlog.evaluation.flags.Flag` list. Ground vehicles (rover, boat) get one ``flight``
phase per armed interval. Explicit phases (:func:`parse_phase_spec`, seconds since boot) bypass
all of this. Times are seconds since boot (``time_s``).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from flightlog import ardupilot
from flightlog.arming import ArmedInterval, armed_intervals
from flightlog.errors import UsageError
from flightlog.evaluation.crash import (DEFAULT_CRASH_PARAMETERS, CrashParameters, detect_crash, impact_flags,
                                        impacts)
from flightlog.evaluation.flags import Flag, log_flags, sort_flags, true_runs
from flightlog.evaluation.height import HEIGHT_SOURCES, HeightParameters, HeightTrack
from flightlog.evaluation.height import height_track as _height_track
from flightlog.evaluation.lift import DEFAULT_LIFT_PARAMETERS, LiftParameters, ThrottleTrack, throttle_track
from flightlog.ardupilot import HELI_SCOPE, log_heli_evidence
from flightlog.evaluation.signals import Interval, mode_changes
from flightlog.log import FlightLog
from flightlog.timegaps import TimeGap, logging_gaps

__all__ = ["PHASE_NAMES", "ENDINGS", "HEIGHT_SOURCES", "PhaseParameters", "Phase", "Flight", "Segmentation",
           "AirborneSpan", "segment", "segment_log", "height_track", "parse_phase_spec", "flights_from_phases"]

PHASE_NAMES = ("takeoff", "flight", "land")
ENDINGS = ("landed", "crash", "disarmed_in_air", "log_end")
GROUND_VEHICLES = frozenset({"rover", "boat"})
#: ArduCopter's land detector sets LAND_COMPLETE (EV 18) once its landed conditions have held this
#: long (LAND_DETECTOR_TRIGGER_SEC, ArduCopter/config.h; land_detector.cpp): contact came at least
#: that much earlier
LAND_DETECTOR_TRIGGER_S = 1.0


@dataclass(frozen=True)
class PhaseParameters:
    """Thresholds of the segmentation (heights in m, rates in m/s, times in s).

    Attributes
    ----------
    liftoff_height_m : float
        Rise above the ground that means up (1.0); a third of it is "at the ground".
    min_flight_height_m : float
        A span must climb this high while lifting to be a flight (0.5).
    ground_merge_s : float
        Airborne spans separated by less ground time than this are one flight (10).
    min_airborne_s : float
        Without a height signal, shorter spans are dropped (2).
    plateau_climb_mps, plateau_hold_s : float
        The takeoff ends when the climb rate stays below ``climb_fraction`` of the ascent's
        recent peak climb (at most 0.3 m/s) for 2 s, at least ``liftoff_height_m`` up.
    climb_fraction : float
        (0.25).
    descent_mps, descent_fraction : float
        Descending is sinking faster than ``descent_fraction`` (0.3) of the final descent's
        own rate, at most 0.2 m/s.
    min_rate_mps : float
        Rate thresholds never go below the height signal's own climb-rate noise on the ground
        before liftoff (three robust standard deviations, at least 0.01 m/s) and never need more
        than this floor (0.05 m/s, smoothed baro noise).
    touchdown_band_m, touchdown_lag_s : float
        Height above the final ground level that counts as touched down (0.3 m); the touchdown
        moves back from the throttle drop to the height's arrival there when that is at most
        2 s earlier, or when the vehicle then stayed at the ground with the throttle below
        ``rest_fraction`` (0.95) of the hover throttle (resting, not hovering).
    min_lift_s : float
        Lift shorter than this (a throttle blip) on the ground starts nothing (0.5 s).
    liftoff_fraction : float
        Liftoff is looked for once the throttle reaches this fraction of the hover throttle
        (thrust near the weight, 0.7): a slow throttle ramp lifts nothing before, and the prop wash
        moves the baro.
    climb_memory_s : float
        The climb's own peak rate is taken over the last 20 s, so a slow climb after a fast hop
        is judged against its own rate.
    settle_window_s, settle_rise_m : float
        Not settled where the height goes on rising steadily (never dipping) by more than
        0.3 m within the next 10 s: a climb slower than the rate threshold is still a climb.
    takeoff_lead_s, land_trail_s : float
        Ground time kept before liftoff and after touchdown (1.0 s each).
    smooth_s, grid_dt_s : float
        Height is resampled to ``grid_dt_s`` (0.1 s) and smoothed over ``smooth_s`` (2.0 s).
    no_height_phase_s : float
        Without a height signal takeoff and land are this long (10 s).
    lift, crash : LiftParameters, CrashParameters
        Lift and crash thresholds.
    """

    liftoff_height_m: float = 1.0
    min_flight_height_m: float = 0.5
    ground_merge_s: float = 10.0
    min_airborne_s: float = 2.0
    plateau_climb_mps: float = 0.3
    plateau_hold_s: float = 2.0
    climb_fraction: float = 0.25
    descent_mps: float = 0.2
    descent_fraction: float = 0.3
    min_rate_mps: float = 0.05
    touchdown_band_m: float = 0.3
    touchdown_lag_s: float = 2.0
    rest_fraction: float = 0.95
    min_lift_s: float = 0.5
    liftoff_fraction: float = 0.7
    climb_memory_s: float = 20.0
    settle_window_s: float = 10.0
    settle_rise_m: float = 0.3
    takeoff_lead_s: float = 1.0
    land_trail_s: float = 1.0
    smooth_s: float = 2.0
    grid_dt_s: float = 0.1
    no_height_phase_s: float = 10.0
    lift: LiftParameters = field(default=DEFAULT_LIFT_PARAMETERS)
    crash: CrashParameters = field(default=DEFAULT_CRASH_PARAMETERS)

    @property
    def height(self) -> HeightParameters:
        return HeightParameters(grid_dt_s=self.grid_dt_s, smooth_s=self.smooth_s)


DEFAULT_PHASE_PARAMETERS = PhaseParameters()


@dataclass(frozen=True)
class Phase:
    """One phase ``[start_s, end_s)`` with the reasons for both boundaries.

    ``source`` is ``"auto"`` (found by :func:`segment`) or ``"override"`` (given by the user).
    """

    name: str
    start_s: float
    end_s: float
    source: str = "auto"
    start_reason: str = ""
    end_reason: str = ""

    @property
    def duration_s(self) -> float:
        return self.end_s - self.start_s

    @property
    def reason(self) -> str:
        return f"start: {self.start_reason}; end: {self.end_reason}"

    def to_dict(self) -> dict:
        return {"name": self.name, "start_s": self.start_s, "end_s": self.end_s, "source": self.source,
                "reason": self.reason, "start_reason": self.start_reason, "end_reason": self.end_reason}


@dataclass(frozen=True)
class Flight:
    """One flight: the armed (or airborne) interval, its phases, how it ended and what happened.

    Attributes
    ----------
    index : int
        1-based number of the flight in the log.
    start_s, end_s : float
        Arm and disarm (or the airborne interval when no arming is logged).
    phases : tuple of Phase
    liftoff_s, touchdown_s : float
        NaN when unknown (overrides; no touchdown before a crash or the log's end).
    start_reason, end_reason : str
    height_source : str
        ``MSG.Field`` of the height signal used ("" when none).
    ending : str or None
        ``landed``, ``crash``, ``disarmed_in_air`` or ``log_end``; None for phases given by the
        user (nothing was judged).
    ending_reason : str
    flags : tuple of Flag
        Everything flagged inside the flight (see :mod:`flightlog.evaluation.flags`).
    crash_window : Interval or None
        Loss of control to the end of the flight: no phase, not scored, not replayed.
    ground_windows : tuple of Interval
        Ground time between hops of one armed interval (touch and go): not scored.
    """

    index: int
    start_s: float
    end_s: float
    phases: tuple[Phase, ...]
    liftoff_s: float = float("nan")
    touchdown_s: float = float("nan")
    start_reason: str = ""
    end_reason: str = ""
    height_source: str = ""
    ending: str | None = None
    ending_reason: str = ""
    flags: tuple[Flag, ...] = ()
    crash_window: Interval | None = None
    ground_windows: tuple[Interval, ...] = ()

    def phase(self, name: str) -> Phase | None:
        return next((p for p in self.phases if p.name == name), None)

    @property
    def unscored(self) -> tuple[Interval, ...]:
        """Windows of the flight that are neither scored nor replayed: the ground time between hops
        and the crash window (which belongs to no phase)."""
        return self.ground_windows + ((self.crash_window,) if self.crash_window is not None else ())

    def to_dict(self) -> dict:
        cw = self.crash_window
        return {"index": self.index, "start_s": self.start_s, "end_s": self.end_s,
                "liftoff_s": self.liftoff_s, "touchdown_s": self.touchdown_s,
                "start_reason": self.start_reason, "end_reason": self.end_reason,
                "height_source": self.height_source, "ending": self.ending, "ending_reason": self.ending_reason,
                "flags": [f.to_dict() for f in self.flags],
                "crash_window": None if cw is None else {"start_s": cw.start_s, "end_s": cw.end_s,
                                                         "reason": cw.reason},
                "unscored": [{"start_s": w.start_s, "end_s": w.end_s, "reason": w.reason} for w in self.unscored],
                "phases": [p.to_dict() for p in self.phases]}


@dataclass(frozen=True)
class Segmentation:
    """Result of :func:`segment_log`: the flights, what the segmentation had to say, and the
    flags outside every flight (ground tests, gaps and errors while on the ground)."""

    flights: tuple[Flight, ...]
    notes: tuple[str, ...] = ()
    flags: tuple[Flag, ...] = ()


@dataclass(frozen=True)
class AirborneSpan:
    """One airborne span inside an armed interval (s since boot).

    ``touched_down`` is False when the span reaches the end of the interval in the air (or
    without evidence of a touchdown); ``touchdown_s`` is then where the span stops.
    """

    liftoff_s: float
    touchdown_s: float
    liftoff_reason: str
    touchdown_reason: str
    touched_down: bool
    ground_m: float = float("nan")


def height_track(log: FlightLog, params: PhaseParameters = DEFAULT_PHASE_PARAMETERS) -> HeightTrack | None:
    """The height track the segmentation uses (:func:`flightlog.evaluation.height.height_track`)."""
    return _height_track(log, params.height)


# ----------------------------------------------------------------------------- helpers


def _ground_level(track: HeightTrack, lo: float, hi: float) -> float:
    """Median height in [lo, hi); without samples there, the median of the first 2 s after ``lo``."""
    ok = np.isfinite(track.height_m)
    sel = track.at(lo, hi) & ok
    if not sel.any():
        after = np.flatnonzero(ok & (track.time_s >= lo))
        if after.size == 0:
            return float("nan")
        sel = track.at(track.time_s[after[0]], track.time_s[after[0]] + 2.0) & ok
    return float(np.median(track.height_m[sel]))


def _hold_count(p: PhaseParameters) -> int:
    return max(1, int(round(p.plateau_hold_s / p.grid_dt_s)))


def _first_held(mask: np.ndarray, hold: int) -> int | None:
    """Index of the first sample from which ``mask`` holds for ``hold`` samples."""
    if mask.size < hold:
        return None
    run = np.convolve(mask.astype(np.int32), np.ones(hold, dtype=np.int32), mode="valid")
    ok = np.flatnonzero(run == hold)
    return int(ok[0]) if ok.size else None


def _last_held_end(mask: np.ndarray, hold: int) -> int | None:
    """Index just after the last stretch of ``hold`` samples where ``mask`` holds."""
    if mask.size < hold:
        return None
    run = np.convolve(mask.astype(np.int32), np.ones(hold, dtype=np.int32), mode="valid")
    ok = np.flatnonzero(run == hold)
    return int(ok[-1] + hold) if ok.size else None


# ----------------------------------------------------------------------------- airborne spans


def _spans_from_lift(track: HeightTrack | None, thr: ThrottleTrack, lo: float, hi: float,
                     p: PhaseParameters, gaps: tuple[TimeGap, ...] = ()) -> tuple[list[AirborneSpan], list[Flag]]:
    """Airborne spans from the throttle (lift) confirmed by the height; ground-test flags."""
    sel = (thr.time_s >= lo) & (thr.time_s <= hi)
    t = thr.time_s[sel]
    lifting = thr.lifting()[sel]
    flags: list[Flag] = []
    why = (f"throttle {thr.source} at or above lift {thr.lift_threshold:.2f} ({p.lift.lift_fraction:g} x hover "
           f"{thr.hover:.2f}, {thr.hover_source})")
    if t.size == 0:
        return [], flags
    ground0 = _ground_level(track, lo - 1.0, lo + 3.0) if track is not None else float("nan")
    h = track.values_at(t) - ground0 if track is not None and np.isfinite(ground0) \
        else np.full(t.shape, np.nan)
    up = np.nan_to_num(h, nan=-np.inf) > p.liftoff_height_m / 2
    runs = [(a, b) for a, b in true_runs(lifting) if t[b] - t[a] >= p.min_lift_s or bool(up[a:b + 1].any())]
    merged: list[list[int]] = []
    for s, e in runs:
        if merged:
            ps, pe = merged[-1]
            gap_short = t[s] - t[pe] < p.ground_merge_s
            stayed_up = bool(up[pe:s + 1].all())
            if gap_short or stayed_up:
                merged[-1][1] = e
                continue
        merged.append([s, e])
    spans: list[AirborneSpan] = []
    for s, e in merged:
        t_lift, t_end = float(t[s]), float(t[e])
        if track is not None:
            ground = _ground_level(track, t_lift - 3.0, t_lift + 0.5)
            in_run = track.at(t_lift, t_end + p.grid_dt_s) & np.isfinite(track.height_m)
            rise = float(np.max(track.height_m[in_run]) - ground) if in_run.any() and np.isfinite(ground) else math.nan
            if np.isfinite(rise) and rise < p.min_flight_height_m:
                flags.append(Flag("ground_test", t_lift, t_end,
                                  f"motors lifting for {t_end - t_lift:.1f} s ({why}) but the height rose only "
                                  f"{max(rise, 0.0):.2f} m above the ground level ({track.source}; a "
                                  f"flight rises {p.min_flight_height_m:g} m or more): not a flight"))
                continue
        else:
            ground = float("nan")
            if t_end - t_lift < p.min_airborne_s:
                continue
        near = np.flatnonzero(thr.throttle[sel][s:e + 1] >= p.liftoff_fraction * thr.hover)
        t_thrust = float(t[s + near[0]]) if near.size else t_lift  # thrust near the weight
        t_lift, lift_why = _height_rise(track, t_thrust, t_end, ground, p, why)
        ends_lifting = e == t.size - 1 and hi - t_end <= 2.0  # still lifting when the armed time ends
        t_next = float(t[e + 1]) if e + 1 < t.size else hi
        touched, t_down, down_reason = _touchdown(track, t_lift, t_end, t_next, hi, ground, ends_lifting, thr, p, gaps)
        spans.append(AirborneSpan(t_lift, t_down, lift_why, down_reason, touched, ground))
    if not spans and track is not None and np.isfinite(ground0):
        inside = track.at(lo, hi) & np.isfinite(track.height_m)
        if inside.any():
            swing = float(np.ptp(track.height_m[inside]))
            if swing >= p.min_flight_height_m and not lifting.any():
                flags.append(Flag("ground_test", lo, hi,
                                  f"height ({track.source}) changed by {swing:.1f} m while the throttle never reached "
                                  f"lift ({thr.source} max {np.nanmax(thr.throttle[sel]):.2f} < "
                                  f"{thr.lift_threshold:.2f}): sensor drift, not flight"))
    if not spans and not flags:
        flags.append(Flag("ground_test", lo, hi, f"armed {hi - lo:.1f} s with the motors below lift "
                                                 f"({thr.source} max {np.nanmax(thr.throttle[sel]):.2f} < "
                                                 f"{thr.lift_threshold:.2f})"))
    return spans, flags


def _height_rise(track: HeightTrack | None, t_lift: float, t_end: float, ground: float, p: PhaseParameters,
                 why: str) -> tuple[float, str]:
    """Liftoff: where the height leaves the ground (last sample within half the touchdown band
    before it first exceeds the band, on the way to ``liftoff_height_m``), not before the
    throttle reached lift (motors can sit at lift throttle on the ground for a while)."""
    if track is None or not np.isfinite(ground):
        return t_lift, f"liftoff: {why}"
    sel = track.at(t_lift, t_end + p.grid_dt_s)
    t, h = track.time_s[sel], track.height_m[sel] - ground
    if not (np.nan_to_num(h, nan=-np.inf) > p.liftoff_height_m).any():
        return t_lift, f"liftoff: {why}"
    above = np.flatnonzero(np.nan_to_num(h, nan=-np.inf) > p.touchdown_band_m)
    low = np.flatnonzero(np.nan_to_num(h[: above[0]], nan=np.inf) <= p.touchdown_band_m / 2)
    t_rise = float(t[low[-1]]) if low.size else t_lift
    if t_rise - t_lift <= p.grid_dt_s:
        return t_lift, f"liftoff: {why}"
    return t_rise, (f"liftoff: the height left the ground ({track.source}) {t_rise - t_lift:.1f} s after the "
                    f"{why.split(' at or above')[0]} reached lift")


def _touchdown(track: HeightTrack | None, t_lift: float, t_end: float, t_next: float, hi: float, ground: float,
               ends_lifting: bool, thr: ThrottleTrack, p: PhaseParameters, gaps: tuple[TimeGap, ...] = ()
               ) -> tuple[bool, float, str]:
    """(touched down, time, reason) at the end of a lift run whose last lifting sample is at ``t_end``
    (``t_next``: the first sample below lift after it).

    The throttle falling below lift is a touchdown, moved back to where the height reached the
    ground when that is at most ``touchdown_lag_s`` earlier (a pilot cuts the throttle after
    contact). A run still lifting when the armed time ends touched down only if the height is
    back at the ground by then.
    """
    band = p.touchdown_band_m
    dropped = f"touchdown: throttle fell below lift ({thr.source})"
    hidden = next((g for g in gaps if t_end <= g.start_s + 1.0 and g.end_s <= t_next + 1.0), None)
    steps = np.diff(thr.time_s)
    thr_dt = float(np.median(steps[steps > 0])) if (steps > 0).any() else 0.0
    if hidden is None and not ends_lifting and t_next - t_end > max(2.0, 5.0 * thr_dt):
        hidden = TimeGap(t_end, t_next)  # the throttle stream stops (a thinned telemetry link)
    if hidden is not None and not ends_lifting:
        seen = _height_reaches_ground(track, t_end, t_next, ground, p) if track is not None else None
        if seen is not None:
            return True, seen, (f"touchdown: height back at the ground ({track.source}) while the throttle was not "
                                f"logged ({t_end:.1f}-{t_next:.1f} s)")
        return True, _into_gap(track, t_end, t_next, ground, p), (
            f"touchdown between {t_end:.1f} and {t_next:.1f} s, hidden by a gap in the data ({hidden.start_s:.1f}-"
            f"{hidden.end_s:.1f} s): estimated from the last height and descent rate before it")
    if track is None or not np.isfinite(ground):
        if ends_lifting:
            return False, hi, "the armed time ends with the motors still lifting"
        return True, t_next, dropped
    after = track.at(t_next, min(hi, t_next + 5.0)) & np.isfinite(track.height_m)
    ground_end = float(np.median(track.height_m[after])) if after.any() and not ends_lifting else ground
    sel = track.at(t_lift, t_end + p.grid_dt_s)
    t, h, c = track.time_s[sel], track.height_m[sel] - ground_end, track.climb_mps[sel]
    high = np.flatnonzero(np.nan_to_num(h, nan=-np.inf) > p.liftoff_height_m)
    t_low = None
    if high.size:  # at the ground: within the band and no longer sinking
        low = np.flatnonzero((np.nan_to_num(h[high[-1]:], nan=np.inf) <= band)
                             & (np.nan_to_num(c[high[-1]:], nan=-np.inf) > -p.descent_mps / 2))
        if low.size:
            t_low = float(t[high[-1] + low[0]])
    if not ends_lifting:
        if t_low is not None and t_next - p.touchdown_lag_s <= t_low <= t_next:
            return True, t_low, f"touchdown: height back within {band:g} m of the ground ({track.source})"
        t_rest = _settled(track, t_low, t_next) if t_low is not None and t_low < t_next else None
        if t_rest is not None and t_rest < t_next and _resting(track, thr, t_rest, t_next, ground_end, p):
            return True, t_rest, (f"touchdown: height settled at the ground ({track.source}) with the throttle below "
                                  f"hover until it fell below lift at {t_next:.1f} s")
        return True, t_next, dropped
    end_h = track.value_at(hi - 0.5) - ground
    if t_low is not None and np.isfinite(end_h) and end_h <= p.liftoff_height_m / 3:
        return True, t_low, f"touchdown: height back within {band:g} m of the ground ({track.source})"
    return False, hi, "the armed time ends with the vehicle in the air"


def _height_reaches_ground(track: HeightTrack, lo: float, hi: float, ground: float, p: PhaseParameters
                           ) -> float | None:
    """First time in [lo, hi] the height is back within the touchdown band of ``ground``."""
    sel = track.at(lo, hi) & np.isfinite(track.height_m)
    hit = np.flatnonzero(track.height_m[sel] - ground <= p.touchdown_band_m)
    return float(track.time_s[sel][hit[0]]) if hit.size else None


def _into_gap(track: HeightTrack | None, t_end: float, t_next: float, ground: float, p: PhaseParameters) -> float:
    """Touchdown time inside a gap: the last height above the ground divided by the last descent
    rate, from the last sample before the gap, clamped to the gap (its end without a descent)."""
    if track is None or not np.isfinite(ground):
        return t_next
    sel = track.at(t_end - 3.0, t_end + p.grid_dt_s) & np.isfinite(track.height_m)
    if not sel.any():
        return t_next
    h = float(track.height_m[sel][-1] - ground)
    rate = float(-np.nanmedian(track.climb_mps[sel][-10:]))
    if not np.isfinite(rate) or rate < p.min_rate_mps:
        return t_next
    return float(np.clip(float(track.time_s[sel][-1]) + max(h, 0.0) / rate, t_end, t_next))


def _settled(track: HeightTrack, lo: float, hi: float) -> float:
    """First time in [lo, hi) after which the height stays at its final level (within three times
    its noise over the last 3 s, at least 3 cm)."""
    sel = track.at(lo, hi) & np.isfinite(track.height_m)
    t, h = track.time_s[sel], track.height_m[sel]
    if t.size == 0:
        return lo
    rest = h[t >= hi - 3.0]
    level = float(np.median(rest)) if rest.size else float(h[-1])
    tol = max(0.03, 3.0 * float(np.std(rest))) if rest.size else 0.03
    off = np.flatnonzero(np.abs(h - level) > tol)
    return float(t[off[-1] + 1]) if off.size and off[-1] + 1 < t.size else (float(t[0]) if not off.size else lo)


def _resting(track: HeightTrack, thr: ThrottleTrack, lo: float, hi: float, ground_end: float,
             p: PhaseParameters) -> bool:
    """True when from ``lo`` to ``hi`` the height stays at the ground and the median throttle is
    below ``rest_fraction`` of the hover throttle (thrust below weight: resting, not hovering)."""
    sel = track.at(lo, hi) & np.isfinite(track.height_m)
    if not sel.any() or np.any(track.height_m[sel] - ground_end > p.touchdown_band_m):
        return False
    inside = (thr.time_s >= lo) & (thr.time_s < hi)
    return bool(inside.any() and np.median(thr.throttle[inside]) < p.rest_fraction * thr.hover)


def _spans_from_events(log: FlightLog, track: HeightTrack | None, lo: float, hi: float,
                       p: PhaseParameters) -> list[AirborneSpan]:
    """Airborne spans from EV 28 / EV 18 in [lo, hi] (no throttle signal)."""
    spans: list[list] = []
    cur: list | None = None
    events = sorted((e for e in log.events if lo <= e.time_s <= hi and e.id in (ardupilot.EV_NOT_LANDED,
                                                                                ardupilot.EV_LAND_COMPLETE)),
                    key=lambda e: e.time_s)
    for ev in events:
        if ev.id == ardupilot.EV_NOT_LANDED and cur is None:
            cur = [ev.time_s, None]
        elif ev.id == ardupilot.EV_LAND_COMPLETE and cur is not None:
            cur[1] = ev.time_s
            spans.append(cur)
            cur = None
    if cur is not None:
        cur[1] = None
        spans.append(cur)
    merged: list[list] = []
    for s in spans:
        if merged and merged[-1][1] is not None and s[0] - merged[-1][1] < p.ground_merge_s:
            merged[-1][1] = s[1]
        else:
            merged.append(list(s))
    out = []
    for up, down in merged:
        ground = _ground_level(track, up - 3.0, up + 0.5) if track is not None else float("nan")
        if down is None:
            out.append(AirborneSpan(up, hi, "liftoff (EV 28 NOT_LANDED)", "no LAND_COMPLETE before the end of the "
                                    "interval", False, ground))
        else:
            contact = max(up, down - LAND_DETECTOR_TRIGGER_S)
            out.append(AirborneSpan(up, contact, "liftoff (EV 28 NOT_LANDED)",
                                    f"touchdown (EV 18 LAND_COMPLETE at {down:.1f} s, less the land detector's "
                                    f"{LAND_DETECTOR_TRIGGER_S:g} s trigger time)", True, ground))
    return out


def _spans_from_height(track: HeightTrack, lo: float, hi: float, p: PhaseParameters) -> list[AirborneSpan]:
    """Airborne spans from the height alone (no throttle, no land-detector events)."""
    ground = _ground_level(track, lo, lo + 3.0)
    sel = track.at(lo, hi)
    t, h = track.time_s[sel], track.height_m[sel]
    if t.size == 0 or not np.isfinite(ground):
        return []
    up = np.nan_to_num(h - ground, nan=-np.inf) > p.liftoff_height_m
    low = np.nan_to_num(h - ground, nan=np.inf) <= p.liftoff_height_m / 3
    spans: list[AirborneSpan] = []
    for s, e in true_runs(up):
        before = np.flatnonzero(low[:s])
        after = np.flatnonzero(low[e:])
        t_up = float(t[before[-1]]) if before.size else float(t[s])
        t_down = float(t[e + after[0]]) if after.size else float(hi)
        if spans and t_up - spans[-1].touchdown_s < p.ground_merge_s:
            prev = spans.pop()
            t_up = prev.liftoff_s
        spans.append(AirborneSpan(t_up, t_down, f"liftoff (height rose {p.liftoff_height_m:g} m above ground, "
                                                f"{track.source})",
                                  f"touchdown (height back at ground, {track.source})" if after.size
                                  else "height never returned to the ground", bool(after.size), ground))
    return spans


def _keep_risen(spans: list[AirborneSpan], track: HeightTrack | None, p: PhaseParameters,
                notes: list[str]) -> list[AirborneSpan]:
    kept = []
    for span in spans:
        if track is not None and np.isfinite(span.ground_m):
            sel = track.at(span.liftoff_s, span.touchdown_s + p.grid_dt_s) & np.isfinite(track.height_m)
            rise = float(np.max(track.height_m[sel]) - span.ground_m) if sel.any() else math.nan
            if np.isfinite(rise) and rise < p.min_flight_height_m:
                notes.append(f"airborne {span.liftoff_s:.1f}-{span.touchdown_s:.1f} s dropped: rose only {rise:.2f} m")
                continue
        elif span.touchdown_s - span.liftoff_s < p.min_airborne_s:
            notes.append(f"airborne {span.liftoff_s:.1f}-{span.touchdown_s:.1f} s dropped: shorter than "
                         f"{p.min_airborne_s:g} s")
            continue
        kept.append(span)
    return kept


# ----------------------------------------------------------------------------- phase boundaries


def _climb_noise(track: HeightTrack, t_up: float, p: PhaseParameters) -> float:
    """The smallest climb rate this height signal resolves: three robust standard deviations of its
    climb rate on the ground before liftoff, between 0.01 m/s and ``min_rate_mps``."""
    sel = track.at(t_up - 10.0, t_up - 0.5) & np.isfinite(track.climb_mps)
    if sel.sum() < 10:
        return p.min_rate_mps
    c = track.climb_mps[sel]
    mad = float(np.median(np.abs(c - np.median(c)))) * 1.4826
    return float(np.clip(3.0 * mad, 0.01, p.min_rate_mps))


def _running_max(values: np.ndarray, window: int) -> np.ndarray:
    """Max of the last ``window`` samples (the current one included)."""
    padded = np.concatenate((np.full(window - 1, -np.inf), values))
    return sliding_window_view(padded, window).max(axis=1)


def _takeoff_end(track: HeightTrack, t_up: float, t_stop: float, ground: float, p: PhaseParameters
                 ) -> tuple[float, str] | None:
    """End of the initial ascent: the climb rate stays below ``climb_fraction`` of its own recent peak
    (over ``climb_memory_s``) for the hold, at least ``liftoff_height_m`` up. A slow climb is judged
    against its own slow rate, so it ends where *it* levels off."""
    sel = track.at(t_up, t_stop)
    t, h, c = track.time_s[sel], track.height_m[sel], track.climb_mps[sel]
    if t.size == 0:
        return None
    cz = np.maximum(np.nan_to_num(c, nan=0.0), 0.0)
    memory = max(1, int(round(p.climb_memory_s / p.grid_dt_s)))
    peak = _running_max(cz, memory)
    floor = _climb_noise(track, t_up, p)
    limit = np.clip(p.climb_fraction * peak, floor, p.plateau_climb_mps)
    calm = np.nan_to_num(c, nan=np.inf) < limit
    up = np.nan_to_num(h - ground, nan=-np.inf) >= p.liftoff_height_m
    hold = _hold_count(p)
    if calm.size < hold:
        return None
    run = np.convolve(calm.astype(np.int32), np.ones(hold, dtype=np.int32), mode="valid") == hold
    # A climb slower than the threshold is still a climb: not settled where the height keeps rising
    # steadily (never dipping) by more than settle_rise_m within the next settle_window_s.
    ahead = max(1, int(round(p.settle_window_s / p.grid_dt_s)))
    finite = np.isfinite(h)
    hz = np.where(finite, h, -1e9)
    later_max = _running_max(hz[::-1], ahead)[::-1]
    later_min = -_running_max(np.where(finite, -h, -1e9)[::-1], ahead)[::-1]
    rising = finite & (later_max - hz > p.settle_rise_m) & (later_min >= hz - p.touchdown_band_m / 3)
    ok = np.flatnonzero(run & up[: run.size] & ~rising[: run.size])  # up where the calm stretch begins
    if ok.size == 0:
        return None
    i = int(ok[0])
    return float(t[i]), (f"initial ascent ended (climb below {limit[i]:.2f} m/s, {p.climb_fraction:g} x its recent peak "
                         f"{peak[i]:.2f} m/s, for {p.plateau_hold_s:g} s; {track.source})")


def _descent_start(track: HeightTrack, lo: float, t_down: float, ground_end: float, p: PhaseParameters
                   ) -> tuple[float, str] | None:
    """Start of the final descent ending at ``t_down`` (relative to that descent's own rate)."""
    sel = track.at(lo, t_down)
    t, h, c = track.time_s[sel], track.height_m[sel], track.climb_mps[sel]
    if t.size == 0:
        return None
    # The approach near the ground (flare, ground effect, a hover before contact) is part of the
    # landing: the descent is judged above liftoff_height_m.
    above = np.flatnonzero(np.nan_to_num(h - ground_end, nan=-np.inf) > p.liftoff_height_m)
    if above.size == 0:
        return None
    last = above[-1] + 1
    t, c = t[:last], c[:last]
    recent = (t >= t[-1] - 30.0) & np.isfinite(c) & (c < 0)
    rate = float(np.percentile(-c[recent], 75)) if recent.any() else p.descent_mps
    v = float(np.clip(p.descent_fraction * rate, p.min_rate_mps, p.descent_mps))
    steady = np.nan_to_num(c, nan=-np.inf) > -v  # a data gap does not end a descent
    end = _last_held_end(steady, _hold_count(p))
    if end is None:
        return float(t[0]), f"start of the final descent (sinking faster than {v:.2f} m/s from the start)"
    i = min(end, t.size - 1)
    return float(t[i]), (f"start of the final descent (sinking faster than {v:.2f} m/s, {p.descent_fraction:g} x its "
                         f"rate {rate:.2f} m/s)")


def _held_land_entry(log: FlightLog, lo: float, t_down: float) -> float | None:
    """The last entry into LAND mode in [lo, t_down) that was held until touchdown."""
    changes = [c for c in mode_changes(log) if c[0] < t_down]
    if not changes or changes[-1][1] not in ardupilot.LAND_MODES:
        return None
    entry = changes[-1][0]
    return entry if entry >= lo else None


def _aborted_landings(log: FlightLog, lo: float, t_end: float) -> list[Flag]:
    """LAND / RTL entries in [lo, t_end) left for a mode that does not land before ``t_end``."""
    changes = mode_changes(log)
    flags = []
    for i, (t, number, name) in enumerate(changes):
        if not (lo <= t < t_end) or number not in ardupilot.LANDING_MODES:
            continue
        if i > 0 and changes[i - 1][1] in ardupilot.LANDING_MODES and changes[i - 1][0] >= lo:
            continue  # RTL -> LAND is one landing
        j = i + 1
        while j < len(changes) and changes[j][1] in ardupilot.LANDING_MODES:
            j += 1
        if j < len(changes) and changes[j][0] < t_end:
            flags.append(Flag("aborted_land", t, changes[j][0],
                              f"{name} entered at {t:.1f} s and left for {changes[j][2]} at {changes[j][0]:.1f} s "
                              f"before touchdown: it opens no land phase"))
    for e in log.events:
        if e.id == ardupilot.EV_LAND_CANCELLED_BY_PILOT and lo <= e.time_s < t_end:
            flags.append(Flag("aborted_land", e.time_s, e.time_s, "landing cancelled by the pilot (EV 61)"))
    return flags


def _phases(log: FlightLog, track: HeightTrack | None, span: AirborneSpan, f_lo: float, f_hi: float,
            stop_s: float | None, p: PhaseParameters) -> tuple[Phase, ...]:
    """takeoff / flight / land of one span; only takeoff / flight when a crash stops it at ``stop_s``."""
    t_up, t_down = span.liftoff_s, span.touchdown_s
    start = max(f_lo, t_up - p.takeoff_lead_s)
    start_reason = (f"{p.takeoff_lead_s:g} s before {span.liftoff_reason}" if start > f_lo else
                    f"flight start ({span.liftoff_reason} within {p.takeoff_lead_s:g} s)")
    end_air = stop_s if stop_s is not None else t_down
    takeoff_end = land_start = found = None
    to_reason = land_reason = ""
    if track is not None:
        ground = span.ground_m if np.isfinite(span.ground_m) else _ground_level(track, t_up - 3.0, t_up + 0.5)
        ground_end = _ground_level(track, t_down - 0.5, t_down + 2.0) if span.touched_down else ground
        if not np.isfinite(ground_end):
            ground_end = ground
        found = _takeoff_end(track, t_up + p.grid_dt_s, end_air, ground, p)
        if stop_s is None and span.touched_down:
            descent = _descent_start(track, found[0] if found else t_up, t_down, ground_end, p)
            if descent is not None:
                land_start, land_reason = descent
        if found is not None and (land_start is None or found[0] <= land_start):
            takeoff_end, to_reason = found
        elif np.isfinite(ground):
            sel = track.at(t_up, land_start if land_start is not None else end_air) & np.isfinite(track.height_m)
            if sel.any():
                takeoff_end = float(track.time_s[sel][np.argmax(track.height_m[sel])])
                to_reason = "highest point before the final descent (the climb never levelled off)"
    if takeoff_end is None:
        takeoff_end = min(t_up + p.no_height_phase_s, end_air)
        to_reason = f"no height signal: {p.no_height_phase_s:g} s after liftoff"
    takeoff_end = min(max(takeoff_end, start), end_air)
    if stop_s is not None:
        if found is None and stop_s - takeoff_end < p.plateau_hold_s:
            # the climb was still going when control was lost (its highest point too close to
            # the loss of control for any plateau): no flight phase
            return (Phase("takeoff", start, stop_s, "auto", start_reason,
                          "loss of control before the climb levelled off (crash window follows)"),)
        return (Phase("takeoff", start, takeoff_end, "auto", start_reason, to_reason),
                Phase("flight", takeoff_end, stop_s, "auto", to_reason, "loss of control (crash window follows)"))
    end = min(f_hi, t_down + p.land_trail_s)
    end_reason = (f"{p.land_trail_s:g} s after {span.touchdown_reason}" if end < f_hi
                  else f"flight end after {span.touchdown_reason}")
    if not span.touched_down:
        end, end_reason = f_hi, span.touchdown_reason
    if land_start is None:
        if span.touched_down:
            land_start = max(t_down - p.no_height_phase_s, takeoff_end)
            land_reason = land_reason or f"no height signal: {p.no_height_phase_s:g} s before touchdown"
        else:
            land_start, land_reason = end, "no touchdown: the flight has no land phase"
    entry = _held_land_entry(log, takeoff_end, t_down) if log.vehicle in ("copter", "unknown") and span.touched_down \
        else None
    if entry is not None and entry < land_start:
        land_start, land_reason = entry, "entry into LAND mode (held until touchdown)"
    if land_start < takeoff_end:
        land_start, land_reason = takeoff_end, land_reason + " (clipped to the end of takeoff)"
    land_start = min(land_start, end)
    phases = (Phase("takeoff", start, takeoff_end, "auto", start_reason, to_reason),
              Phase("flight", takeoff_end, land_start, "auto", to_reason, land_reason),
              Phase("land", land_start, end, "auto", land_reason, end_reason))
    # a climb straight into the descent leaves no flight phase (and a flight ending in the air no land)
    return tuple(ph for ph in phases if ph.end_s > ph.start_s or ph.name == "takeoff")


# ----------------------------------------------------------------------------- segmentation


def untimed_log(log: FlightLog) -> str:
    """Why flights cannot be found in a log whose records carry no time at all, or '' (timed or empty)."""
    t0, t1 = log.time_range_s
    if np.isfinite(t0) and np.isfinite(t1):
        return ""
    records = sum(len(t) for t in log.tables.values())
    if not records:
        return ""
    armed = sum(1 for a in log.arming if a.armed)
    return (f"no time base: none of the {records:,} records carries a time (TimeUS, TimeMS or GPS time; "
            f"a 3.0-era log without a GPS fix), so arming ({armed} arm record(s)), flights and phases "
            "cannot be placed in time: no flight is reported, which does not mean the vehicle did not fly")


def _intervals(log: FlightLog, notes: list[str]) -> tuple[list[ArmedInterval], bool]:
    intervals = list(armed_intervals(log))
    if intervals:
        return intervals, False
    t0, t1 = log.time_range_s
    if not (np.isfinite(t0) and np.isfinite(t1)):
        return [], True
    notes.append("no arming records: flights are the airborne intervals")
    return [ArmedInterval(t0, t1, "log start", "log end")], True


def _airborne(log: FlightLog, iv: ArmedInterval, track: HeightTrack | None, thr: ThrottleTrack | None,
              p: PhaseParameters, notes: list[str], gaps: tuple[TimeGap, ...]) -> tuple[list[AirborneSpan], list[Flag]]:
    lo, hi = iv.start_s, iv.end_s
    if thr is not None and ((thr.time_s >= lo) & (thr.time_s <= hi)).any():
        spans, flags = _spans_from_lift(track, thr, lo, hi, p, gaps)
        if iv.start_reason == "log start":  # no arming logged: not an armed ground test either
            flags = [f for f in flags if not f.message.startswith("armed ")]
        return spans, flags
    spans = _spans_from_events(log, track, lo, hi, p)
    if not spans and track is not None:
        spans = _spans_from_height(track, lo, hi, p)
    return _keep_risen(spans, track, p, notes), []


def _flight(log: FlightLog, index: int, iv: ArmedInterval, span: AirborneSpan, f_lo: float, f_hi: float,
            last: bool, track: HeightTrack | None, thr: ThrottleTrack | None, reasons: tuple[str, str],
            p: PhaseParameters, ground: tuple[Interval, ...] = ()) -> tuple[Flight, list[Flag]]:
    """One flight of a span, with its crash finding, ending and own flags."""
    own: list[Flag] = [Flag("touch_and_go", g.start_s, g.end_s, f"{g.reason}: not scored") for g in ground]
    crash_end = iv.end_s if last else f_hi
    disarmed = last and not iv.ends_at_log_end and iv.end_reason != "log end"
    finding = detect_crash(log, span.liftoff_s, crash_end, disarmed=disarmed,
                           disarm_method=iv.disarm_method, ground_m=span.ground_m, track=track, throttle=thr,
                           params=p.crash)
    window = None
    if finding is not None and finding.ending == "crash":
        window = Interval(finding.start_s, f_hi, f"crash: {finding.message}")
        own.append(Flag("crash", finding.start_s, f_hi, finding.message))
        phases = _phases(log, track, span, f_lo, f_hi, max(finding.start_s, f_lo), p)
        ending, ending_reason = "crash", finding.message
        touchdown = float("nan")
    else:
        phases = _phases(log, track, span, f_lo, f_hi, None, p)
        touchdown = span.touchdown_s if span.touched_down else float("nan")
        if finding is not None:
            ending, ending_reason = finding.ending, finding.message
        elif span.touched_down:
            ending, ending_reason = "landed", span.touchdown_reason
        else:
            ending, ending_reason = "log_end", ("the log ends with the vehicle in the air" if iv.ends_at_log_end or not last
                                                else span.touchdown_reason)
    t_stop = span.touchdown_s if span.touched_down else f_hi
    own += _aborted_landings(log, span.liftoff_s, t_stop)
    own += impact_flags(impacts(log, span.liftoff_s, f_hi, track, p.crash))
    if window is not None:
        ground = tuple(g for g in ground if g.end_s <= window.start_s)
    flight = Flight(index, f_lo, f_hi, phases, span.liftoff_s, touchdown, reasons[0], reasons[1],
                    track.source if track else "", ending, ending_reason, (), window, ground)
    return flight, own


def segment_log(log: FlightLog, params: PhaseParameters = DEFAULT_PHASE_PARAMETERS) -> Segmentation:
    """Flights and phases of ``log``, notes on what was assumed, and the flags outside flights."""
    p = params
    notes: list[str] = []
    untimed = untimed_log(log)
    if untimed:
        return Segmentation((), (untimed,))
    intervals, no_arming = _intervals(log, notes)
    if not intervals:
        return Segmentation((), ("empty log: no flights",))
    heli = log_heli_evidence(log)
    if heli:
        notes.append(HELI_SCOPE.format(why=heli))
    track = height_track(log, p)
    thr = throttle_track(log, p.lift) if log.vehicle not in GROUND_VEHICLES else None
    gaps = logging_gaps(log)
    flags = log_flags(log, gaps)
    if track is None:
        notes.append("no height signal: takeoff and land boundaries use fixed durations")
    elif track.note:
        notes.append(track.note)
        t0, t1 = log.time_range_s
        flags.append(Flag("ekf", t0, t1, track.note))
    if thr is None and log.vehicle not in GROUND_VEHICLES:
        notes.append("no throttle or motor output: liftoff and touchdown from land-detector events or the height")
    flights: list[Flight] = []
    for iv in intervals:
        if log.vehicle in GROUND_VEHICLES:
            flights.append(Flight(len(flights) + 1, iv.start_s, iv.end_s,
                                  (Phase("flight", iv.start_s, iv.end_s, "auto", iv.start_reason, iv.end_reason),),
                                  start_reason=iv.start_reason, end_reason=iv.end_reason,
                                  height_source=track.source if track else "",
                                  ending="log_end" if iv.ends_at_log_end else "landed",
                                  ending_reason="ground vehicle: the armed interval"))
            continue
        spans, ground_flags = _airborne(log, iv, track, thr, p, notes, gaps)
        flags += ground_flags
        if not spans:
            if not no_arming:
                notes.append(f"armed {iv.start_s:.1f}-{iv.end_s:.1f} s without a flight")
            continue
        if no_arming:  # no armed interval to hold them together: each airborne span is a flight
            for i, span in enumerate(spans):
                f_lo = max(iv.start_s, span.liftoff_s - p.takeoff_lead_s)
                f_hi = min(iv.end_s, span.touchdown_s + p.land_trail_s) if span.touched_down else iv.end_s
                flight, own = _flight(log, len(flights) + 1, iv, span, f_lo, f_hi, i == len(spans) - 1, track,
                                      thr, (span.liftoff_reason, span.touchdown_reason), p)
                flights.append(flight)
                flags += own
            continue
        span, ground = _one_span(spans, p)
        flight, own = _flight(log, len(flights) + 1, iv, span, iv.start_s, iv.end_s, True, track, thr,
                              (iv.start_reason, iv.end_reason), p, ground)
        flights.append(flight)
        flags += own
    if not flights:
        notes.append("no flight found (the vehicle never left the ground)")
    flights, outside = _distribute(flights, flags)
    return Segmentation(tuple(flights), tuple(notes), outside)


def _one_span(spans: list[AirborneSpan], p: PhaseParameters) -> tuple[AirborneSpan, tuple[Interval, ...]]:
    """The airborne spans of one armed interval as one flight (DESIGN: a flight is an arm -> disarm
    interval) and the ground time between them (touch and go, hops), which no phase scores."""
    first, last = spans[0], spans[-1]
    ground = []
    for a, b in zip(spans, spans[1:]):
        lo, hi = a.touchdown_s + p.land_trail_s, b.liftoff_s - p.takeoff_lead_s
        if hi > lo:
            ground.append(Interval(lo, hi, f"on the ground between hops ({a.touchdown_s:.1f}-{b.liftoff_s:.1f} s)"))
    merged = AirborneSpan(first.liftoff_s, last.touchdown_s, first.liftoff_reason, last.touchdown_reason,
                          last.touched_down, first.ground_m)
    return merged, tuple(ground)


def _distribute(flights: list[Flight], flags: list[Flag]) -> tuple[list[Flight], tuple[Flag, ...]]:
    """Give each flight the flags that touch it; return the rest."""
    used: set[Flag] = set()
    out = []
    for f in flights:
        mine = [g for g in flags if g.overlaps(f.start_s, f.end_s)]
        used.update(mine)
        out.append(replace(f, flags=sort_flags(mine)))
    return out, sort_flags(g for g in flags if g not in used)


def segment(log: FlightLog, params: PhaseParameters = DEFAULT_PHASE_PARAMETERS) -> list[Flight]:
    """Flights of ``log`` with their takeoff / flight / land phases."""
    return list(segment_log(log, params).flights)


# ----------------------------------------------------------------------------- overrides

_SPEC_ITEM = re.compile(r"^\s*([A-Za-z_]+)\s*=\s*([^:]+?)\s*:\s*(.+?)\s*$")
_SPEC_FORM = "expected takeoff=A:B,flight=B:C,land=C:D in seconds since boot"


def parse_phase_spec(spec: str) -> tuple[Phase, ...]:
    """Parse ``"takeoff=A:B,flight=B:C,land=C:D"`` (seconds since boot) into override phases.

    Any non-empty subset of the three names may be given, each at most once, with
    ``start < end``. Raises :class:`flightlog.errors.UsageError` naming the bad part (the
    message names no command-line option: the CLI adds its own).
    """
    if spec is None or not str(spec).strip():
        raise UsageError(f"phase specification: empty ({_SPEC_FORM})")
    phases: list[Phase] = []
    seen: set[str] = set()
    for item in str(spec).split(","):
        m = _SPEC_ITEM.match(item)
        if not m:
            raise UsageError(f"phase specification: cannot read {item.strip()!r} ({_SPEC_FORM})")
        name, a, b = m.group(1).lower(), m.group(2), m.group(3)
        if name not in PHASE_NAMES:
            raise UsageError(f"phase specification: unknown phase {name!r} (use {', '.join(PHASE_NAMES)})")
        if name in seen:
            raise UsageError(f"phase specification: phase {name!r} given twice")
        try:
            start, end = float(a), float(b)
        except ValueError:
            raise UsageError(f"phase specification: {item.strip()!r}: times must be numbers of seconds") from None
        if not (math.isfinite(start) and math.isfinite(end)):
            raise UsageError(f"phase specification: {item.strip()!r}: times must be finite")
        if end <= start:
            raise UsageError(f"phase specification: {item.strip()!r}: the end must be after the start")
        seen.add(name)
        phases.append(Phase(name, start, end, "override", "given by the user", "given by the user"))
    order = {n: i for i, n in enumerate(PHASE_NAMES)}
    return tuple(sorted(phases, key=lambda ph: order[ph.name]))


def flights_from_phases(phases: tuple[Phase, ...] | list[Phase] | str) -> list[Flight]:
    """One flight spanning exactly the given phases (a spec string is parsed first)."""
    if isinstance(phases, str):
        phases = parse_phase_spec(phases)
    phases = tuple(phases)
    if not phases:
        raise UsageError("no phases given")
    lo = min(ph.start_s for ph in phases)
    hi = max(ph.end_s for ph in phases)
    return [Flight(1, lo, hi, phases, start_reason="phase override", end_reason="phase override",
                   ending_reason="phases given by the user: the ending was not judged")]
