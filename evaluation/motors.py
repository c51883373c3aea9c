"""Motor outputs over a flight: per-motor PWM, saturation, imbalance, hover throttle and margin,
and the mixer's thrust limit.

Which output drives which motor: ``SERVOn_FUNCTION`` 33..40 are motors 1..8 and 82..85 motors
9..12 (3.5+); older logs have no such parameters and drive motors 1..N on outputs 1..N, N from
``FRAME_CLASS`` or the frame named in the firmware banner (``Frame: QUAD``, ``[..., HEXA]``).
Output n is ``RCOU.Cn`` (``Chn`` / ``Chann`` in 3.2-3.3 logs) or, in a tlog,
``SERVO_OUTPUT_RAW.servon_raw``.

The motor PWM range is ``MOT_PWM_MIN/MAX`` where set, else ``RC3_MIN/MAX`` (from
:func:`flightlog.ardupilot.motor_pwm_range`). From 3.4 the mixer's thrust (0..1) maps to the
output as ArduPilot's ``AP_MotorsMulticopter::thrust_to_actuator`` does::

    actuator = MOT_SPIN_MIN + (MOT_SPIN_MAX - MOT_SPIN_MIN) * curve(thrust)
    pwm      = pwm_min + (pwm_max - pwm_min) * actuator

with ``curve`` the ``MOT_THST_EXPO`` linearisation, whose inverse is
``thrust = ((1 - expo) * a + expo * a^2)`` for ``a = (actuator - MOT_SPIN_MIN) / (MOT_SPIN_MAX -
MOT_SPIN_MIN)`` (at nominal battery voltage). So a motor is

* at its maximum when ``pwm >= pwm_min + (pwm_max - pwm_min) * MOT_SPIN_MAX`` (thrust 1) or at its
  own ``SERVOn_MAX``;
* at its minimum in the air when ``pwm <= pwm_min + (pwm_max - pwm_min) * MOT_SPIN_MIN`` (thrust
  0): it can give no less, so the mixer has lost authority on that side.

Before 3.4 there is no linearisation and the in-flight minimum is ``THR_MIN`` (0..1000 of the
range): those logs get the PWM statistics and the saturation times, no thrust fractions.

Hover throttle: the median motor throttle (``CTUN.ThO``, 0..1; 0..1000 before 3.4) over the
window, the learned hover (``CTUN.ThH``) and ``MOT_THST_HOVER``. From 3.4 ``ThO`` is a thrust
fraction, so the thrust-to-weight ratio is ``1 / hover`` (at nominal voltage): 2 means twice the
hover thrust is available. ``MOTB.ThLimit`` (3.4+) is the largest throttle the battery current
limit (``MOT_BAT_CURR_MAX``) allows, 1 without a limit: the time with it below 1 is the time the
mixer's thrust was limited.

Imbalance: each motor's mean thrust (or PWM above the minimum before 3.4) relative to the mean
over all motors; the spread ``(max - min) / mean`` in % points to a centre of gravity off the
middle, a bent arm, a weak motor or a twisted frame.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from flightlog import ardupilot
from flightlog.evaluation.logseries import clean_dict, frame_of, logged_rate_hz, mean_or_nan, percentile_or_nan, rows_between, values
from flightlog.log import FlightLog

#: FRAME_CLASS -> number of motors (ArduCopter's AP_Motors_Class::motor_frame_class)
FRAME_CLASS_MOTORS = {1: 4, 2: 6, 3: 8, 4: 8, 5: 6, 7: 3, 10: 1, 11: 2, 12: 12, 14: 10}
#: frame names in firmware banners -> number of motors
FRAME_WORDS = {"QUAD": 4, "HEXA": 6, "OCTA": 8, "OCTA_QUAD": 8, "OCTAQUAD": 8, "Y6": 6, "TRI": 3, "DODECA": 12,
               "DECA": 10, "SINGLE": 1, "COAX": 2}


#: MOTB.ThLimit below 1 by more than this is a thrust limit in force
THRUST_LIMIT_TOLERANCE = 1e-3
#: vehicles the multirotor motor analysis applies to
MULTIROTORS = frozenset({"copter", "unknown"})


def motor_function(value: float | None) -> int | None:
    """Motor number of a ``SERVOn_FUNCTION`` value (33..40 -> 1..8, 82..85 -> 9..12)."""
    if value is None or not np.isfinite(value):
        return None
    v = int(value)
    if 33 <= v <= 40:
        return v - 32
    if 82 <= v <= 85:
        return v - 73
    return None


#: frame names in firmware banners -> FRAME_CLASS (AP_Motors_Class::motor_frame_class)
FRAME_WORD_CLASSES = {"QUAD": 1, "HEXA": 2, "OCTA": 3, "OCTA_QUAD": 4, "OCTAQUAD": 4, "Y6": 5, "TRI": 7,
                      "SINGLE": 10, "COAX": 11, "DODECA": 12, "DECA": 14}
#: motors in a 3.0-3.2 MOT format -> FRAME_CLASS (8 motors: an octa; an octaquad build logs the same)
MOT_COUNT_CLASSES = {4: 1, 6: 2, 8: 3}


def _banner_word(log: FlightLog) -> str | None:
    texts = [t.text for t in log.texts] + ([log.firmware.string] if log.firmware is not None else [])
    for text in texts:
        for word in sorted(FRAME_WORDS, key=len, reverse=True):
            if re.search(rf"(Frame:\s*|[\[, ]){word}\b", text.upper()):
                return word
    return None


def frame_class_of(log: FlightLog) -> tuple[int | None, str]:
    """The vehicle's FRAME_CLASS and where it was read: the parameter (3.4 and later), else the
    frame named in the firmware banner (``Frame: OCTA``; 3.x builds were compiled per frame, whose
    FRAME parameter is only the orientation), else the MOT format's motor count (3.0-3.2).
    (None, why) when the log does not say."""
    fc = log.params.get("FRAME_CLASS")
    if fc is not None and np.isfinite(fc):
        return int(fc), f"FRAME_CLASS={int(fc)}"
    word = _banner_word(log)
    if word is not None:
        return FRAME_WORD_CLASSES[word], f"frame {word} (firmware banner)"
    count = mot_format_motors(log)
    if count in MOT_COUNT_CLASSES:
        return MOT_COUNT_CLASSES[count], f"MOT format with Mot1-Mot{count}"
    return None, "no FRAME_CLASS, frame banner or MOT format"


def _frame_motor_count(log: FlightLog) -> tuple[int, str]:
    fc = log.params.get("FRAME_CLASS")
    if fc is not None and int(fc) in FRAME_CLASS_MOTORS:
        return FRAME_CLASS_MOTORS[int(fc)], f"FRAME_CLASS {int(fc)}"
    word = _banner_word(log)
    if word is not None:
        return FRAME_WORDS[word], f"frame {word} (firmware banner)"
    count = mot_format_motors(log)
    if count:
        return count, f"MOT format with Mot1-Mot{count} (the motor count a 3.x build was compiled for)"
    return 4, "frame unknown: assumed a quad on outputs 1-4"


def mot_format_motors(log: FlightLog) -> int | None:
    """Motors in the log's MOT format (ArduCopter 3.0-3.2: Mot1..MotN, one column per motor of the
    frame the firmware was built for; the FRAME parameter of those versions is only the orientation),
    or None without a MOT format. Known from the FMT line even when no MOT record was logged."""
    fmt = log.formats.get("MOT")
    if fmt is None:
        return None
    motors = [c for c in fmt.columns if re.fullmatch(r"Mot\d+", c)]
    return len(motors) or None


def motor_outputs(log: FlightLog) -> tuple[dict[int, int], str]:
    """Motor number -> output (servo) number, and how that was decided."""
    mapping = {}
    for n in range(1, 33):
        m = motor_function(log.params.get(f"SERVO{n}_FUNCTION"))
        if m is not None and m not in mapping:
            mapping[m] = n
    if mapping:
        return dict(sorted(mapping.items())), "SERVOn_FUNCTION"
    count, why = _frame_motor_count(log)
    return {m: m for m in range(1, count + 1)}, f"{why}: motors 1-{count} on outputs 1-{count}"


def _output_columns(log: FlightLog) -> tuple[str, dict[int, str]] | None:
    """(message, output number -> column) of the log's servo outputs."""
    for name, patterns in (("RCOU", ("C{}", "Ch{}", "Chan{}")), ("SERVO_OUTPUT_RAW", ("servo{}_raw",)),
                           ("MOT", ("Mot{}",))):  # 3.0-3.2 MOT: PWM per motor (motor n on output n)
        frame = frame_of(log, name)
        if frame is None:
            continue
        for pat in patterns:
            cols = {n: pat.format(n) for n in range(1, 33) if pat.format(n) in frame.columns}
            if cols:
                if name == "RCOU":
                    extra = frame_of(log, "RCO2")
                    if extra is not None:
                        cols.update({n: f"C{n}" for n in range(15, 19) if f"C{n}" in extra.columns})
                return name, cols
    return None


