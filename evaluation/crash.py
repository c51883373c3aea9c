"""Crash detection: loss of control, inverted, impact, disarm in the air — the firmware's own
criteria, read back from the log.

ArduCopter's ``crash_check.cpp`` disarms when, outside ACRO/FLIP and not landed, the attitude
error stays above 30 deg for 2 s while the vehicle is not accelerating (older firmware: 20-30 deg
beyond ANGLE_MAX), and logs ``ERR 12/1 CRASH_CHECK``; the parachute check logs ``ERR 12/2``
(loss of control). :func:`detect_crash` combines:

* ``ERR CRASH_CHECK`` (12) during the flight or just after it;
* attitude beyond what the vehicle allows: |roll| or |pitch| more than
  :attr:`CrashParameters.angle_margin_deg` beyond ANGLE_MAX / ATC_ANGLE_MAX (inverted included),
  sustained for :attr:`CrashParameters.min_beyond_s`, outside ACRO / FLIP / TURTLE and flips, and
  never recovered (no :attr:`CrashParameters.recover_s` of flight within the limits afterwards);
* an impact (acceleration spike above :attr:`CrashParameters.impact_g`) met while descending
  faster than :attr:`CrashParameters.crash_descent_mps` (a fall, not a hard landing);
* a disarm with the vehicle still in the air (``ARM.Method`` CRASH, or high above the ground with
  the motors lifting) — without other evidence this is the ending ``disarmed_in_air``.

The crash window runs from where the loss of control began to the end of the flight: each piece
of evidence is traced back (:func:`_error_onset`: while the attitude error stays out of the
flight's normal tracking; :func:`_fall_onset`: while a fall descends faster than commanded) and
the earliest onset starts the window. It belongs to no phase and is neither scored nor replayed.
Every impact above ``impact_g`` is also reported (hard landings included) as an ``impact`` flag.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from flightlog import ardupilot
from flightlog.evaluation import signals
from flightlog.evaluation.flags import GRAVITY_MSS, Flag, error_records, true_runs
from flightlog.evaluation.height import HeightTrack
from flightlog.evaluation.lift import ThrottleTrack
from flightlog.log import FlightLog
from flightlog.timegaps import isolated_stamps
from flightlog.vehicle_rows import vehicle_table


@dataclass(frozen=True)
class CrashParameters:
    """Crash thresholds (angles deg, times s, accelerations in g, rates m/s).

    Attributes
    ----------
    angle_margin_deg : float
        Beyond the lean limit by this much is out of control (30, as crash_check.cpp).
    min_beyond_s : float
        ... for at least this long (0.2); stretches less than ``merge_s`` (2) apart are one.
    error_deg : float
        The attitude error (target - attitude) stays above this before the evidence (30, as
        crash_check.cpp) ...
    onset_factor, onset_floor_deg : float
        ... and the loss of control starts where the error last rose out of the flight's normal
        tracking before that: traced back while it stays above ``max(onset_floor_deg,
        onset_factor x the median error from liftoff)`` (1 deg, 5).
    recover_s : float
        Flying within the limits this long afterwards is a recovery, not a crash (5).
    impact_g : float
        An acceleration magnitude this far from 1 g is an impact (3).
    crash_descent_mps : float
        An impact met descending faster than this is a fall (5).
    fall_margin_mps : float
        The fall that ends in such an impact began where the descent last rose beyond what was
        commanded by more than this (1.0): the target climb rate where the altitude loop is in
        control and logs it, else the fastest descent the vehicle's parameters command
        (:func:`descent_limit_mps`).
    default_descent_limit_mps : float
        That fastest commanded descent when the log holds none of its parameters (2.5, ArduCopter's
        default PILOT_SPEED_UP, which PILOT_SPEED_DN = 0 means, and PILOT_VELZ_MAX).
    err_after_s : float
        ERR CRASH_CHECK up to this long after the flight still counts (3).
    in_air_height_m : float
        A disarm this high above the ground is in the air (1.0).
    """

    angle_margin_deg: float = 30.0
    min_beyond_s: float = 0.2
    merge_s: float = 2.0
    error_deg: float = 30.0
    onset_factor: float = 5.0
    onset_floor_deg: float = 1.0
    recover_s: float = 5.0
    impact_g: float = 3.0
    crash_descent_mps: float = 5.0
    fall_margin_mps: float = 1.0
    default_descent_limit_mps: float = 2.5
    err_after_s: float = 3.0
    in_air_height_m: float = 1.0


DEFAULT_CRASH_PARAMETERS = CrashParameters()
#: fewer error samples than this before a crash give no "normal tracking" level (the floor alone)
MIN_NORMAL_SAMPLES = 10


@dataclass(frozen=True)
class CrashFinding:
    """What :func:`detect_crash` found: the ending (``crash`` / ``disarmed_in_air``), when the
    loss of control began, and the evidence in words."""

    ending: str
    start_s: float
    evidence: tuple[str, ...]

    @property
    def message(self) -> str:
        return "; ".join(self.evidence)


@dataclass(frozen=True, eq=False)
class _Attitude:
    time_s: np.ndarray
    roll: np.ndarray
    pitch: np.ndarray
    error: np.ndarray  # largest of |roll/pitch target - attitude| (deg); NaN without targets


def _attitude(log: FlightLog) -> _Attitude | None:
    """Roll, pitch and the attitude error, sorted, from ATT (or ANG, or tlog ATTITUDE)."""
    for name, r, p, scale in (("ATT", "Roll", "Pitch", 1.0), ("ANG", "Roll", "Pitch", 1.0),
                              ("ATTITUDE", "roll", "pitch", 180.0 / math.pi)):
        frame = vehicle_table(log, name)
        if frame is None or r not in frame.columns or p not in frame.columns or len(frame) < 3:
            continue
        t = frame.numbers("time_s")
        ok = ~isolated_stamps(t) & np.isfinite(frame.numbers(r)) & np.isfinite(frame.numbers(p))
        order = np.argsort(t, kind="stable")  # as signals.extract orders the same rows
        t, roll, pitch = t[order], frame.numbers(r)[order] * scale, frame.numbers(p)[order] * scale
        error = _attitude_error(log, name, t.size)
        ok = ok[order]
        return _Attitude(t[ok], roll[ok], pitch[ok], error[ok])
    return None


def _attitude_error(log: FlightLog, message: str, n: int) -> np.ndarray:
    """Largest of |roll / pitch target - attitude| (deg) on the rows of ``message`` sorted by time,
    from the attitude pairs :mod:`flightlog.evaluation.signals` resolves when both are in
    ``message`` itself: ATT.DesRoll/DesPitch, or on 3.0/3.1 ATT.RollIn/PitchIn (the pilot's stick)
    replaced in navigation modes by NTUN.DRol/DPit. NaN where the log holds no target the loop
    follows (the stick in a navigation mode without NTUN) and without such a pair."""
    errors = []
    for axis in ("roll", "pitch"):
        spec = signals.resolve(log, axis)
        if spec is None or spec.desired_message != message or not spec.same_message:
            return np.full(n, np.nan)
        pair = signals.extract_once(log, spec)
        if pair.time_s.size != n:
            return np.full(n, np.nan)
        untracked = signals.in_intervals(pair.time_s, [iv for iv in pair.excluded
                                                       if iv.reason.startswith("placeholder")])
        errors.append(np.where(untracked, np.nan, np.abs(pair.error)))
    return np.maximum(errors[0], errors[1])


def _unlimited_mask(log: FlightLog, t: np.ndarray) -> np.ndarray:
    """Samples in a mode (or flip) that may leave ANGLE_MAX on purpose."""
    out = np.zeros(t.shape, dtype=bool)
    modes = sorted(log.modes, key=lambda m: m.time_s)
    for i, m in enumerate(modes):
        if m.number is not None and m.number in ardupilot.UNLIMITED_ATTITUDE_MODES:
            end = modes[i + 1].time_s if i + 1 < len(modes) else np.inf
            out |= (t >= m.time_s) & (t < end)
    start = None
    for e in sorted(log.events, key=lambda e: e.time_s):
        if e.id == ardupilot.EV_FLIP_START:
            start = e.time_s
        elif e.id == ardupilot.EV_FLIP_END and start is not None:
            out |= (t >= start) & (t <= e.time_s + 1.0)
            start = None
    return out


def _acceleration(log: FlightLog) -> tuple[np.ndarray, np.ndarray] | None:
    """(time_s, |a| in g) of the first IMU."""
    frame = log.table("IMU")
    if frame is None or not {"AccX", "AccY", "AccZ"} <= set(frame.columns) or len(frame) < 3:
        return None
    for col in ("I", "Instance"):
        if col in frame.columns:
            values = frame[col]
            first = np.nanmin(values) if values.dtype.kind == "f" else values.min()  # as pandas' min
            frame = frame.take(values == first)
    t = frame.numbers("time_s")
    a = np.sqrt(sum(frame.numbers(c) ** 2 for c in ("AccX", "AccY", "AccZ"))) / GRAVITY_MSS
    ok = ~isolated_stamps(t) & np.isfinite(a)
    order = np.argsort(t[ok], kind="stable")
    return t[ok][order], a[ok][order]


#: the stretch before an impact (s before it: from, to) where the descent that met it is read
PRE_IMPACT_S = (1.5, 0.2)


def impacts(log: FlightLog, start_s: float, end_s: float, track: HeightTrack | None,
            params: CrashParameters = DEFAULT_CRASH_PARAMETERS) -> list[tuple[float, float, float]]:
    """``(time_s, peak g above/below 1 g, descent rate m/s just before)`` of each impact in the window
    (spikes closer than 1 s are one impact)."""
    acc = _acceleration(log)
    if acc is None:
        return []
    t, a = acc
    sel = (t >= start_s) & (t <= end_s) & (np.abs(a - 1.0) > params.impact_g)
    out: list[tuple[float, float, float]] = []
    for i in np.flatnonzero(sel):
        if out and t[i] - out[-1][0] < 1.0:
            if abs(a[i] - 1.0) > out[-1][1]:
                out[-1] = (out[-1][0], float(abs(a[i] - 1.0)), out[-1][2])
            continue
        descent = float("nan")
        if track is not None:
            before = track.at(t[i] - PRE_IMPACT_S[0], t[i] - PRE_IMPACT_S[1])
            if before.any() and np.isfinite(track.climb_mps[before]).any():
                descent = float(-np.nanmin(track.climb_mps[before]))
        out.append((float(t[i]), float(abs(a[i] - 1.0)), descent))
    return out


def impact_flags(found: list[tuple[float, float, float]]) -> list[Flag]:
    return [Flag("impact", t, t, f"impact: {g + 1:.1f} g" + (f", descending at {d:.1f} m/s just before"
                                                            if np.isfinite(d) and d > 0 else ""))
            for t, g, d in found]


def detect_crash(log: FlightLog, liftoff_s: float, end_s: float, *, disarmed: bool,
                 disarm_method: int | None, ground_m: float, track: HeightTrack | None,
                 throttle: ThrottleTrack | None, params: CrashParameters = DEFAULT_CRASH_PARAMETERS
                 ) -> CrashFinding | None:
    """The crash (or disarm in the air) ending a flight that lifted off at ``liftoff_s`` and whose
    armed time ends at ``end_s`` (``disarmed``: by a disarm, else the log ended); None when it
    ended normally."""
    p = params
    evidence: list[str] = []
    starts: list[float] = []
    limit, limit_source = ardupilot.angle_max_deg(log.params)
    bound = limit + p.angle_margin_deg
    att = _attitude(log)
    lost_at = None
    if att is not None:
        lost_at = _lost_control(log, att, liftoff_s, end_s, bound, limit, limit_source, throttle, p, evidence)
        if lost_at is not None:
            starts.append(lost_at)
    for t_err, sub, code in error_records(log):
        if sub == ardupilot.ERR_CRASH_CHECK and code != 0 and liftoff_s <= t_err <= end_s + p.err_after_s:
            evidence.append(f"ERR {sub}/{code} {ardupilot.error_description(sub, code)} at {t_err:.1f} s")
            starts.append(lost_at if lost_at is not None and t_err - lost_at < 30.0 else max(liftoff_s, t_err - 2.0))
            break
    for t_imp, g, descent in impacts(log, liftoff_s, end_s, track, p):
        if np.isfinite(descent) and descent > p.crash_descent_mps:
            fall_s = _fall_onset(log, track, liftoff_s, t_imp, p)
            evidence.append(f"impact {g + 1:.1f} g at {t_imp:.1f} s while falling at {descent:.1f} m/s"
                            + (f" (faster than commanded from {fall_s:.1f} s)" if fall_s < t_imp else ""))
            starts.append(fall_s)
            break
    if disarmed and disarm_method == ardupilot.ARM_METHOD_CRASH:
        evidence.append(f"disarmed by the crash check (ARM method {disarm_method}) at {end_s:.1f} s")
        starts.append(end_s)
    if starts:  # each piece of evidence traced back to where its loss of control began: the earliest
        start = float(min(_error_onset(att, liftoff_s, s, p) if att is not None else s for s in starts))
        return CrashFinding("crash", start, tuple(evidence))
    if disarmed and _in_air_at(end_s, ground_m, track, throttle, p):
        return CrashFinding("disarmed_in_air", float(end_s),
                            (f"disarmed at {end_s:.1f} s while still in the air (height "
                             f"{track.value_at(end_s - 0.5) - ground_m:.1f} m above the ground)",))
    return None


def _merged_runs(t: np.ndarray, mask: np.ndarray, merge_s: float) -> list[tuple[int, int]]:
    out: list[list[int]] = []
    for s, e in true_runs(mask):
        if out and t[s] - t[out[-1][1]] < merge_s:
            out[-1][1] = e
        else:
            out.append([s, e])
    return [(s, e) for s, e in out]


def _lost_control(log: FlightLog, att: _Attitude, liftoff_s: float, end_s: float, bound: float, limit: float,
                  limit_source: str, throttle: ThrottleTrack | None, p: CrashParameters,
                  evidence: list[str]) -> float | None:
    """Start of a loss of control that lasts to the end (attitude beyond ``bound``), or None.

    Outside ACRO / FLIP: a stretch beyond the limit never followed by recover_s of flight within
    it. In any mode: lying beyond the limit (on the side, inverted) when the flight ends.
    """
    t, roll, pitch = att.time_s, att.roll, att.pitch
    sel = (t >= liftoff_s) & (t <= end_s)
    if not sel.any():
        return None
    worst_of = lambda s, e: float(max(np.max(np.abs(roll[s:e + 1])), np.max(np.abs(pitch[s:e + 1]))))  # noqa: E731
    over = sel & ((np.abs(roll) > bound) | (np.abs(pitch) > bound))
    runs = _merged_runs(t, over, p.merge_s)
    last_idx = int(np.flatnonzero(sel)[-1])
    if runs and runs[-1][1] == last_idx and t[last_idx] - t[runs[-1][0]] + _dt(t) >= p.min_beyond_s:
        s, e = runs[-1]
        worst = worst_of(s, e)
        evidence.append(f"{'inverted' if worst > 90 else 'beyond the lean limit'} at the end of the flight "
                        f"({worst:.0f} deg > {limit:g} + {p.angle_margin_deg:g} deg, {limit_source}) from {t[s]:.1f} s")
        return float(t[s])
    allowed = _unlimited_mask(log, t)
    for s, e in reversed(_merged_runs(t, over & ~allowed, p.merge_s)):
        if t[e] - t[s] + _dt(t) < p.min_beyond_s:
            continue
        if _recovered(t, roll, pitch, bound, t[e], end_s, throttle, p):
            return None
        worst = worst_of(s, e)
        evidence.append(f"attitude {'inverted' if worst > 90 else 'beyond the lean limit'} ({worst:.0f} deg > "
                        f"{limit:g} + {p.angle_margin_deg:g} deg, {limit_source}) from {t[s]:.1f} s, not recovered")
        return float(t[s])
    return None


def _error_onset(att: _Attitude, liftoff_s: float, start_s: float, p: CrashParameters) -> float:
    """Where the loss of control evidenced at ``start_s`` began: walk back while the attitude
    error stays above ``error_deg``, then on while it stays out of the flight's normal tracking
    (above ``max(onset_floor_deg, onset_factor x median error from liftoff)``): the error grows
    from normal to ``error_deg`` in the divergence that leads there."""
    t, err = att.time_s, att.error
    i = int(np.searchsorted(t, start_s, side="right")) - 1
    if i < 0 or not np.isfinite(err[i]) or err[i] <= p.error_deg:
        return start_s

    def walk(i: int, level: float) -> int:
        while i > 0 and t[i - 1] >= liftoff_s and np.isfinite(err[i - 1]) and err[i - 1] > level:
            i -= 1
        return i

    i = walk(i, p.error_deg)
    before = err[(t >= liftoff_s) & (t < t[i])]
    before = before[np.isfinite(before)]
    normal = p.onset_factor * float(np.median(before)) if before.size >= MIN_NORMAL_SAMPLES else 0.0
    i = walk(i, max(p.onset_floor_deg, normal))
    return float(min(t[i], start_s))


#: the parameters (cm/s) of every descent rate ArduCopter's altitude controller is commanded at:
#: the pilot's (PILOT_SPEED_DN, 0 = PILOT_SPEED_UP; PILOT_VELZ_MAX before 3.6), the navigation's
#: (WPNAV_SPEED_DN) and the landing's (LAND_SPEED_HIGH, 0 = WPNAV_SPEED_DN; LAND_SPEED)
_DESCENT_PARAMETERS = ("PILOT_SPEED_DN", "PILOT_VELZ_MAX", "WPNAV_SPEED_DN", "LAND_SPEED_HIGH", "LAND_SPEED")


def descent_limit_mps(params: Mapping[str, float], default_mps: float) -> tuple[float, str]:
    """The fastest descent (m/s) the vehicle's parameters command in any altitude-controlled mode,
    and which parameter gives it; ``default_mps`` when none is logged (values outside 0.1-20 m/s,
    and 0 meaning "another parameter's value", are skipped)."""
    found: list[tuple[float, str]] = []
    for name in _DESCENT_PARAMETERS:
        value = params.get(name)
        if name == "PILOT_SPEED_DN" and value is not None and float(value) == 0.0:
            value, name = params.get("PILOT_SPEED_UP"), "PILOT_SPEED_UP (PILOT_SPEED_DN = 0)"
        if value is not None and 10.0 <= abs(float(value)) <= 2000.0:
            found.append((abs(float(value)) / 100.0, name))
    return max(found) if found else (default_mps, "default")


#: a step longer than this between climb-rate samples (a logging gap) ends the walk back along a fall, s
FALL_GAP_S = 1.0


def _climb(log: FlightLog, track: HeightTrack | None) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """``(time_s, climb_mps, target_mps)``, sorted, m/s up: the ``climb`` or ``vz`` pair of
    :mod:`flightlog.evaluation.signals` where the log has one (its actual: the vehicle's own climb
    rate estimate, unsmoothed, as ArduCopter's thrust-loss check reads it; its target where the
    altitude loop is in control, NaN elsewhere), else the height track's climb rate with no
    target."""
    for axis in ("climb", "vz"):
        spec = signals.resolve(log, axis)
        if spec is None:
            continue
        pair = signals.extract_once(log, spec)
        ok = np.isfinite(pair.time_s) & np.isfinite(pair.actual)
        if ok.sum() >= MIN_NORMAL_SAMPLES:
            target = np.where(pair.valid, pair.desired, np.nan)
            return pair.time_s[ok], pair.actual[ok], target[ok]
    if track is None:
        return None
    return track.time_s, track.climb_mps, np.full(track.time_s.shape, np.nan)


def _fall_onset(log: FlightLog, track: HeightTrack | None, liftoff_s: float, impact_s: float,
                p: CrashParameters) -> float:
    """Where the fall into an impact at ``impact_s`` began: walk back from the fastest descent
    just before the impact (:data:`PRE_IMPACT_S`, where :func:`impacts` measures it) while the vehicle
    descends faster than commanded by more than ``fall_margin_mps`` (:func:`_climb`; commanded: the
    target climb rate where the altitude loop logs one, else :func:`descent_limit_mps`). A descent
    as fast as commanded is no fall: the onset stays at the impact."""
    found = _climb(log, track)
    if found is None:
        return impact_s
    t, climb, target = found
    before = np.flatnonzero((t >= impact_s - PRE_IMPACT_S[0]) & (t < impact_s - PRE_IMPACT_S[1]) & np.isfinite(climb))
    if before.size == 0:
        return impact_s
    limit_mps, _ = descent_limit_mps(log.params, p.default_descent_limit_mps)
    commanded = np.where(np.isfinite(target), np.maximum(-target, 0.0), limit_mps)
    falling = np.nan_to_num(-climb, nan=-np.inf) > commanded + p.fall_margin_mps
    i = int(before[np.argmin(climb[before])])
    if not falling[i]:
        return impact_s
    while i > 0 and t[i - 1] >= liftoff_s and falling[i - 1] and t[i] - t[i - 1] <= FALL_GAP_S:
        i -= 1
    return float(min(t[i], impact_s))


def _dt(t: np.ndarray) -> float:
    steps = np.diff(t)
    steps = steps[steps > 0]
    return float(np.median(steps)) if steps.size else 0.0


def _recovered(t, roll, pitch, bound, after_s, end_s, throttle, p) -> bool:
    """True when, after ``after_s``, the vehicle flies (lifting) within the limits for recover_s."""
    sel = (t > after_s) & (t <= end_s)
    if not sel.any():
        return False
    ok = sel & (np.abs(roll) <= bound) & (np.abs(pitch) <= bound)
    if throttle is not None:
        ok &= np.nan_to_num(throttle.at(t), nan=-1.0) >= throttle.lift_threshold
    for s, e in true_runs(ok):
        if t[e] - t[s] >= p.recover_s:
            return True
    return False


def _in_air_at(time_s: float, ground_m: float, track: HeightTrack | None, throttle: ThrottleTrack | None,
               p: CrashParameters) -> bool:
    if track is None or not np.isfinite(ground_m):
        return False
    h = track.value_at(time_s - 0.5)
    if not np.isfinite(h) or h - ground_m < p.in_air_height_m:
        return False
    if throttle is None:
        return True
    recent = throttle.at(np.array([time_s - 1.0, time_s - 0.5]))
    return bool(np.nanmax(np.nan_to_num(recent, nan=-1.0)) >= throttle.lift_threshold)
