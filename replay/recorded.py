"""The recorded signals a log-driven replay needs, read once, in the replay's units.

:func:`recorded_signals` collects, each on its own time base and with the log field it came from:
the attitude and its target (ATT, rad), the body rates, their targets and the rate controller's
outputs (RATE, rad/s and normalised -1..1 via :attr:`AsFlownGains.output_scale`), the motor
throttle (CTUN.ThO / ThrOut, RATE.AOut; 0..1) and the hover throttle the autopilot had learned
(CTUN.ThH), the rate controller's integrators where the log has PID messages (PIDR/PIDP/PIDY.I,
normalised like the outputs), the EKF velocity NED (XKF1 / NKF1 / EKF1, m/s; the first core; else the position
controller's PSCN/PSCE/PSCD) and the battery voltage (BAT / CURR, V).

Missing signals are ``None`` with a note saying what the replay cannot do without them.
:func:`gap_free_spans` splits a time base at logging gaps, so that nothing downstream
differentiates or interpolates across one.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from flightlog.log import FlightLog

#: a gap longer than this many nominal sample intervals (and at least GAP_MIN_S) splits a span
GAP_FACTOR = 4.0
GAP_MIN_S = 0.5


@dataclass(frozen=True)
class Channel:
    """Samples of one or more columns on one time base.

    Attributes
    ----------
    time_s : (n,) array
        Seconds since boot, strictly increasing, finite.
    values : (n, k) array
    source : str
        ``MSG.Field[, Field...]`` as read.
    unit : str
    """

    time_s: np.ndarray
    values: np.ndarray
    source: str
    unit: str

    @property
    def rate_hz(self) -> float:
        """Median sample rate, Hz (nan with fewer than 2 samples)."""
        if len(self.time_s) < 2:
            return float("nan")
        return 1.0 / float(np.median(np.diff(self.time_s)))

    def at(self, time_s: np.ndarray, column: int = 0) -> np.ndarray:
        """Linear interpolation of one column at ``time_s`` (callers keep inside gap-free spans)."""
        return np.interp(time_s, self.time_s, self.values[:, column])

    def within(self, start_s: float, end_s: float) -> "Channel":
        keep = (self.time_s >= start_s) & (self.time_s <= end_s)
        return Channel(self.time_s[keep], self.values[keep], self.source, self.unit)


@dataclass(frozen=True)
class RecordedSignals:
    """What :func:`recorded_signals` found (``None`` where the log has nothing usable).

    Attributes
    ----------
    attitude : Channel or None
        Roll, pitch, yaw (rad; yaw unwrapped).
    attitude_target : Channel or None
        DesRoll, DesPitch, DesYaw (rad; yaw unwrapped) -- the attitude controller's target.
    rates : Channel or None
        Body rates p, q, r (rad/s).
    rate_targets : Channel or None
        The rate controller's targets (rad/s).
    rate_outputs : Channel or None
        Rate controller outputs roll, pitch, yaw, normalised (-1..1).
    throttle : Channel or None
        Motor throttle 0..1 (after angle boost).
    hover_learned : Channel or None
        The autopilot's learned hover throttle (CTUN.ThH).
    velocity : Channel or None
        EKF velocity north, east, down (m/s).
    voltage : Channel or None
        Battery voltage, V.
    notes : tuple of str
    rate_integrators : Channel or None
        The rate PIDs' integrators roll, pitch, yaw (PIDR/PIDP/PIDY.I, normalised -1..1 like the
        outputs), on PIDR's time base; None without all three PID messages.
    """

    attitude: Channel | None = None
    attitude_target: Channel | None = None
    rates: Channel | None = None
    rate_targets: Channel | None = None
    rate_outputs: Channel | None = None
    throttle: Channel | None = None
    hover_learned: Channel | None = None
    velocity: Channel | None = None
    voltage: Channel | None = None
    notes: tuple[str, ...] = field(default_factory=tuple)
    rate_integrators: Channel | None = None

    def with_rates_advanced(self, lead_s: float) -> "RecordedSignals":
        """These signals with the body rates moved ``lead_s`` earlier: the vehicle's own rates
        when the log's are a gyro filtered with that group delay
        (:func:`flightlog.replay.log_replay.vehicle_rate_lead_s`)."""
        if self.rates is None or lead_s == 0.0:
            return self
        rates = Channel(self.rates.time_s - lead_s, self.rates.values,
                        f"{self.rates.source} advanced {lead_s * 1000:.1f} ms", self.rates.unit)
        return dataclasses.replace(self, rates=rates)

    def sources(self) -> dict[str, str]:
        """Signal name -> log field, for the signals found."""
        return {name: getattr(self, name).source for name in
                ("attitude", "attitude_target", "rates", "rate_targets", "rate_outputs", "throttle", "hover_learned",
                 "velocity", "voltage", "rate_integrators") if getattr(self, name) is not None}


def _columns(log: FlightLog, message: str, columns: tuple[str, ...], scales: tuple[float, ...],
             unit: str, first_instance: str | None = None, si: bool = False) -> Channel | None:
    """Columns of ``message`` times ``scales``, rows with any non-finite value dropped; None if
    absent. ``si``: start from ``FlightLog.si`` (units that differ between firmware generations,
    e.g. RATE in centidegrees/s up to 3.3) instead of the values as logged."""
    frame = log.messages.get(message)
    if frame is None or not len(frame) or "time_s" not in frame or not all(c in frame for c in columns):
        return None
    if first_instance and first_instance in frame:
        inst = frame[first_instance].to_numpy()
        frame = frame[inst == np.min(inst)]
    t = frame["time_s"].to_numpy(dtype=np.float64)
    values = np.column_stack([(_si(log, message, c, frame) if si else frame[c].to_numpy(dtype=np.float64)) * s
                              for c, s in zip(columns, scales)])
    ok = np.isfinite(t) & np.all(np.isfinite(values), axis=1)
    t, values = t[ok], values[ok]
    if t.size < 2:
        return None
    order = np.argsort(t, kind="stable")
    t, values = t[order], values[order]
    keep = np.concatenate([[True], np.diff(t) > 0])
    return Channel(t[keep], values[keep], f"{message}." + ",".join(columns), unit)


def _si(log: FlightLog, message: str, column: str, frame) -> np.ndarray:
    """The column in the log's documented units (``FlightLog.si``) on the rows of ``frame``."""
    full = log.messages[message]
    if len(frame) == len(full):
        return log.si(message, column)
    values = log.si(message, column)
    return values[full.index.get_indexer(frame.index)]