@dataclass(frozen=True)
class MotorStats:
    """One motor over the window. PWM in microseconds, times in seconds, thrust 0..1."""

    motor: int
    output: int
    column: str
    n: int
    mean_pwm_us: float
    min_pwm_us: float
    max_pwm_us: float
    p95_pwm_us: float
    at_max_s: float
    at_min_s: float
    mean_thrust: float | None = None
    relative_pct: float | None = None

    def to_dict(self) -> dict:
        return clean_dict(dict(self.__dict__))


@dataclass(frozen=True)
class HoverThrottle:
    """Hover throttle over the window (0..1) and the thrust margin it implies.

    ``thrust_to_weight`` is ``1 / median_throttle`` where the throttle is a thrust fraction
    (3.4+), None otherwise (``note`` says why)."""

    median_throttle: float | None
    learned_hover: float | None
    param_hover: float | None
    param_name: str
    thrust_to_weight: float | None
    source: str
    note: str = ""

    def to_dict(self) -> dict:
        return clean_dict(dict(self.__dict__))


@dataclass(frozen=True, eq=False)
class Motors:
    """Motor outputs over ``[start_s, end_s]``.

    ``available`` is False (with ``note``) when the log has no servo outputs in the window.
    ``any_at_max_s`` / ``any_at_min_s``: time with at least one motor at its maximum /
    in-flight minimum. ``thrust_limit_s``: time with ``MOTB.ThLimit`` set (None unlogged).
    ``imbalance_pct``: spread of the motors' mean thrust (or PWM above the minimum) in % of
    their mean.
    """

    start_s: float
    end_s: float
    source: str
    mapping: str
    pwm_min_us: float
    pwm_max_us: float
    pwm_range_source: str
    top_pwm_us: float
    bottom_pwm_us: float
    bottom_source: str
    rate_hz: float
    motors: tuple[MotorStats, ...] = ()
    any_at_max_s: float = 0.0
    any_at_min_s: float = 0.0
    duration_s: float = 0.0
    thrust_limit_s: float | None = None
    imbalance_pct: float | None = None
    linearised: bool = False
    hover: HoverThrottle | None = None
    note: str = ""
    time_s: np.ndarray = field(default_factory=lambda: np.array([]), repr=False)
    pwm_us: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)), repr=False)

    @property
    def available(self) -> bool:
        return bool(self.motors)

    @property
    def at_max_fraction(self) -> float | None:
        return self.any_at_max_s / self.duration_s if self.duration_s > 0 and self.available else None

    def to_dict(self) -> dict:
        return clean_dict({
            "start_s": self.start_s, "end_s": self.end_s, "source": self.source, "mapping": self.mapping,
            "pwm_min_us": self.pwm_min_us, "pwm_max_us": self.pwm_max_us, "pwm_range_source": self.pwm_range_source,
            "top_pwm_us": self.top_pwm_us, "bottom_pwm_us": self.bottom_pwm_us, "bottom_source": self.bottom_source,
            "rate_hz": self.rate_hz, "available": self.available, "note": self.note, "linearised": self.linearised,
            "motors": [m.to_dict() for m in self.motors], "any_at_max_s": self.any_at_max_s,
            "any_at_min_s": self.any_at_min_s, "duration_s": self.duration_s, "at_max_fraction": self.at_max_fraction,
            "thrust_limit_s": self.thrust_limit_s, "imbalance_pct": self.imbalance_pct,
            "hover": None if self.hover is None else self.hover.to_dict()})

    def to_frame(self) -> pd.DataFrame:
        """Columns ``time_s`` and ``motor1 .. motorN`` (PWM, us)."""
        out = {"time_s": self.time_s}
        for k, m in enumerate(self.motors):
            out[f"motor{m.motor}"] = self.pwm_us[k] if self.pwm_us.size else np.array([])
        return pd.DataFrame(out)


