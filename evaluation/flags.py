"""Flags: what happened in a log that an engineer must know before trusting its numbers.

A :class:`Flag` is ``(kind, start_s, end_s, message)`` in seconds since boot (``start_s ==
end_s`` for an instant). Kinds (:data:`FLAG_KINDS`):

``crash``            loss of control, inverted, impact or disarm in the air, to the flight's end
``err``              every ERR record, with its subsystem and code named
``failsafe``         a failsafe in force (ERR FAILSAFE_* occurred -> resolved; a mode change for a
                     failsafe reason)
``ekf``              EKF variance (ERR EKFCHECK), lane / primary switch (ERR EKF_PRIMARY, EV 67),
                     resets (EV 60 altitude, 62 yaw, 85-87 source set), an altitude estimate that
                     departs from the barometer, an attitude estimate that departs from the
                     accelerometers' gravity direction while the vehicle is still, a climb rate
                     that contradicts the altitude estimate it belongs with (added by the signal
                     pairs: :func:`flightlog.evaluation.signals.kinematic_exclusions`)
``logging_gap``      no record for far longer than the log's record interval
``aborted_land``     LAND / RTL entered and then abandoned before touchdown
``ground_test``      armed without flying (motors at idle, or height change without lift)
``low_rate``         a desired/actual pair logged too slowly to resolve its loop
``placeholder_setpoint`` a setpoint logged but not tracked (zeros the active mode does not drive)
``saturation``       throttle limited (MOTB.ThLimit < 1), motors at maximum output
``impact``           a hard acceleration spike (landing or crash)
``touch_and_go``     ground time between hops inside one armed interval (not scored)

This module builds the flags that come straight from log records; the segmentation adds
crash, aborted_land and ground_test, the signal pairs placeholder_setpoint, low_rate and the
climb-rate ``ekf`` flags.
"""

from __future__ import annotations

import re

from dataclasses import dataclass
from typing import Iterable

import numpy as np

from flightlog import ardupilot
from flightlog.log import FlightLog
from flightlog.timegaps import TimeGap

FLAG_KINDS = ("crash", "err", "failsafe", "ekf", "logging_gap", "aborted_land", "ground_test", "low_rate",
              "placeholder_setpoint", "saturation", "impact", "touch_and_go")

#: MODE.Rsn (ModeReason) values that mean a failsafe switched the mode
FAILSAFE_MODE_REASONS = frozenset({3, 4, 5, 6, 7, 10, 11, 19, 25, 29, 33, 48, 50, 51})


@dataclass(frozen=True)
class Flag:
    """Something to know about ``[start_s, end_s]`` (s since boot)."""

    kind: str
    start_s: float
    end_s: float
    message: str

    def to_dict(self) -> dict:
        return {"kind": self.kind, "start_s": self.start_s, "end_s": self.end_s, "message": self.message}

    def overlaps(self, start_s: float, end_s: float) -> bool:
        """True when the flag falls inside ``[start_s, end_s]`` (an instant) or overlaps it by more
        than its edges (an interval)."""
        if self.start_s == self.end_s:
            return start_s <= self.start_s <= end_s
        return self.start_s < end_s and self.end_s > start_s


def sort_flags(flags: Iterable[Flag]) -> tuple[Flag, ...]:
    """Flags by start time, then kind (duplicates dropped)."""
    return tuple(sorted(set(flags), key=lambda f: (f.start_s, f.end_s, FLAG_KINDS.index(f.kind)
                                                   if f.kind in FLAG_KINDS else 99, f.message)))


def error_records(log: FlightLog) -> list[tuple[float, int, int]]:
    """``(time_s, subsystem, code)`` of every ERR record, in file order."""
    err = log.table("ERR")
    if err is None or len(err) == 0 or not {"Subsys", "ECode"} <= set(err.columns):
        return []
    return list(zip(err.numbers("time_s").tolist(), err["Subsys"].astype(int).tolist(),
                    err["ECode"].astype(int).tolist()))


