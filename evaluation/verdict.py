"""A verdict per flight: how it ended, what went wrong, and PASS / WARN / FAIL with the reason and
the number behind every check.

Checks (:func:`flight_verdict`), each ``PASS``, ``WARN``, ``FAIL`` or ``N/A`` (the log cannot
support it, and why):

``ending``       landed: PASS; crash: FAIL; disarmed in the air: FAIL (motors stopped while
                 flying); the log ends in the air: WARN (the end is not recorded)
``errors``       ERR records in the flight with a non-zero code, by subsystem: CRASH_CHECK and
                 THRUST_LOSS_CHECK FAIL, any other WARN (code 0 = resolved is not a problem)
``failsafe``     a failsafe in force during the flight (ERR FAILSAFE_*, a mode entered by a
                 failsafe): WARN
``ekf``          EKF test ratios at or above the threshold (``FS_EKF_THRESH``, default 0.8) for
                 ``ekf_hold_s``, or EKF resets / lane switches: WARN
``vibration``    the highest per-axis percentile (95th) of the VIBE levels while airborne:
                 WARN from 30, FAIL from 60 m/s/s
``clipping``     increase of the accelerometer clip counters while airborne: WARN from 1, FAIL
                 from ``clip_fail_count``
``saturation``   time with a motor at its maximum output: WARN from ``saturation_warn_s``, FAIL
                 from ``saturation_fail_fraction`` of the airborne time
``thrust_limit`` time with ``MOTB.ThLimit`` below 1 (battery current limit): WARN
``battery``      the sustained minimum voltage under load against ``BATT_CRT_VOLT`` (FAIL) and
                 ``BATT_LOW_VOLT`` (3.x ``FS_BATT_VOLTAGE``) (WARN); without those, the sag
                 against ``battery_sag_warn_pct`` of the resting voltage (WARN)
``logging_gap``  a logging gap inside the flight: WARN (nothing was measured across it)

The flight's status is the worst check; checks are listed worst first (a crash is therefore
always the first line), and in their canonical order within a status. Thresholds live in
:class:`VerdictThresholds` with their sources; :meth:`VerdictThresholds.from_toml` reads them
from a TOML text (flat keys, or a ``[verdict]`` table).
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from flightlog import ardupilot
from flightlog.errors import UsageError
from flightlog.evaluation.ekfvariance import EkfVariance, ekf_variance
from flightlog.evaluation.flags import error_records
from flightlog.evaluation.logseries import FlightWindow, clean_dict, flight_window, union_length_s
from flightlog.evaluation.motors import Motors, motors as motor_analysis
from flightlog.evaluation.power import Power, PowerParameters, power as power_analysis
from flightlog.evaluation.vibration import Vibration, vibration as vibration_analysis
from flightlog.log import FlightLog

PASS, WARN, FAIL, NA = "PASS", "WARN", "FAIL", "N/A"
STATUSES = (FAIL, WARN, PASS, NA)
_RANK = {FAIL: 0, WARN: 1, PASS: 2, NA: 3}
CHECKS = ("ending", "errors", "failsafe", "ekf", "vibration", "clipping", "saturation", "thrust_limit", "battery",
          "logging_gap")
#: ERR subsystems whose non-zero codes fail a flight
FAILING_SUBSYSTEMS = frozenset({ardupilot.ERR_CRASH_CHECK, ardupilot.ERR_THRUST_LOSS_CHECK})


@dataclass(frozen=True)
class VerdictThresholds:
    """Thresholds of the verdict. ``None`` means "the log's own parameter" (see each field).

    Attributes
    ----------
    vibration_warn_mps2, vibration_fail_mps2 : float
        30 and 60 m/s/s: ArduPilot's vibration guidance ("Measuring Vibration": below 30 normally
        fine, above 60 nearly always problems with position or altitude hold).
    vibration_percentile : float
        Percentile of the levels judged (95), so a landing bump does not decide.
    clip_warn_count, clip_fail_count : int
        Clip-count increase in flight: any (1) warns (ArduPilot: clipping should not increase);
        100 fails (our rule: sustained clipping, not a single bump).
    ekf_variance : float or None
        Test-ratio threshold; None: the log's ``FS_EKF_THRESH``, else its default 0.8.
    ekf_hold_s : float
        Time at or above it that counts (1 s, the firmware's 10 checks at 10 Hz).
    saturation_warn_s : float
        Time with a motor at maximum that warns (0.5 s, our rule: longer than one burst).
    saturation_fail_fraction : float
        Fraction of the airborne time at maximum that fails (0.05, our rule: the vehicle spent
        a twentieth of its flight without thrust reserve).
    battery_low_v, battery_critical_v : float or None
        None: the log's ``BATT_LOW_VOLT`` (3.x ``FS_BATT_VOLTAGE``) and ``BATT_CRT_VOLT``.
    battery_sag_warn_pct : float
        Sag (resting minus sustained minimum under load) that warns where the log sets no low
        voltage (20 % of the resting voltage, our rule for a pack near its limits).
    battery_hold_s : float
        Width of the rolling median that makes the minimum voltage "sustained" (2 s).
    """

    vibration_warn_mps2: float = 30.0
    vibration_fail_mps2: float = 60.0
    vibration_percentile: float = 95.0
    clip_warn_count: int = 1
    clip_fail_count: int = 100
    ekf_variance: float | None = None
    ekf_hold_s: float = 1.0
    saturation_warn_s: float = 0.5
    saturation_fail_fraction: float = 0.05
    battery_low_v: float | None = None
    battery_critical_v: float | None = None
    battery_sag_warn_pct: float = 20.0
    battery_hold_s: float = 2.0

    def __post_init__(self):
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v)
                                  or v < 0):
                raise UsageError(f"verdict threshold {f.name}: {v!r} is not a non-negative number")
        if self.vibration_fail_mps2 < self.vibration_warn_mps2:
            raise UsageError("verdict thresholds: vibration_fail_mps2 is below vibration_warn_mps2")
        if self.clip_fail_count < self.clip_warn_count:
            raise UsageError("verdict thresholds: clip_fail_count is below clip_warn_count")

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> "VerdictThresholds":
        """Thresholds from a mapping; unknown keys are an error naming them."""
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise UsageError(f"verdict thresholds: unknown key(s) {', '.join(unknown)} "
                             f"(known: {', '.join(sorted(known))})")
        return cls(**dict(values))

    @classmethod
    def from_toml(cls, text: str) -> "VerdictThresholds":
        """Thresholds from TOML text: flat keys or a ``[verdict]`` table."""
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise UsageError(f"verdict thresholds: not valid TOML ({exc})") from None
        if "verdict" in data and isinstance(data["verdict"], dict):
            data = data["verdict"]
        return cls.from_mapping(data)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


DEFAULT_THRESHOLDS = VerdictThresholds()


@dataclass(frozen=True)
class Check:
    """One check: status, the reason in one sentence, and the number and threshold behind it."""

    name: str
    status: str
    message: str
    value: float | None = None
    threshold: float | None = None
    unit: str = ""
    time_s: float | None = None

    def to_dict(self) -> dict:
        return clean_dict(dict(self.__dict__))


@dataclass(frozen=True)
class ErrorSummary:
    """ERR records of one subsystem in a flight: the codes (named), how many, the first time."""

    subsystem: int
    name: str
    codes: tuple[str, ...]
    count: int
    first_s: float
    resolved: bool

    def to_dict(self) -> dict:
        return clean_dict({"subsystem": self.subsystem, "name": self.name, "codes": list(self.codes),
                           "count": self.count, "first_s": self.first_s, "resolved": self.resolved})


@dataclass(frozen=True)
class FlightVerdict:
    """The verdict of one flight. ``checks`` worst first; ``status`` the worst of them."""

    flight: int
    ending: str | None
    ending_reason: str
    status: str
    checks: tuple[Check, ...]
    errors: tuple[ErrorSummary, ...] = ()
    flag_counts: tuple[tuple[str, int], ...] = ()

    def check(self, name: str) -> Check | None:
        return next((c for c in self.checks if c.name == name), None)

    @property
    def reasons(self) -> tuple[str, ...]:
        """The messages of every FAIL and WARN check, worst first."""
        return tuple(c.message for c in self.checks if c.status in (FAIL, WARN))

    @property
    def headline(self) -> str:
        """``"FAIL: <first reason>"``, or ``"PASS: ..."``."""
        first = self.checks[0] if self.checks else None
        if first is None:
            return f"{self.status}: nothing could be checked"
        if self.status == PASS:
            return f"PASS: {first.message}"
        return f"{self.status}: {first.message}"

    def to_dict(self) -> dict:
        return {"flight": self.flight, "ending": self.ending, "ending_reason": self.ending_reason,
                "status": self.status, "headline": self.headline, "reasons": list(self.reasons),
                "checks": [c.to_dict() for c in self.checks], "errors": [e.to_dict() for e in self.errors],
                "flag_counts": dict(self.flag_counts)}


@dataclass(frozen=True)
class LogVerdict:
    """The verdicts of every flight of a log; ``status`` the worst flight's (``N/A`` without
    flights, ``note`` says why)."""

    flights: tuple[FlightVerdict, ...]
    status: str
    thresholds: VerdictThresholds = DEFAULT_THRESHOLDS
    note: str = ""

    def flight(self, index: int) -> FlightVerdict | None:
        return next((f for f in self.flights if f.flight == index), None)

    def to_dict(self) -> dict:
        return {"status": self.status, "note": self.note, "thresholds": self.thresholds.to_dict(),
                "flights": [f.to_dict() for f in self.flights]}


# ----------------------------------------------------------------------------- checks


def _ending(flight) -> Check:
    ending, why = flight.ending, flight.ending_reason
    if ending == "landed":
        return Check("ending", PASS, f"landed{': ' + why if why else ''}", time_s=flight.end_s)
    if ending == "crash":
        cw = flight.crash_window
        at = cw.start_s if cw is not None else flight.end_s
        return Check("ending", FAIL, f"crash at {at:.1f} s: {why or (cw.reason if cw else '')}".rstrip(": "), time_s=at)
    if ending == "disarmed_in_air":
        return Check("ending", FAIL, f"disarmed in the air at {flight.end_s:.1f} s: {why}".rstrip(": "),
                     time_s=flight.end_s)
    if ending == "log_end":
        return Check("ending", WARN, f"the log ends in the air at {flight.end_s:.1f} s: how the flight ended is "
                                     f"not recorded", time_s=flight.end_s)
    return Check("ending", NA, "phases given by the user: the ending was not judged")


def error_summaries(log: FlightLog, start_s: float, end_s: float) -> tuple[ErrorSummary, ...]:
    """ERR records inside ``[start_s, end_s]`` grouped by subsystem."""
    by_sub: dict[int, list[tuple[float, int]]] = {}
    for t, sub, code in error_records(log):
        if start_s <= t <= end_s:
            by_sub.setdefault(sub, []).append((t, code))
    out = []
    for sub, rows in sorted(by_sub.items()):
        codes = tuple(dict.fromkeys(ardupilot.error_code_name(sub, c) for _, c in rows))
        out.append(ErrorSummary(sub, ardupilot.error_subsystem_name(sub), codes, len(rows), rows[0][0],
                                rows[-1][1] == 0))
    return tuple(out)


def _errors(errors: Sequence[ErrorSummary], log: FlightLog) -> Check:
    if "ERR" not in log.messages and log.source.format != "tlog":
        return Check("errors", PASS, "no ERR record in the log")
    if log.source.format == "tlog" and "ERR" not in log.messages:
        return Check("errors", NA, "telemetry log: ERR records are not sent over MAVLink")
    bad = [e for e in errors if any(not c.endswith("RESOLVED") and c != "EKFCHECK_VARIANCE_CLEARED" for c in e.codes)]
    if not bad:
        return Check("errors", PASS, "no ERR record in the flight" if not errors else
                     "only 'resolved' ERR records in the flight", value=0, unit="subsystems")
    failing = [e for e in bad if e.subsystem in FAILING_SUBSYSTEMS]
    text = "; ".join(f"{e.name} ({', '.join(e.codes)}) at {e.first_s:.1f} s" + (f", {e.count}x" if e.count > 1 else "")
                     for e in (failing or bad))
    status = FAIL if failing else WARN
    return Check("errors", status, f"ERR {text}", value=len(bad), unit="subsystems", time_s=(failing or bad)[0].first_s)


def _flags_in(flight, kinds: Iterable[str]):
    kinds = set(kinds)
    return [f for f in flight.flags if f.kind in kinds]


def _failsafe(flight) -> Check:
    found = _flags_in(flight, ("failsafe",))
    if not found:
        return Check("failsafe", PASS, "no failsafe")
    text = "; ".join(f"from {f.start_s:.1f} s, {f.message}" for f in found[:3]) + (
        f" (+{len(found) - 3} more)" if len(found) > 3 else "")
    return Check("failsafe", WARN, f"failsafe: {text}", value=len(found), time_s=found[0].start_s)


def _ekf(flight, var: EkfVariance, t: VerdictThresholds) -> Check:
    if var.available and not var.in_use:
        return Check("ekf", NA, var.note)
    events = [f for f in _flags_in(flight, ("ekf",)) if not f.message.startswith("EKFCHECK")]
    parts, status, value, when = [], PASS, None, None
    if var.available:
        value = max((v for v in var.max_ratio.values() if np.isfinite(v)), default=None)
        held = {q: s for q, s in var.longest_above_s.items() if s >= t.ekf_hold_s}
        if held:
            status = WARN
            q = max(held, key=lambda k: var.max_ratio[k])
            parts.append(f"EKF {q} test ratio up to {var.max_ratio[q]:.2f} (>= {var.threshold:g} "
                         f"{var.threshold_source} for {held[q]:.1f} s)")
            if var.failsafe_condition_s >= t.ekf_hold_s:
                parts.append(f"two of compass/velocity/position at once for {var.failsafe_condition_s:.1f} s "
                             f"(the EKF failsafe's condition)")
    if events:
        status = WARN
        when = events[0].start_s
        parts.append("; ".join(f"{f.start_s:.1f} s: {f.message}" for f in events[:3]) +
                     (f" (+{len(events) - 3} more)" if len(events) > 3 else ""))
    if status == WARN:
        return Check("ekf", WARN, "; ".join(parts), value=value, threshold=var.threshold, time_s=when)
    if not var.available:
        return Check("ekf", NA if not events else PASS, var.note or "no EKF data")
    return Check("ekf", PASS, f"EKF test ratios up to {value:.2f} (threshold {var.threshold:g}, "
                              f"{var.threshold_source})", value=value, threshold=var.threshold)


def _vibration(v: Vibration, t: VerdictThresholds) -> list[Check]:
    if not v.available:
        return [Check("vibration", NA, v.note), Check("clipping", NA, v.note)]
    worst = v.worst
    checks = []
    if worst is None:
        checks.append(Check("vibration", NA, "no finite vibration level in the window"))
    else:
        imu, axis = worst
        level = axis.percentile_mps2
        status = FAIL if level >= t.vibration_fail_mps2 else WARN if level >= t.vibration_warn_mps2 else PASS
        limit = t.vibration_fail_mps2 if status == FAIL else t.vibration_warn_mps2
        word = {FAIL: "above", WARN: "above", PASS: "below"}[status]
        checks.append(Check("vibration", status, f"vibration {imu.label} {axis.axis.upper()} "
                                                 f"p{v.percentile:g} {level:.1f} m/s/s ({word} {limit:g}; max "
                                                 f"{axis.max_mps2:.1f})", value=level, threshold=limit, unit="m/s/s"))
    inc = v.clip_increase
    if inc is None:
        checks.append(Check("clipping", NA, f"{v.source} carries no clip counters"))
    else:
        status = FAIL if inc >= t.clip_fail_count else WARN if inc >= t.clip_warn_count else PASS
        per = ", ".join(f"IMU {c.imu}: {c.increase}" for c in v.clipping if c.increase)
        msg = (f"accelerometer clipping: {inc} samples in flight ({per})" if inc else
               "no accelerometer clipping in flight")
        checks.append(Check("clipping", status, msg, value=inc,
                            threshold=t.clip_fail_count if status == FAIL else t.clip_warn_count, unit="samples"))
    return checks


def _saturation(m: Motors, t: VerdictThresholds) -> list[Check]:
    if not m.available:
        return [Check("saturation", NA, m.note or "no motor outputs"),
                Check("thrust_limit", NA, m.note or "no MOTB record")]
    at_max, dur = m.any_at_max_s, m.duration_s
    frac = at_max / dur if dur > 0 else 0.0
    status = FAIL if frac >= t.saturation_fail_fraction and at_max >= t.saturation_warn_s else (
        WARN if at_max >= t.saturation_warn_s else PASS)
    worst = max(m.motors, key=lambda s: s.at_max_s)
    low = f"; a motor at its in-flight minimum for {m.any_at_min_s:.1f} s" if m.any_at_min_s >= t.saturation_warn_s else ""
    if status == PASS:
        msg = f"motors at maximum output for {at_max:.1f} s ({frac * 100:.1f} % of {dur:.0f} s){low}"
    else:
        msg = (f"motor saturation: a motor at maximum output (>= {m.top_pwm_us:.0f} us) for {at_max:.1f} s, "
               f"{frac * 100:.1f} % of {dur:.0f} s airborne (most: motor {worst.motor}, {worst.at_max_s:.1f} s){low}")
    checks = [Check("saturation", status, msg, value=frac * 100.0,
                    threshold=t.saturation_fail_fraction * 100.0 if status == FAIL else None, unit="% of airborne time")]
    if m.thrust_limit_s is None:
        checks.append(Check("thrust_limit", NA, "no MOTB.ThLimit (ArduCopter 3.4+)"))
    elif m.thrust_limit_s > 0:
        checks.append(Check("thrust_limit", WARN, f"thrust limited by the battery current limit (MOTB.ThLimit < 1) "
                                                  f"for {m.thrust_limit_s:.1f} s", value=m.thrust_limit_s, unit="s"))
    else:
        checks.append(Check("thrust_limit", PASS, "no thrust limit (MOTB.ThLimit = 1)", value=0.0, unit="s"))
    return checks


def battery_limits(log: FlightLog, t: VerdictThresholds) -> tuple[float | None, str, float | None, str]:
    """(low V, its source, critical V, its source): the thresholds' own, else the log's parameters."""
    def param(*names):
        for n in names:
            v = log.params.get(n)
            if v is not None and v > 0:
                return float(v), n
        return None, ""
    low, low_src = (t.battery_low_v, "given") if t.battery_low_v is not None else param("BATT_LOW_VOLT",
                                                                                         "FS_BATT_VOLTAGE")
    crit, crit_src = (t.battery_critical_v, "given") if t.battery_critical_v is not None else param("BATT_CRT_VOLT")
    return low, low_src, crit, crit_src


def _battery(p: Power, log: FlightLog, t: VerdictThresholds) -> Check:
    b = p.primary
    if b is None or b.sustained_min_v is None:
        return Check("battery", NA, (b.note if b is not None else p.note) or "no battery voltage")
    low, low_src, crit, crit_src = battery_limits(log, t)
    v = b.sustained_min_v
    # enough digits that "below 10.00 V" never reads 10.00 V (2 decimals, 3 near a threshold)
    near = any(x is not None and abs(v - x) < 0.01 for x in (low, crit))
    fmt = ".3f" if near else ".2f"
    at = f" at {b.sustained_min_time_s:.1f} s" if b.sustained_min_time_s is not None else ""
    sag = f", sag {b.sag_v:.2f} V from {b.resting_v:.2f} V at rest" if b.sag_v is not None else ""
    if crit is not None and v < crit:
        return Check("battery", FAIL, f"battery {v:{fmt}} V under load{at}, below {crit_src} {crit:.2f} V{sag}",
                     value=v, threshold=crit, unit="V", time_s=b.sustained_min_time_s)
    if low is not None:
        status = WARN if v < low else PASS
        word = "below" if v < low else "above"
        return Check("battery", status, f"battery {v:{fmt}} V under load{at}, {word} {low_src} {low:.2f} V{sag}",
                     value=v, threshold=low, unit="V", time_s=b.sustained_min_time_s)
    if b.sag_pct is None:
        return Check("battery", NA, f"no low-voltage parameter (BATT_LOW_VOLT) and no resting voltage before "
                                    f"take-off: lowest sustained voltage {v:.2f} V")
    status = WARN if b.sag_pct >= t.battery_sag_warn_pct else PASS
    return Check("battery", status, f"battery sag {b.sag_pct:.1f} % ({b.resting_v:.2f} V at rest, {v:.2f} V under "
                                    f"load; no BATT_LOW_VOLT set)", value=b.sag_pct, threshold=t.battery_sag_warn_pct,
                 unit="%", time_s=b.sustained_min_time_s)


def _gaps(flight) -> Check:
    found = _flags_in(flight, ("logging_gap",))
    if not found:
        return Check("logging_gap", PASS, "no logging gap in the flight", value=0.0, unit="s")
    total = union_length_s((f.start_s, f.end_s) for f in found)
    return Check("logging_gap", WARN, f"{len(found)} logging gap(s) in the flight, {total:.1f} s without records "
                                      f"(first at {found[0].start_s:.1f} s): nothing is measured across them",
                 value=total, unit="s", time_s=found[0].start_s)


def _ordered(checks: Iterable[Check]) -> tuple[Check, ...]:
    return tuple(sorted(checks, key=lambda c: (_RANK[c.status], CHECKS.index(c.name))))


def worst(statuses: Iterable[str]) -> str:
    """The worst of ``statuses`` (N/A only when nothing else is there)."""
    ranked = sorted(statuses, key=lambda s: _RANK[s])
    return ranked[0] if ranked else NA


def flight_verdict(log: FlightLog, flight, *, thresholds: VerdictThresholds = DEFAULT_THRESHOLDS,
                   window: FlightWindow | None = None, vibration: Vibration | None = None,
                   motors: Motors | None = None, power: Power | None = None,
                   ekf: EkfVariance | None = None) -> FlightVerdict:
    """The verdict of one flight of ``log``; analyses not given are computed over the flight's
    windows (vibration, motors, EKF over the airborne time before any crash; battery over the
    armed interval)."""
    t = thresholds
    w = window or flight_window(flight)
    lo, hi = w.measured
    vib = vibration or vibration_analysis(log, lo, hi, percentile=t.vibration_percentile)
    mot = motors or motor_analysis(log, lo, hi)
    pw = power or power_analysis(log, w.armed_start_s, w.armed_end_s, liftoff_s=lo, touchdown_s=hi,
                                 params=PowerParameters(hold_s=t.battery_hold_s))
    var = ekf or ekf_variance(log, lo, hi, t.ekf_variance)
    errors = error_summaries(log, flight.start_s, flight.end_s)
    checks = [_ending(flight), _errors(errors, log), _failsafe(flight), _ekf(flight, var, t), *_vibration(vib, t),
              *_saturation(mot, t), _battery(pw, log, t), _gaps(flight)]
    counts: dict[str, int] = {}
    for f in flight.flags:
        counts[f.kind] = counts.get(f.kind, 0) + 1
    ordered = _ordered(checks)
    return FlightVerdict(flight.index, flight.ending, flight.ending_reason, worst(c.status for c in ordered), ordered,
                         errors, tuple(sorted(counts.items())))


def log_verdict(log: FlightLog, flights: Sequence, *, thresholds: VerdictThresholds = DEFAULT_THRESHOLDS,
                verdicts: Sequence[FlightVerdict] | None = None, ground_tests: int = 0) -> LogVerdict:
    """The verdicts of every flight (computed unless given)."""
    fv = tuple(verdicts) if verdicts is not None else tuple(flight_verdict(log, f, thresholds=thresholds)
                                                           for f in flights)
    note = ""
    if not fv:
        note = "no flight in this log" + (f" ({ground_tests} ground test(s): armed without lifting off)"
                                          if ground_tests else "")
    return LogVerdict(fv, worst(f.status for f in fv), thresholds, note)