def thrust_from_pwm(pwm_us: np.ndarray, pwm_min_us: float, pwm_max_us: float, spin_min: float, spin_max: float,
                    expo: float) -> np.ndarray:
    """Thrust fraction (0..1, nominal voltage) of motor PWM, inverting ArduPilot's
    ``thrust_to_actuator`` (see the module docstring)."""
    actuator = (np.asarray(pwm_us, dtype=np.float64) - pwm_min_us) / (pwm_max_us - pwm_min_us)
    a = np.clip((actuator - spin_min) / max(spin_max - spin_min, 1e-6), 0.0, 1.0)
    return (1.0 - expo) * a + expo * a * a


def _sample_dt(t: np.ndarray) -> np.ndarray:
    """Time each sample stands for: the step to the next one, capped at 3 nominal steps."""
    if t.size < 2:
        return np.zeros(t.size)
    nominal = float(np.median(np.diff(t)))
    dt = np.diff(t, append=t[-1] + nominal)
    return np.clip(dt, 0.0, 3.0 * nominal)


def hover_throttle(log: FlightLog, start_s: float, end_s: float, linearised: bool) -> HoverThrottle:
    """Hover throttle over ``[start_s, end_s]`` (see the module docstring)."""
    param, pname = ardupilot.hover_throttle(log.params)
    rows = rows_between(frame_of(log, "CTUN"), start_s, end_s)
    median = learned = None
    source = ""
    if rows is not None:
        col = next((c for c in ("ThO", "ThrOut") if c in rows.columns), None)
        if col is not None:
            v = values(rows, col)
            v = v[np.isfinite(v)]
            if v.size:
                if np.nanmax(np.abs(v)) > 5.0:  # 0..1000 (3.3 and earlier)
                    v = v * 1e-3
                median = float(np.median(v))
                source = f"median CTUN.{col}"
        if "ThH" in rows.columns:
            h = values(rows, "ThH")
            h = h[np.isfinite(h) & (h > 0)]
            learned = float(np.median(h)) if h.size else None
    twr, note = None, ""
    if median is None:
        note = "no CTUN throttle in the window"
    elif not linearised:
        note = "no thrust linearisation before ArduCopter 3.4: the throttle is no thrust fraction, no margin given"
    elif median <= 0.05:
        note = f"median throttle {median:.2f}: not flying on the motors' thrust"
    else:
        twr = 1.0 / median
    return HoverThrottle(median, learned, param, pname, twr, source, note)


