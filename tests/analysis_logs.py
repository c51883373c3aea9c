"""Synthetic ArduCopter 4.x logs with known truth for the report-analysis tests (verdict,
vibration, motors, battery, parameters, step response). Nothing here is a test.

:func:`flight_frames` builds the frames of one flight: armed at 10 s, liftoff at 15 s, climb to
10 m by 25 s, hover, descent from ``land_s`` to touchdown, disarm 3 s later; CTUN / ATT / RCOU /
VIBE / BAT / MOTB / XKF4 at 10 Hz with levels the caller chooses. :func:`write` writes them as a
DataFlash log with :func:`flightlog.formats.dataflash_writer.write_dataflash`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from flightlog.formats.dataflash_writer import write_dataflash
from flightlog.log import MessageFormat

ARM_S, LIFTOFF_S, CLIMBED_S = 10.0, 15.0, 25.0
#: PWM range and spin limits of the synthetic vehicle
PWM_MIN, PWM_MAX, SPIN_MIN, SPIN_MAX, EXPO = 1000.0, 2000.0, 0.15, 0.95, 0.65
TOP_PWM = PWM_MIN + (PWM_MAX - PWM_MIN) * SPIN_MAX

FORMATS = {
    "VIBE": MessageFormat("VIBE", 200, "QBfffI", ("TimeUS", "IMU", "VibeX", "VibeY", "VibeZ", "Clip")),
    "MOTB": MessageFormat("MOTB", 201, "QfffffB", ("TimeUS", "LiftMax", "BatVolt", "ThLimit", "ThrAvMx", "ThrOut",
                                                    "FailFlags")),
    "XKF4": MessageFormat("XKF4", 202, "QBccccfbbHIHb", ("TimeUS", "C", "SV", "SP", "SH", "SM", "SVT", "errRP",
                                                          "OFN", "FS", "TS", "SS", "PI")),
}


def _us(t) -> np.ndarray:
    return np.round(np.asarray(t, dtype=np.float64) * 1e6).astype(np.uint64)


def _f32(v) -> np.ndarray:
    return np.asarray(v, dtype=np.float32)


def thrust_to_pwm(thrust) -> np.ndarray:
    """ArduPilot's thrust_to_actuator (nominal voltage, lift_max 1) and output_to_pwm."""
    thrust = np.clip(np.asarray(thrust, dtype=np.float64), 0.0, 1.0)
    e = EXPO
    ratio = ((e - 1.0) + np.sqrt((1.0 - e) ** 2 + 4.0 * e * thrust)) / (2.0 * e)
    actuator = SPIN_MIN + (SPIN_MAX - SPIN_MIN) * ratio
    return PWM_MIN + (PWM_MAX - PWM_MIN) * actuator


def params_frame(params: dict, t0: float = 0.5, defaults: dict | None = None, changes=()) -> pd.DataFrame:
    """PARM rows: every parameter at ``t0`` (with ``defaults``, NaN where none), then
    ``changes`` = ``[(time_s, name, value)]``."""
    defaults = defaults or {}
    names = list(params) + [c[1] for c in changes]
    values = list(params.values()) + [c[2] for c in changes]
    times = [t0] * len(params) + [c[0] for c in changes]
    dflt = [defaults.get(n, np.nan) for n in names]
    return pd.DataFrame({"TimeUS": _us(times), "Name": np.array(names, dtype=object), "Value": _f32(values),
                         "Default": _f32(dflt)})


BASE_PARAMS = {
    "MOT_PWM_MIN": PWM_MIN, "MOT_PWM_MAX": PWM_MAX, "MOT_SPIN_MIN": SPIN_MIN, "MOT_SPIN_MAX": SPIN_MAX,
    "MOT_THST_EXPO": EXPO, "MOT_THST_HOVER": 0.4, "SERVO1_FUNCTION": 33.0, "SERVO2_FUNCTION": 34.0,
    "SERVO3_FUNCTION": 35.0, "SERVO4_FUNCTION": 36.0, "FRAME_CLASS": 1.0, "ANGLE_MAX": 3000.0,
    "BATT_LOW_VOLT": 14.4, "BATT_CRT_VOLT": 14.0, "FS_EKF_THRESH": 0.8, "INS_GYRO_FILTER": 20.0,
    "INS_HNTCH_ENABLE": 1.0, "INS_HNTCH_FREQ": 80.0, "INS_HNTCH_BW": 40.0, "INS_HNTCH_REF": 0.4,
    "INS_HNTCH_MODE": 1.0, "INS_HNTCH_HMNCS": 3.0, "INS_HNTCH_FM_RAT": 0.8,
}