def _first(log: FlightLog, options) -> Channel | None:
    for args in options:
        found = _columns(log, *args)
        if found is not None:
            return found
    return None


def recorded_signals(log: FlightLog, output_scale: float = 1.0) -> RecordedSignals:
    """Read every signal the replay uses from ``log`` (module docstring).

    Parameters
    ----------
    log : FlightLog
    output_scale : float
        Logged RATE outputs per normalised unit (:attr:`AsFlownGains.output_scale`: 4500 for 3.3).
    """
    rad = math.pi / 180.0
    notes: list[str] = []
    attitude = _columns(log, "ATT", ("Roll", "Pitch", "Yaw"), (rad, rad, rad), "rad")
    target = _columns(log, "ATT", ("DesRoll", "DesPitch", "DesYaw"), (rad, rad, rad), "rad")
    for ch in (attitude, target):
        if ch is not None:
            ch.values[:, 2] = np.unwrap(ch.values[:, 2])
    rate_sets = ((("R", "P", "Y"), ("RDes", "PDes", "YDes"), ("ROut", "POut", "YOut")),
                 (("Rll", "Pit", "Yaw"), ("RllDes", "PitDes", "YawDes"), ("RllOut", "PitOut", "YawOut")))
    rates = targets = outputs = None
    for actual, desired, out_cols in rate_sets:
        rates = _columns(log, "RATE", actual, (rad,) * 3, "rad/s", si=True)
        if rates is not None:
            targets = _columns(log, "RATE", desired, (rad,) * 3, "rad/s", si=True)
            outputs = _columns(log, "RATE", out_cols, (1.0 / output_scale,) * 3, "1")
            break
    if rates is None:
        notes.append("no RATE body rates: the rotational disturbance cannot be reconstructed "
                     "(needs RATE R/P/Y and ROut/POut/YOut, i.e. a log with the RATE message)")
    elif outputs is None:
        notes.append("RATE has no controller outputs (ROut/POut/YOut): the rotational disturbance cannot be "
                     "reconstructed")
    throttle = _first(log, (("CTUN", ("ThO",), (1.0,), "1"), ("CTUN", ("ThrOut",), (1.0,), "1"),
                            ("RATE", ("AOut",), (1.0,), "1")))
    if throttle is not None and np.nanmax(throttle.values) > 1.5:  # 3.3 and older: 0..1000
        throttle = Channel(throttle.time_s, throttle.values * 0.001, throttle.source + " (0..1000)", "1")
    hover = _columns(log, "CTUN", ("ThH",), (1.0,), "1")
    velocity = _first(log, (("XKF1", ("VN", "VE", "VD"), (1.0, 1.0, 1.0), "m/s", "C"),
                            ("NKF1", ("VN", "VE", "VD"), (1.0, 1.0, 1.0), "m/s"),
                            ("EKF1", ("VN", "VE", "VD"), (1.0, 1.0, 1.0), "m/s")))
    if velocity is None:
        velocity = _psc_velocity(log)
    if velocity is None:
        notes.append("no velocity (XKF1/NKF1/EKF1 VN/VE/VD, PSCN/PSCE/PSCD V*): the translational disturbance "
                     "cannot be reconstructed")
    voltage = _first(log, (("BAT", ("Volt",), (1.0,), "V", "Inst"), ("CURR", ("Volt",), (1.0,), "V")))
    return RecordedSignals(attitude, target, rates, targets, outputs, throttle, hover, velocity, voltage, tuple(notes),
                           _pid_integrators(log, output_scale))