def motors(log: FlightLog, start_s: float, end_s: float) -> Motors:
    """Motor outputs of ``log`` over ``[start_s, end_s]`` (s since boot); see the module docstring."""
    lo, hi, range_source = ardupilot.motor_pwm_range(log.params)
    if log.vehicle not in MULTIROTORS:
        return Motors(start_s, end_s, "", "", lo, hi, range_source, hi, lo, "", float("nan"),
                      note=f"{log.vehicle} log: the multirotor motor analysis does not apply")
    linearised = "MOT_THST_EXPO" in log.params and "MOT_SPIN_MIN" in log.params
    if linearised:
        spin_min = float(log.params["MOT_SPIN_MIN"])
        spin_max = ardupilot.spin_max(log.params)
        top = lo + (hi - lo) * spin_max
        bottom = lo + (hi - lo) * spin_min
        bottom_source = "MOT_SPIN_MIN"
    else:
        spin_min, spin_max = 0.0, 1.0
        thr_min = log.params.get("THR_MIN")
        top = hi
        frac = float(thr_min) / 1000.0 if thr_min is not None and 0 <= thr_min < 500 else 0.0
        bottom = lo + (hi - lo) * frac
        bottom_source = "THR_MIN (0..1000 of the range)" if frac else "the range's minimum"
    mapping, how = motor_outputs(log)
    found = _output_columns(log)
    thrust_limit = None
    motb = rows_between(frame_of(log, "MOTB"), start_s, end_s)
    if motb is not None and "ThLimit" in motb.columns:
        tm = motb["time_s"].to_numpy(dtype=np.float64)
        thrust_limit = float(np.sum(_sample_dt(tm)[values(motb, "ThLimit") < 1.0 - THRUST_LIMIT_TOLERANCE]))
    hover = hover_throttle(log, start_s, end_s, linearised)
    base = dict(pwm_min_us=lo, pwm_max_us=hi, pwm_range_source=range_source, top_pwm_us=top, bottom_pwm_us=bottom,
                bottom_source=bottom_source, thrust_limit_s=thrust_limit, linearised=linearised, hover=hover)
    if found is None:
        return Motors(start_s, end_s, "", how, rate_hz=float("nan"), note="no servo outputs (RCOU / SERVO_OUTPUT_RAW / MOT)",
                      **base)
    name, columns = found
    frame = frame_of(log, name)
    rows = rows_between(frame, start_s, end_s)
    rate = logged_rate_hz(frame["time_s"].to_numpy(dtype=np.float64))
    if rows is None:
        return Motors(start_s, end_s, name, how, rate_hz=rate, note=f"no {name} record in the window", **base)
    t = rows["time_s"].to_numpy(dtype=np.float64)
    dt = _sample_dt(t)
    used = [(m, out) for m, out in mapping.items() if out in columns and columns[out] in rows.columns]
    missing = [m for m, out in mapping.items() if (m, out) not in used]
    if not used:
        return Motors(start_s, end_s, name, how, rate_hz=rate,
                      note=f"the motor outputs ({', '.join(str(o) for o in mapping.values())}) are not in {name}", **base)
    pwm = np.vstack([values(rows, columns[out]) for _, out in used])
    expo = float(log.params.get("MOT_THST_EXPO", 0.0)) if linearised else 0.0
    stats = []
    any_max = np.zeros(t.size, dtype=bool)
    any_min = np.zeros(t.size, dtype=bool)
    level = []
    for k, (m, out) in enumerate(used):
        v = pwm[k]
        servo_max = log.params.get(f"SERVO{out}_MAX")
        limit = min(top, float(servo_max)) if servo_max and servo_max > lo else top
        at_max = v >= limit - 1.0
        at_min = v <= bottom + 1.0
        any_max |= at_max
        any_min |= at_min
        thrust = mean_or_nan(thrust_from_pwm(v, lo, hi, spin_min, spin_max, expo)) if linearised else None
        level.append(thrust if linearised else mean_or_nan(v) - bottom)
        finite = v[np.isfinite(v)]
        stats.append(MotorStats(m, out, columns[out], int(finite.size),
                                mean_or_nan(finite),
                                float(finite.min()) if finite.size else float("nan"),
                                float(finite.max()) if finite.size else float("nan"), percentile_or_nan(finite, 95),
                                float(dt[at_max].sum()), float(dt[at_min].sum()), thrust))
    lv = np.array(level, dtype=np.float64)
    imbalance = None
    if lv.size >= 2 and np.isfinite(lv).all() and lv.mean() > 0:
        imbalance = float((lv.max() - lv.min()) / lv.mean() * 100.0)
        stats = [MotorStats(**{**s.__dict__, "relative_pct": float((lv[k] / lv.mean() - 1.0) * 100.0)})
                 for k, s in enumerate(stats)]
    note = f"motors {missing} have no output column in {name}" if missing else ""
    return Motors(start_s, end_s, name, how, rate_hz=rate, motors=tuple(stats), any_at_max_s=float(dt[any_max].sum()),
                  any_at_min_s=float(dt[any_min].sum()), duration_s=float(dt.sum()), imbalance_pct=imbalance,
                  note=note, time_s=t, pwm_us=pwm, **base)