def flight_frames(*, duration_s: float = 90.0, land_s: float = 70.0, hover: float = 0.4, vibe_mps2: float = 10.0,
                  clip_increase: int = 0, saturate: tuple[float, float] | None = None, battery_v: float = 16.6,
                  sag_v: float = 1.0, resistance_ohm: float = 0.03, crash_s: float | None = None,
                  gap: tuple[float, float] | None = None, ekf_ratio: float = 0.1, errors=(),
                  params: dict | None = None, param_changes=(), defaults: dict | None = None,
                  seed: int = 0) -> dict[str, pd.DataFrame]:
    """The frames of one synthetic flight (see the module docstring).

    ``saturate``: (start, end) with motor 1 at its maximum; ``crash_s``: the vehicle flips
    there (roll to 170 deg), falls, ERR CRASH_CHECK 1 s later and disarms; ``gap``: no record
    at all in (start, end); ``sag_v``: voltage drop under hover current, the current being
    ``sag_v / resistance_ohm``.
    """
    rng = np.random.default_rng(seed)
    disarm_s = duration_s - 5.0
    touch_s = land_s + 10.0
    end_air = crash_s + 2.0 if crash_s is not None else touch_s
    if crash_s is not None:
        disarm_s = crash_s + 3.0
    t = np.round(np.arange(0.0, duration_s, 0.1) + 0.05, 6)
    if gap is not None:
        t = t[(t < gap[0]) | (t > gap[1])]
    n = t.size
    h = np.interp(t, [0, LIFTOFF_S, CLIMBED_S, land_s, touch_s, duration_s], [0, 0, 10, 10, 0, 0])
    if crash_s is not None:
        h = np.where(t >= crash_s, np.interp(t, [crash_s, crash_s + 2.0], [h[np.searchsorted(t, crash_s)], 0.0]), h)
    airborne = (t >= LIFTOFF_S - 0.5) & (t < end_air)
    armed = (t >= ARM_S) & (t < disarm_s)
    thr = np.where(airborne, hover + 0.02 * np.sin(t), np.where(armed, 0.05, 0.0))
    roll = rng.normal(0, 1.0, n)
    if crash_s is not None:
        roll = np.where(t >= crash_s, np.interp(t, [crash_s, crash_s + 0.5], [0.0, 170.0]), roll)
    zeros = _f32(np.zeros(n))
    # the climb rate of the same profile (cm/s): a CTUN.CRt that contradicts CTUN.Alt is flagged
    climb_cm_s = np.round(100.0 * np.gradient(h, t)).astype(np.int16)
    out: dict[str, pd.DataFrame] = {}
    out["CTUN"] = pd.DataFrame({"TimeUS": _us(t), "ThI": _f32(thr), "ABst": zeros, "ThO": _f32(thr),
                                "ThH": _f32(np.full(n, hover)), "DAlt": _f32(h), "Alt": _f32(h + rng.normal(0, .05, n)),
                                "BAlt": np.round(h, 2), "DSAlt": zeros, "SAlt": zeros, "TAlt": zeros,
                                "DCRt": climb_cm_s, "CRt": climb_cm_s})
    out["ATT"] = pd.DataFrame({"TimeUS": _us(t), "DesRoll": _f32(np.clip(roll, -30, 30)), "Roll": _f32(roll),
                               "DesPitch": zeros, "Pitch": zeros, "DesYaw": _f32(np.full(n, 90.0)),
                               "Yaw": _f32(np.full(n, 90.0)), "AEKF": np.full(n, 3, np.uint8)})
    # motors: thrust around the hover throttle, motor 1 a little harder (known imbalance)
    thrust = np.vstack([thr * f for f in (1.06, 0.98, 0.98, 0.98)])
    pwm = np.where(armed[None, :], thrust_to_pwm(thrust), PWM_MIN)
    pwm = np.where(armed[None, :] & ~airborne[None, :], PWM_MIN + (PWM_MAX - PWM_MIN) * 0.1, pwm)
    if saturate is not None:
        pwm[0, (t >= saturate[0]) & (t <= saturate[1])] = TOP_PWM
    rcou = {"TimeUS": _us(t)}
    for k in range(14):
        rcou[f"C{k + 1}"] = np.round(pwm[k]).astype(np.uint16) if k < 4 else np.full(n, 1500, np.uint16)
    out["RCOU"] = pd.DataFrame(rcou)
    vib = np.abs(rng.normal(vibe_mps2, 0.05 * vibe_mps2 + 0.1, (3, n)))
    clip = np.zeros(n, np.uint32)
    if clip_increase:
        clip = np.where(t >= 40.0, clip_increase, 0).astype(np.uint32)
    out["VIBE"] = pd.DataFrame({"TimeUS": _us(t), "IMU": np.zeros(n, np.uint8), "VibeX": _f32(vib[0]),
                                "VibeY": _f32(vib[1]), "VibeZ": _f32(vib[2]), "Clip": clip})
    current = np.where(airborne, sag_v / resistance_ohm * thr / hover, np.where(armed, 0.5, 0.2))
    drawn = np.cumsum(current * 0.1) / 3.6  # mAh
    volt = battery_v - resistance_ohm * current - 0.0005 * drawn + rng.normal(0, 0.01, n)
    out["BAT"] = pd.DataFrame({"TimeUS": _us(t), "Inst": np.zeros(n, np.uint8), "Volt": _f32(volt),
                               "VoltR": _f32(volt + resistance_ohm * current), "Curr": _f32(current),
                               "CurrTot": _f32(drawn), "EnrgTot": _f32(np.cumsum(volt * current * 0.1) / 3600.0),
                               "Temp": np.zeros(n, np.int16), "Res": _f32(np.full(n, resistance_ohm)),
                               "RemPct": np.full(n, 90, np.uint8), "H": np.ones(n, np.uint8),
                               "SH": np.zeros(n, np.uint8)})
    ones = _f32(np.ones(n))
    out["MOTB"] = pd.DataFrame({"TimeUS": _us(t), "LiftMax": ones, "BatVolt": ones, "ThLimit": ones, "ThrAvMx": ones,
                                "ThrOut": _f32(thr), "FailFlags": np.full(n, 2, np.uint8)})
    ratio = np.full(n, ekf_ratio)
    out["XKF4"] = pd.DataFrame({"TimeUS": _us(t), "C": np.zeros(n, np.uint8), "SV": _f32(ratio), "SP": _f32(ratio),
                                "SH": _f32(np.full(n, 0.1)), "SM": _f32(ratio), "SVT": zeros,
                                "errRP": np.zeros(n, np.int8), "OFN": np.zeros(n, np.int8),
                                "FS": np.zeros(n, np.uint16), "TS": np.zeros(n, np.uint32),
                                "SS": np.zeros(n, np.uint16), "PI": np.zeros(n, np.int8)})
    p = {**BASE_PARAMS, **(params or {})}
    out["PARM"] = params_frame(p, defaults=defaults, changes=param_changes)
    out["MSG"] = pd.DataFrame({"TimeUS": _us([0.2, 0.3]), "Message": np.array(["ArduCopter V4.5.1 (abcdef12)",
                                                                              "Frame: QUAD/X"], dtype=object)})
    out["MODE"] = pd.DataFrame({"TimeUS": _us([1.0]), "Mode": np.array([2], np.int8), "ModeNum": np.array([2], np.uint8),
                                "Rsn": np.array([1], np.uint8)})
    arm_t = [ARM_S, disarm_s]
    out["ARM"] = pd.DataFrame({"TimeUS": _us(arm_t), "ArmState": np.array([1, 0], np.uint8),
                               "ArmChecks": np.zeros(2, np.uint32), "Forced": np.zeros(2, np.uint8),
                               "Method": np.array([0, 12 if crash_s is not None else 13], np.uint8)})
    err = list(errors) + ([(crash_s + 1.0, 12, 1)] if crash_s is not None else [])
    if err:
        out["ERR"] = pd.DataFrame({"TimeUS": _us([e[0] for e in err]), "Subsys": np.array([e[1] for e in err], np.uint8),
                                   "ECode": np.array([e[2] for e in err], np.uint8)})
    return out


RATE_COLUMNS = ("RDes", "R", "ROut", "PDes", "P", "POut", "YDes", "Y", "YOut", "ADes", "A", "AOut", "AOutSlew")


def slow_rate(frames: dict[str, pd.DataFrame]) -> pd.DataFrame:
    """A RATE frame at the 10 Hz of the flight's CTUN, all zeros (a log without ATTITUDE_FAST)."""
    slow = frames["CTUN"][["TimeUS"]].copy()
    for col in RATE_COLUMNS:
        slow[col] = np.zeros(len(slow), np.float32)
    return slow


def read_quiet(path) -> "flightlog.FlightLog":
    """``flightlog.read`` with its warnings (units, damage) silenced."""
    import warnings

    import flightlog

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return flightlog.read(path)


def write(path: Path, frames: dict[str, pd.DataFrame]) -> Path:
    """Write ``frames`` as a DataFlash log at ``path`` and return the path."""
    write_dataflash(path, frames, {k: v for k, v in FORMATS.items() if k in frames})
    return Path(path)
