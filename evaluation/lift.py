"""Lift: whether the motors were producing enough thrust to fly, from throttle or motor output.

A multirotor leaves the ground only with thrust near its weight, i.e. throttle near the hover
throttle. ArduCopter's land detector uses the same idea (``get_non_takeoff_throttle()`` is
half the hover throttle: above it the vehicle is "not landed"). Here lift is possible while the
throttle is at least :attr:`LiftParameters.lift_fraction` of the hover throttle (and never below
:attr:`LiftParameters.min_lift`, a margin above spin-min). Height that changes without lift is
sensor drift, not flight.

Throttle sources, first found: CTUN.ThO (3.4+, 0..1), CTUN.ThrOut (up to 3.3, 0..1000), the
tlog's VFR_HUD.throttle (%), else the mean motor output of RCOU / SERVO_OUTPUT_RAW channels 1-4
mapped from the PWM range onto thrust above spin-min. The hover throttle comes from
MOT_THST_HOVER (learned, 3.4+); 3.0-3.3 logs have only THR_MID (the stick's mid point), so there
it is the median throttle while lifting; without either, from the data.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flightlog import ardupilot
from flightlog.log import FlightLog
from flightlog.timegaps import isolated_stamps
from flightlog.vehicle_rows import vehicle_table

#: (message, column, scale to 0..1 throttle)
THROTTLE_SOURCES: tuple[tuple[str, str, float], ...] = (
    ("CTUN", "ThO", 1.0),
    ("CTUN", "ThrOut", 1e-3),
    ("VFR_HUD", "throttle", 1e-2),
)
#: motor-output messages and their channel columns 1-4 by generation
MOTOR_SOURCES: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("RCOU", ("C1", "C2", "C3", "C4")),
    ("RCOU", ("Ch1", "Ch2", "Ch3", "Ch4")),
    ("RCOU", ("Chan1", "Chan2", "Chan3", "Chan4")),
    ("SERVO_OUTPUT_RAW", ("servo1_raw", "servo2_raw", "servo3_raw", "servo4_raw")),
)


@dataclass(frozen=True)
class LiftParameters:
    """Lift thresholds (throttle as a fraction 0..1).

    Attributes
    ----------
    lift_fraction : float
        Lift is possible at or above this fraction of the hover throttle (0.5, as ArduCopter's
        non-takeoff throttle).
    min_lift : float
        Never below this throttle, whatever the hover throttle (0.1).
    default_hover : float
        Hover throttle when neither parameters nor data give one (0.4).
    min_hover_samples : int
        Samples above lift needed to take the hover throttle from the data where the log has only
        THR_MID (100).
    """

    lift_fraction: float = 0.5
    min_lift: float = 0.1
    default_hover: float = 0.4
    min_hover_samples: int = 100


DEFAULT_LIFT_PARAMETERS = LiftParameters()


@dataclass(frozen=True, eq=False)
class ThrottleTrack:
    """Throttle (0..1) over time, with the lift threshold and where both came from."""

    time_s: np.ndarray
    throttle: np.ndarray
    source: str
    hover: float
    hover_source: str
    lift_threshold: float

    def lifting(self) -> np.ndarray:
        """Mask of samples at or above the lift threshold."""
        return np.nan_to_num(self.throttle, nan=-1.0) >= self.lift_threshold

    def at(self, times_s: np.ndarray) -> np.ndarray:
        """Throttle held from the last sample at or before each time (NaN before the first or
        more than 2 s after the last sample before it)."""
        t = np.asarray(times_s, dtype=np.float64)
        i = np.searchsorted(self.time_s, t, side="right") - 1
        ok = (i >= 0) & (i < self.time_s.size)
        ic = np.clip(i, 0, max(self.time_s.size - 1, 0))
        out = np.where(ok, self.throttle[ic] if self.time_s.size else np.nan, np.nan)
        if self.time_s.size:
            out = np.where(ok & (t - self.time_s[ic] <= 2.0), out, np.nan)
        return out


def _sorted(t: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    ok = ~isolated_stamps(t) & np.isfinite(v)
    t, v = t[ok], v[ok]
    order = np.argsort(t, kind="stable")
    return t[order], v[order]


def _throttle_column(log: FlightLog) -> tuple[np.ndarray, np.ndarray, str] | None:
    for name, col, scale in THROTTLE_SOURCES:
        frame = vehicle_table(log, name)
        if frame is None or col not in frame.columns or len(frame) < 2:
            continue
        v = frame.numbers(col) * scale
        if name == "CTUN" and col == "ThO" and np.nanmax(np.abs(v)) > 5:  # a 0..1000 ThO (some 3.3 builds)
            v = v * 1e-3
        t, v = _sorted(frame.numbers("time_s"), v)
        if t.size >= 2:
            return t, np.clip(v, 0.0, 1.0), f"{name}.{col}"
    return None


def _motor_output(log: FlightLog) -> tuple[np.ndarray, np.ndarray, str] | None:
    lo, hi, _ = ardupilot.motor_pwm_range(log.params)
    spin_min = log.params.get("MOT_SPIN_MIN")
    if spin_min is None:
        thr_min = log.params.get("THR_MIN")
        spin_min = thr_min / 1000.0 if thr_min is not None and 0 <= thr_min < 500 else 0.15
    top = ardupilot.spin_max(log.params)
    for name, cols in MOTOR_SOURCES:
        frame = vehicle_table(log, name)
        if frame is None or not all(c in frame.columns for c in cols) or len(frame) < 2:
            continue
        pwm = np.mean([frame.numbers(c) for c in cols], axis=0)
        u = (pwm - lo) / (hi - lo)
        thrust = (u - spin_min) / max(top - spin_min, 1e-3)
        t, v = _sorted(frame.numbers("time_s"), thrust)
        if t.size >= 2:
            return t, np.clip(v, 0.0, 1.0), f"{name} motors 1-4"
    return None


def throttle_track(log: FlightLog, params: LiftParameters = DEFAULT_LIFT_PARAMETERS) -> ThrottleTrack | None:
    """The throttle of ``log`` with its lift threshold; ``None`` when the log has no throttle."""
    found = _throttle_column(log) or _motor_output(log)
    if found is None:
        return None
    t, v, source = found
    hover, hover_source = ardupilot.hover_throttle(log.params)
    if hover is not None and hover_source == "THR_MID":
        # THR_MID is the throttle stick's mid point the pilot set, not a learned hover: where the
        # log flies, the median throttle above lift says what hovering took.
        busy = v[v >= max(params.min_lift, params.lift_fraction * hover)]
        if busy.size >= params.min_hover_samples:
            hover, hover_source = float(np.median(busy)), "median throttle while lifting (THR_MID is only the stick mid)"
    if hover is None:
        busy = v[v >= params.min_lift]
        if busy.size >= 10:
            hover, hover_source = float(np.median(busy)), "median throttle above the lift floor"
        else:
            hover, hover_source = params.default_hover, f"default {params.default_hover:g}"
    threshold = max(params.min_lift, params.lift_fraction * hover)
    return ThrottleTrack(t, v, source, float(hover), hover_source, float(threshold))