def _pid_integrators(log: FlightLog, output_scale: float) -> Channel | None:
    """PIDR/PIDP/PIDY.I (the rate PIDs' integrators, logged in the outputs' units) per
    normalised output unit, on PIDR's times (PIDP and PIDY interpolated there)."""
    parts = [_columns(log, f"PID{a}", ("I",), (1.0 / output_scale,), "1") for a in ("R", "P", "Y")]
    if any(p is None for p in parts):
        return None
    t = parts[0].time_s
    values = np.column_stack([parts[0].values[:, 0]] + [np.interp(t, p.time_s, p.values[:, 0]) for p in parts[1:]])
    return Channel(t, values, "PIDR.I,PIDP.I,PIDY.I", "1")


def _psc_velocity(log: FlightLog) -> Channel | None:
    """The position controller's velocity NED (4.1+ PSCN.VN, PSCE.VE, PSCD.VD, m/s) on PSCN's times."""
    parts = [_columns(log, f"PSC{a}", (f"V{a}",), (1.0,), "m/s") for a in ("N", "E", "D")]
    if any(p is None for p in parts):
        return None
    t = parts[0].time_s
    t = t[(t >= max(p.time_s[0] for p in parts)) & (t <= min(p.time_s[-1] for p in parts))]
    if t.size < 2:
        return None
    values = np.column_stack([p.at(t) for p in parts])
    return Channel(t, values, "PSCN.VN,PSCE.VE,PSCD.VD", "m/s")


def gap_free_spans(time_s: np.ndarray, start_s: float = -math.inf, end_s: float = math.inf,
                   min_length_s: float = 0.0) -> list[tuple[float, float]]:
    """Spans of ``time_s`` within ``[start_s, end_s]`` with no gap longer than
    ``max(GAP_FACTOR * median interval, GAP_MIN_S)``; spans shorter than ``min_length_s`` dropped."""
    t = np.asarray(time_s, dtype=np.float64)
    t = t[(t >= start_s) & (t <= end_s)]
    if t.size < 2:
        return []
    dt = np.diff(t)
    limit = max(GAP_FACTOR * float(np.median(dt)), GAP_MIN_S)
    breaks = np.nonzero(dt > limit)[0]
    starts = np.concatenate([[0], breaks + 1])
    ends = np.concatenate([breaks, [t.size - 1]])
    return [(float(t[a]), float(t[b])) for a, b in zip(starts, ends) if t[b] - t[a] >= min_length_s]