def err_flags(log: FlightLog) -> list[Flag]:
    """One ``err`` flag per ERR record; ``failsafe`` and ``ekf`` windows from the same records
    (a window runs from "occurred" to the subsystem's next "resolved", or the log's end)."""
    records = error_records(log)
    end_of_log = log.time_range_s[1]
    flags: list[Flag] = []
    open_since: dict[int, tuple[float, int]] = {}
    for t, sub, code in records:
        what = ardupilot.error_description(sub, code)
        flags.append(Flag("err", t, t, f"ERR {sub}/{code} {what}"))
        kind = "failsafe" if sub in ardupilot.FAILSAFE_SUBSYSTEMS else (
            "ekf" if sub == ardupilot.ERR_EKFCHECK else None)
        if sub == ardupilot.ERR_EKF_PRIMARY:
            flags.append(Flag("ekf", t, t, f"EKF lane switch: {what}"))
        if kind is None:
            continue
        if code != 0 and sub not in open_since:
            open_since[sub] = (t, code)
        elif code == 0 and sub in open_since:
            start, first = open_since.pop(sub)
            flags.append(Flag(kind, start, t, f"{ardupilot.error_description(sub, first)} until resolved"))
    for sub, (start, first) in open_since.items():
        flags.append(Flag("failsafe" if sub in ardupilot.FAILSAFE_SUBSYSTEMS else "ekf", start,
                          max(start, end_of_log), f"{ardupilot.error_description(sub, first)}, not resolved "
                                                  f"before the log ends"))
    return flags


def event_flags(log: FlightLog) -> list[Flag]:
    """``ekf`` flags for EKF reset / source events and ``failsafe`` flags for mode changes made
    by a failsafe (MODE.Rsn)."""
    flags = [Flag("ekf", e.time_s, e.time_s, f"EV {e.id} {e.name}") for e in log.events
             if e.id in ardupilot.EKF_EVENTS]
    for m in log.modes:
        if m.reason is not None and m.reason in FAILSAFE_MODE_REASONS:
            flags.append(Flag("failsafe", m.time_s, m.time_s, f"mode {m.name} entered by {m.reason_name}"))
    return flags


def gap_flags(gaps: Iterable[TimeGap]) -> list[Flag]:
    """One ``logging_gap`` flag per gap."""
    return [Flag("logging_gap", g.start_s, g.end_s, f"no record for {g.duration_s:.1f} s: nothing is "
                                                     f"measured or interpolated across it") for g in gaps]


def true_runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(first, last) index of each run of True in ``mask``."""
    b = np.concatenate(([False], np.asarray(mask, dtype=bool), [False])).astype(np.int8)
    return list(zip(np.flatnonzero(np.diff(b) == 1).tolist(), (np.flatnonzero(np.diff(b) == -1) - 1).tolist()))


def _timed_runs(time_s: np.ndarray, mask: np.ndarray, min_s: float) -> list[tuple[float, float]]:
    """(start, end) times of runs of ``mask`` lasting at least ``min_s``."""
    return [(float(time_s[s]), float(time_s[e])) for s, e in true_runs(mask) if time_s[e] - time_s[s] >= min_s]


#: MOTB.ThLimit at or above this is "no limit" (the firmware logs 1.0 when nothing limits the
#: throttle; a float32 a hair below 1 is still no limit)
THROTTLE_UNLIMITED = 0.999


def saturation_flags(log: FlightLog, min_s: float = 0.5) -> list[Flag]:
    """``saturation`` flags: MOTB.ThLimit below 1 (the motors' throttle limited, e.g. by the battery
    current limit; 1 means no limit), and any motor output at or
    above the top of its range (MOT_PWM_MAX / RC3_MAX scaled by MOT_SPIN_MAX) for ``min_s``."""
    flags: list[Flag] = []
    motb = log.table("MOTB")
    if motb is not None and "ThLimit" in motb.columns and len(motb):
        t = motb.numbers("time_s")
        for a, b in _timed_runs(t, motb.numbers("ThLimit") < THROTTLE_UNLIMITED, min_s):
            flags.append(Flag("saturation", a, b, "throttle limited below full (MOTB.ThLimit < 1)"))
    rcou = log.table("RCOU")
    if rcou is None or len(rcou) == 0:
        mot = log.table("MOT")
        if mot is not None and len(mot) and all(f"Mot{n}" in mot.columns for n in range(1, 5)):
            return flags + _pwm_saturation(log, mot, tuple(c for c in mot.columns if re.fullmatch(r"Mot\d+", c)),
                                           "MOT", min_s)
        return flags + _throttle_out_saturation(log, min_s)
    cols = next((c for c in (("C1", "C2", "C3", "C4"), ("Ch1", "Ch2", "Ch3", "Ch4"), ("Chan1", "Chan2", "Chan3", "Chan4"))
                 if all(x in rcou.columns for x in c)), None)
    if cols is None:
        return flags
    return flags + _pwm_saturation(log, rcou, cols, "RCOU", min_s)


def _sinking(log: FlightLog, a: float, b: float) -> str:
    """', while sinking at X m/s: ...' when the 3.x CTUN climb rate (CRate, cm/s) over [a, b] is
    negative on average (the lift is all used and the vehicle still cannot hold its height), else ''."""
    ctun = log.table("CTUN")
    if ctun is None or "CRate" not in ctun.columns:
        return ""
    t = ctun.numbers("time_s")
    inside = (t >= a) & (t <= b)
    crate = ctun.numbers("CRate")[inside]
    crate = crate[np.isfinite(crate)]
    if not crate.size or np.mean(crate) >= 0:
        return ""
    return (f", while sinking at {-np.mean(crate) / 100.0:.2f} m/s on average (CTUN.CRate): "
            "the vehicle cannot hold its height at full output (underpowered or overloaded)")


def _throttle_out_saturation(log: FlightLog, min_s: float) -> list[Flag]:
    """Without motor outputs (a 3.0-era LOG_BITMASK without MOTORS): the throttle the controller
    sends, CTUN.ThrOut (0..1000), at THR_MAX. Not for a helicopter, whose ThrOut is the collective."""
    ctun = log.table("CTUN")
    if ctun is None or "ThrOut" not in ctun.columns or not len(ctun):
        return []
    if ardupilot.log_heli_evidence(log):
        return []
    thr_max = log.params.get("THR_MAX", 1000.0)
    if not (thr_max and 0 < thr_max <= 1000):
        thr_max = 1000.0
    t = ctun.numbers("time_s")
    at_max = ctun.numbers("ThrOut") >= float(thr_max) - 1.0
    return [Flag("saturation", a, b, f"throttle output at its maximum (CTUN.ThrOut >= THR_MAX {thr_max:.0f}; no "
                                     f"motor outputs logged){_sinking(log, a, b)}")
            for a, b in _timed_runs(t, at_max, min_s)]


def _pwm_saturation(log: FlightLog, table, cols: tuple[str, ...], name: str, min_s: float) -> list[Flag]:
    """A motor at maximum output in ``table`` (RCOU, or the 3.0-3.2 MOT: PWM per output, ``cols``)."""
    flags: list[Flag] = []
    lo, hi, source = ardupilot.motor_pwm_range(log.params)
    top = lo + (hi - lo) * ardupilot.spin_max(log.params)
    t = table.numbers("time_s")
    pwm = np.vstack([table.numbers(c) for c in cols])
    at_max = (pwm >= top - 1.0).any(axis=0)
    for a, b in _timed_runs(t, at_max, min_s):
        flags.append(Flag("saturation", a, b, f"a motor at maximum output ({name} >= {top:.0f} us from {source} and "
                                              f"MOT_SPIN_MAX){_sinking(log, a, b)}"))
    return flags


#: the vehicle is still (unaccelerated, not rotating) where the 1 s mean specific force is within
#: this fraction of 1 g and the 1 s mean |body rate| below STILL_RATE_RAD_S: the accelerometers then
#: measure gravity alone, whatever the thrust, so they give roll and pitch
STILL_ACCEL_FRACTION = 0.05
GRAVITY_MSS = 9.80665
STILL_RATE_RAD_S = 0.15
#: ATT differing from the accelerometers' gravity direction by more than this while still, for at
#: least ATTITUDE_DIVERGENCE_MIN_S, is a wrong attitude estimate
ATTITUDE_DIVERGENCE_DEG = 20.0
ATTITUDE_DIVERGENCE_MIN_S = 2.0


def moving_mean(values: np.ndarray, width: int) -> np.ndarray:
    """Centred moving mean over ``width`` samples, over the samples there are at the ends (numpy
    only: ``info`` loads no scipy)."""
    values = np.asarray(values, dtype=np.float64)
    n = len(values)
    half = width // 2
    csum = np.concatenate(([0.0], np.cumsum(values)))
    lo = np.clip(np.arange(n) - half, 0, n)
    hi = np.clip(np.arange(n) - half + width, 0, n)
    return (csum[hi] - csum[lo]) / np.maximum(hi - lo, 1)


def attitude_estimate_flags(log: FlightLog) -> list[Flag]:
    """``ekf`` flags where the logged attitude (ATT Roll/Pitch) differs from the direction of
    gravity the first IMU's accelerometers measure while the vehicle is still (1 s means:
    :data:`STILL_ACCEL_FRACTION`, :data:`STILL_RATE_RAD_S`) by more than
    :data:`ATTITUDE_DIVERGENCE_DEG` for :data:`ATTITUDE_DIVERGENCE_MIN_S` (nan.log: NaN COMPASS_MOT_*
    zeroed the compass, and DCM's roll ran to 94 deg on a vehicle standing at 12-27 deg). An
    unaccelerated vehicle's accelerometers read -g in body axes whether it rests on the ground or
    holds a steady hover, so the check needs no flight state."""
    imu, att = log.table("IMU"), log.table("ATT")
    cols = ("AccX", "AccY", "AccZ", "GyrX", "GyrY", "GyrZ")
    if imu is None or att is None or len(imu) < 20 or len(att) < 2 or not set(cols) <= set(imu.columns) \
            or not {"Roll", "Pitch"} <= set(att.columns):
        return []
    t = imu.numbers("time_s")
    keep = np.isfinite(t)
    for name in ("I", "IMU"):  # the first IMU where the message carries several
        if name in imu.columns:
            inst = imu.numbers(name)
            keep &= inst == np.nanmin(inst)
    t = t[keep]
    if len(t) < 20:
        return []
    width = max(1, int(round(1.0 / float(np.median(np.diff(t))))))
    acc = np.column_stack([moving_mean(imu.numbers(c)[keep], width) for c in cols[:3]])
    rate = np.linalg.norm(np.column_stack([moving_mean(np.abs(imu.numbers(c)[keep]), width) for c in cols[3:]]),
                          axis=1)
    g = GRAVITY_MSS
    still = (np.abs(np.linalg.norm(acc, axis=1) - g) < STILL_ACCEL_FRACTION * g) & (rate < STILL_RATE_RAD_S)
    roll_acc = np.degrees(np.arctan2(-acc[:, 1], -acc[:, 2]))
    pitch_acc = np.degrees(np.arctan2(acc[:, 0], np.hypot(acc[:, 1], acc[:, 2])))
    t_att = att.numbers("time_s")
    ok = np.isfinite(t_att)
    roll = np.interp(t, t_att[ok], att.numbers("Roll")[ok])
    pitch = np.interp(t, t_att[ok], att.numbers("Pitch")[ok])
    diff = np.maximum(np.abs((roll - roll_acc + 180.0) % 360.0 - 180.0), np.abs(pitch - pitch_acc))
    diff[~np.isfinite(diff)] = 0.0
    flags = []
    for first, last in true_runs(still & (diff > ATTITUDE_DIVERGENCE_DEG)):
        a, b = float(t[first]), float(t[last])
        if b - a >= ATTITUDE_DIVERGENCE_MIN_S:
            flags.append(Flag("ekf", a, b, f"the attitude estimate (ATT Roll/Pitch) differs from the accelerometers' "
                                           f"gravity direction by up to {diff[first:last + 1].max():.0f} deg for "
                                           f"{b - a:.1f} s while the vehicle was still: the logged attitude is wrong "
                                           "there"))
    return flags


def log_flags(log: FlightLog, gaps: Iterable[TimeGap]) -> list[Flag]:
    """Every flag that comes straight from the log's records (see the module docstring)."""
    return err_flags(log) + event_flags(log) + gap_flags(gaps) + saturation_flags(log) + attitude_estimate_flags(log)
