"""Helpers shared by several test modules (import them with ``from helpers import ...``).

Small generated logs and documents with known content, and HTML slicing for the report tests.
Nothing here is a test; pytest does not collect this module.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from flightlog.app.batch.results import LogResult, LogTask, RunResult
from flightlog.formats.dataflash_writer import write_dataflash

#: tool version the store tests record
TOOL = "test-1"


# --------------------------------------------------------------------------- logs

QUAD_RATE_HZ = 10.0
ARM_S, LIFT_S, LAND_S, DISARM_S = 10.0, 12.0, 112.0, 115.0
CRASH_S, CRASH_ERR_S = 70.0, 73.0
GAP = (50.0, 60.0)
SATURATION = (40.0, 52.0)


def quad_frames(variant: str = "clean", seed: int = 1, *, fast_rate: tuple | None = None) -> dict[str, pd.DataFrame]:
    """A 4.x quad log (ATT, CTUN, RCOU, VIBE, BAT, EV, ARM, MODE, PARM) with a known story.

    It arms at 10 s, lifts off at 12 s, climbs to 10 m by 25 s, hovers, descends from 100 s,
    lands at 112 s and disarms at 115 s. ``variant``: ``clean``; ``crash`` (rolls over at 70 s,
    falls, ERR CRASH_CHECK 12/1 and disarm at 73 s); ``gap`` (no record from 50 to 60 s);
    ``saturation`` (motor 1 at 1950 us, the top of its range, from 40 to 52 s).

    ``fast_rate = (rate_hz, (wn_hz, zeta) before, (wn_hz, zeta) after, change_s)`` adds RATE at
    ``rate_hz`` whose roll/pitch/yaw gyro follow the target through a second-order loop of natural
    frequency ``wn_hz`` and damping ``zeta``, changing at ``change_s`` together with a logged
    ATC_RAT_RLL_P / _PIT_P / _YAW_P change.
    """
    rng = np.random.default_rng(seed)
    end = 125.0
    t = np.arange(0.0, end, 1.0 / QUAD_RATE_HZ) + 0.05
    disarm = CRASH_ERR_S if variant == "crash" else DISARM_S
    height = np.interp(t, [0, LIFT_S, 25, 100, LAND_S, end], [0, 0, 10, 10, 0, 0])
    roll_des = np.where((t > 30) & (t < 90), 4 * np.sign(np.sin(t / 3)), 0.0)
    roll = np.interp(t - 0.15, t, roll_des) + rng.normal(0, 0.3, t.size)
    airborne = (t >= LIFT_S) & (t < LAND_S)
    throttle = np.where(airborne, 0.42, 0.0)
    if variant == "crash":
        roll = np.where(t >= CRASH_S, np.interp(t, [CRASH_S, CRASH_S + 1.0], [roll[0], 178.0]), roll)
        height = np.where(t >= CRASH_S, np.interp(t, [CRASH_S, CRASH_S + 1.6], [10.0, 0.0]), height)
        airborne = airborne & (t < CRASH_S + 1.6)
        throttle = np.where(t >= disarm, 0.0, throttle)
    armed = (t >= ARM_S) & (t < disarm)
    pwm = np.where(armed, np.where(airborne, 1500.0, 1150.0), 1000.0)
    motors = np.tile(pwm, (4, 1)) + rng.normal(0, 5, (4, t.size)) * armed
    if variant == "saturation":
        motors[0] = np.where((t >= SATURATION[0]) & (t < SATURATION[1]), 1950.0, motors[0])
    zeros = _f32(np.zeros(t.size))
    # the climb rate of the same profile (cm/s): a CTUN.CRt that contradicts CTUN.Alt is flagged
    climb_cm_s = np.round(100.0 * np.gradient(height, t)).astype(np.int16)
    frames = {
        "ATT": pd.DataFrame({"TimeUS": _us(t), "DesRoll": _f32(roll_des), "Roll": _f32(roll), "DesPitch": zeros,
                             "Pitch": _f32(rng.normal(0, 0.3, t.size)), "DesYaw": _f32(np.full(t.size, 90.0)),
                             "Yaw": _f32(90 + rng.normal(0, 0.5, t.size)), "AEKF": np.full(t.size, 3, np.uint8)}),
        "CTUN": pd.DataFrame({"TimeUS": _us(t), "ThI": _f32(throttle), "ABst": zeros, "ThO": _f32(throttle),
                              "ThH": _f32(np.full(t.size, 0.42)), "DAlt": _f32(height),
                              "Alt": _f32(height + rng.normal(0, 0.05, t.size) * (height > 0)),
                              "BAlt": _f32(height), "DSAlt": zeros, "SAlt": zeros, "TAlt": zeros,
                              "DCRt": climb_cm_s, "CRt": climb_cm_s}),
        "RCOU": pd.DataFrame({"TimeUS": _us(t), **{f"C{k + 1}": np.round(motors[k]).astype(np.uint16) for k in range(4)},
                              **{f"C{k}": np.zeros(t.size, np.uint16) for k in range(5, 15)}}),
        "VIBE": pd.DataFrame({"TimeUS": _us(t), "IMU": np.zeros(t.size, np.uint8),
                              "VibeX": _f32(np.abs(rng.normal(3, 0.5, t.size))),
                              "VibeY": _f32(np.abs(rng.normal(3, 0.5, t.size))),
                              "VibeZ": _f32(np.abs(rng.normal(5, 0.5, t.size))), "Clip": np.zeros(t.size, np.uint32)}),
        "BAT": pd.DataFrame({"TimeUS": _us(t), "Inst": np.zeros(t.size, np.uint8),
                             "Volt": _f32(16.6 - 0.01 * np.maximum(t - ARM_S, 0) - 0.6 * airborne),
                             "VoltR": _f32(np.full(t.size, 16.6)), "Curr": _f32(np.where(airborne, 12.0, 0.5)),
                             "CurrTot": _f32(np.cumsum(np.where(airborne, 12.0, 0.5)) / QUAD_RATE_HZ / 3.6),
                             "EnrgTot": _f32(np.cumsum(np.where(airborne, 190.0, 8.0)) / QUAD_RATE_HZ / 3600),
                             "Temp": zeros, "Res": _f32(np.full(t.size, 0.05)), "RemPct": np.full(t.size, 80, np.uint8),
                             "H": np.ones(t.size, np.uint8), "SH": np.full(t.size, 100, np.uint8)}),
    }
    if variant == "gap":
        keep = ~((t >= GAP[0]) & (t < GAP[1]))
        frames = {k: v[keep].reset_index(drop=True) for k, v in frames.items()}
    events = [(ARM_S, 10), (LIFT_S + 0.3, 28)] + ([(LAND_S + 0.5, 18)] if variant != "crash" else []) + [(disarm, 11)]
    frames["EV"] = pd.DataFrame({"TimeUS": _us([e[0] for e in events]), "Id": np.array([e[1] for e in events], np.uint8)})
    frames["ARM"] = pd.DataFrame({"TimeUS": _us([ARM_S, disarm]), "ArmState": np.array([1, 0], np.uint8),
                                  "ArmChecks": np.zeros(2, np.uint32), "Forced": np.zeros(2, np.uint8),
                                  "Method": np.array([1, 12 if variant == "crash" else 13], np.uint8)})
    frames["MODE"] = pd.DataFrame({"TimeUS": _us([1.0, 95.0]), "Mode": np.array([2, 9], np.int8),
                                   "ModeNum": np.array([2, 9], np.uint8), "Rsn": np.array([1, 2], np.uint8)})
    if variant == "crash":
        frames["ERR"] = pd.DataFrame({"TimeUS": _us([CRASH_ERR_S]), "Subsys": np.array([12], np.uint8),
                                      "ECode": np.array([1], np.uint8)})
    frames["MSG"] = pd.DataFrame({"TimeUS": _us([0.2, 0.3]), "Message": ["ArduCopter V4.5.1 (abcdef12)",
                                                                          "Frame: QUAD/X"]})
    names = ["MOT_PWM_MIN", "MOT_PWM_MAX", "MOT_SPIN_MIN", "MOT_SPIN_MAX", "MOT_THST_EXPO", "MOT_THST_HOVER", "ANGLE_MAX",
             "BATT_LOW_VOLT", "BATT_CRT_VOLT", "FRAME_CLASS", "FRAME_TYPE", "SERVO1_FUNCTION", "SERVO2_FUNCTION",
             "SERVO3_FUNCTION", "SERVO4_FUNCTION", "INS_GYRO_FILTER", "ATC_RAT_RLL_P"]
    values = [1000, 2000, 0.15, 0.95, 0.65, 0.42, 3000, 14.0, 13.2, 1, 1, 33, 34, 35, 36, 20, 0.135]
    times = list(np.full(len(names), 0.1))
    if fast_rate is not None:
        rate_hz, before, after, change_s = fast_rate
        frames["RATE"] = _fast_rate(rate_hz, before, after, change_s, rng)
        for axis in ("RLL", "PIT", "YAW"):
            names += [f"ATC_RAT_{axis}_P", f"ATC_RAT_{axis}_P"] if axis != "RLL" else [f"ATC_RAT_{axis}_P"]
            values += [0.135, 0.2] if axis != "RLL" else [0.2]
            times += [0.1, change_s] if axis != "RLL" else [change_s]
    frames["PARM"] = pd.DataFrame({"TimeUS": _us(times), "Name": names, "Value": _f32(values),
                                   "Default": _f32([0.135 if n.startswith("ATC_RAT_") else v
                                                    for n, v in zip(names, values)])})
    return frames


def second_order(target: np.ndarray, rate_hz: float, wn_hz: float, zeta: float) -> np.ndarray:
    """``target`` through ``wn^2 / (s^2 + 2 zeta wn s + wn^2)``, exactly discretised (zero-order hold)."""
    from scipy import signal

    wn = 2 * np.pi * wn_hz
    sys = signal.cont2discrete(([wn * wn], [1.0, 2 * zeta * wn, wn * wn]), 1.0 / rate_hz, method="zoh")
    return signal.lfilter(np.ravel(sys[0]), sys[1], target)


def _fast_rate(rate_hz, before, after, change_s, rng) -> pd.DataFrame:
    t = np.arange(0.0, 125.0, 1.0 / rate_hz) + 0.001
    cols = {"TimeUS": _us(t)}
    airborne = (t >= LIFT_S + 5) & (t < LAND_S - 5)
    for key in ("R", "P", "Y"):
        # pilot-like target: held steps of random size every 0.3-0.9 s while flying
        edges = np.cumsum(rng.uniform(0.3, 0.9, 400))
        levels = rng.uniform(-60, 60, edges.size)
        target = np.where(airborne, levels[np.minimum(np.searchsorted(edges, t), edges.size - 1)], 0.0)
        gyro = np.where(t < change_s, second_order(target, rate_hz, *before), second_order(target, rate_hz, *after))
        cols[f"{key}Des"] = _f32(target)
        cols[key] = _f32(gyro + rng.normal(0, 0.5, t.size))
        cols[f"{key}Out"] = _f32(target / 400)
    zeros = _f32(np.zeros(t.size))
    cols.update({"ADes": zeros, "A": zeros, "AOut": zeros, "AOutSlew": zeros})
    order = ["TimeUS", "RDes", "R", "ROut", "PDes", "P", "POut", "YDes", "Y", "YOut", "ADes", "A", "AOut", "AOutSlew"]
    return pd.DataFrame({k: cols[k] for k in order})




EVIL_MSG = "<script>alert('msg')</script>"
EVIL_PARAM = "ATC_<script>"  # 12 chars: fits PARM.Name (char[16]) and lands in the gains table
EVIL_FILE = "evil<b>x&.bin"  # no "/" in a file name


def _f32(a) -> np.ndarray:
    return np.asarray(a, dtype=np.float32)


def _us(times) -> np.ndarray:
    return (np.asarray(times, dtype=np.float64) * 1e6).astype(np.uint64)


def simulated_frames(*, duration_s: float = 130.0, rate_hz: float = 10.0, position: bool = True,
                     pairs: bool = True, evil: bool = False, seed: int = 0) -> dict[str, pd.DataFrame]:
    """A quad that arms at 10 s, climbs to 10 m, flies a pattern, lands at 116 s, disarms at 120 s."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration_s, 1.0 / rate_hz) + 0.05
    us = _us(t)
    knots_t = [0, 12, 30, 100, 116, max(duration_s, 117)]
    knots_z = [0, 0, 10, 10, 0, 0]
    z_des = np.interp(t, knots_t, knots_z)
    z_act = np.interp(t - 0.8, knots_t, knots_z) + rng.normal(0, 0.05, t.size)
    cruise = (t > 30) & (t < 100)
    n_des = np.where(cruise, 5 * np.sin((t - 30) / 10), 0.0)
    e_des = np.where(cruise, 3 * np.cos((t - 30) / 15) - 3, 0.0)
    roll_des = np.where(cruise, np.where((t % 20) < 10, 5.0, -5.0), 0.0)
    roll = np.interp(t - 0.15, t, roll_des) + rng.normal(0, 0.3, t.size)
    pitch_des = np.where(cruise, -3 * np.cos(t / 4), 0.0)
    yaw_des = np.mod(90 + 20 * np.sin(t / 20), 360)
    out: dict[str, pd.DataFrame] = {}
    zeros = _f32(np.zeros(t.size))
    if pairs:
        out["ATT"] = pd.DataFrame({"TimeUS": us, "DesRoll": _f32(roll_des), "Roll": _f32(roll),
                                   "DesPitch": _f32(pitch_des), "Pitch": _f32(pitch_des + rng.normal(0, 0.3, t.size)),
                                   "DesYaw": _f32(yaw_des), "Yaw": _f32(np.mod(yaw_des + rng.normal(0, 1, t.size), 360)),
                                   "AEKF": np.zeros(t.size, np.uint8)})
        airborne = (t >= 12.0) & (t < 116.0)  # motors at hover throttle while flying, idle on the ground
        thr = _f32(np.where(airborne, 0.45, 0.0))
        out["CTUN"] = pd.DataFrame({"TimeUS": us, "ThI": thr, "ABst": zeros, "ThO": thr, "ThH": zeros + 0.45,
                                    "DAlt": _f32(z_des), "Alt": _f32(z_act), "BAlt": np.round(z_act, 2), "DSAlt": zeros,
                                    "SAlt": zeros, "TAlt": zeros, "DCRt": np.zeros(t.size, np.int16),
                                    "CRt": np.zeros(t.size, np.int16)})
    if pairs and position:
        for axis, des, act in (("N", n_des, n_des + rng.normal(0, 0.1, t.size)),
                               ("E", e_des, e_des + rng.normal(0, 0.1, t.size)), ("D", -z_des, -z_act)):
            out[f"PSC{axis}"] = pd.DataFrame({"TimeUS": us, f"DP{axis}": zeros, f"TP{axis}": _f32(des),
                                              f"P{axis}": _f32(act), f"DV{axis}": zeros, f"TV{axis}": zeros,
                                              f"V{axis}": zeros, f"DA{axis}": zeros, f"TA{axis}": zeros,
                                              f"A{axis}": zeros})
    out["MODE"] = pd.DataFrame({"TimeUS": _us([1.0, 8.0, 30.0, 100.0]), "Mode": np.array([0, 5, 3, 9], np.int8),
                                "ModeNum": np.array([0, 5, 3, 9], np.uint8), "Rsn": np.array([0, 1, 1, 1], np.uint8)})
    out["EV"] = pd.DataFrame({"TimeUS": _us([10.0, 12.0, 116.0, 120.0]), "Id": np.array([10, 28, 18, 11], np.uint8)})
    out["ARM"] = pd.DataFrame({"TimeUS": _us([10.0, 120.0]), "ArmState": np.array([1, 0], np.uint8),
                               "ArmChecks": np.zeros(2, np.uint32), "Forced": np.zeros(2, np.uint8),
                               "Method": np.zeros(2, np.uint8)})
    texts = ["ArduCopter V4.5.1 (abcdef12)", "Frame: QUAD/X", "EKF3 IMU0 is using GPS"] + ([EVIL_MSG] if evil else [])
    out["MSG"] = pd.DataFrame({"TimeUS": _us(np.linspace(0.2, 60, len(texts))), "Message": texts})
    names = ["ATC_RAT_RLL_P", "ATC_ANG_RLL_P", "PSC_POSXY_P", "MOT_SPIN_MIN", "INS_GYRO_FILTER", "SYSID_THISMAV"]
    names += [EVIL_PARAM] if evil else []
    values = _f32([0.135, 4.5, 1.0, 0.15, 20.0, 1.0, 1.0][: len(names)])
    out["PARM"] = pd.DataFrame({"TimeUS": _us(np.full(len(names), 0.1)), "Name": names, "Value": values,
                                "Default": values})
    return out


def write_synthetic_flight(path, *, error_deg: float = 0.5, seed: int = 0, gain: float = 0.135,
                           firmware: str = "ArduCopter V4.5.7 (2a3dc4b7)", duration_s: float = 40.0,
                           rate_hz: float = 25.0) -> Path:
    """A small DataFlash log of one armed flight whose attitude tracking error is known.

    Actual roll/pitch/yaw = desired + N(0, error_deg) + error_deg / 2 (seeded), so the mean
    tracking error of every attitude axis grows with ``error_deg``; ``gain`` is logged as
    ATC_RAT_RLL_P / ATC_RAT_PIT_P (the "gain set")."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration_s + 20.0, 1.0 / rate_hz)
    us = (t * 1e6).astype(np.uint64)
    arm, lift, land, disarm = 5.0, 7.0, duration_s + 10.0, duration_s + 12.0
    alt = np.interp(t, [0, lift, lift + 8, land - 8, land, t[-1]], [0, 0, 5, 5, 0, 0])
    des = {a: 5 * np.sin(2 * np.pi * t / p + rng.uniform(0, 6)) for a, p in (("roll", 7.0), ("pitch", 9.0),
                                                                             ("yaw", 13.0))}
    act = {a: des[a] + rng.normal(0, error_deg, t.size) + error_deg * 0.5 for a in des}
    n = t.size
    zero = np.zeros(n, dtype=np.float32)

    def f32(x):
        return np.asarray(x, dtype=np.float32)

    def stamps(times):
        return np.array([int(v * 1e6) for v in times], dtype=np.uint64)

    names = ["ATC_RAT_RLL_P", "ATC_RAT_PIT_P", "ATC_ANG_RLL_P", "PSC_POSXY_P", "FRAME_CLASS"]
    values = f32([gain, gain, 4.5, 1.0, 1.0])
    frames = {
        "ATT": pd.DataFrame({"TimeUS": us, "DesRoll": f32(des["roll"]), "Roll": f32(act["roll"]),
                             "DesPitch": f32(des["pitch"]), "Pitch": f32(act["pitch"]),
                             "DesYaw": f32(des["yaw"] + 90), "Yaw": f32(act["yaw"] + 90),
                             "AEKF": np.zeros(n, np.uint8)}),
        "CTUN": pd.DataFrame({"TimeUS": us, "ThI": zero, "ABst": zero, "ThO": zero + 0.4, "ThH": zero + 0.4,
                              "DAlt": f32(alt), "Alt": f32(alt + rng.normal(0, 0.05, n) * (alt > 0)),
                              "BAlt": f32(alt), "DSAlt": zero, "SAlt": zero, "TAlt": zero,
                              "DCRt": np.zeros(n, np.int16), "CRt": np.zeros(n, np.int16)}),
        "ARM": pd.DataFrame({"TimeUS": stamps([arm, disarm]), "ArmState": np.array([1, 0], np.uint8),
                             "ArmChecks": np.zeros(2, np.uint32), "Forced": np.zeros(2, np.uint8),
                             "Method": np.array([1, 13], np.uint8)}),
        "EV": pd.DataFrame({"TimeUS": stamps([arm, lift, land, disarm]), "Id": np.array([10, 28, 18, 11], np.uint8)}),
        "MODE": pd.DataFrame({"TimeUS": stamps([0.5]), "Mode": np.array([5], np.int8),
                              "ModeNum": np.array([5], np.uint8), "Rsn": np.array([26], np.uint8)}),
        "MSG": pd.DataFrame({"TimeUS": stamps([0.1]), "Message": [firmware]}),
        "PARM": pd.DataFrame({"TimeUS": stamps([0.01] * len(names)), "Name": names, "Value": values,
                              "Default": values}),
    }
    write_dataflash(path, frames)
    return Path(path)


# --------------------------------------------------------------------------- batch results


def metrics_document(n_flights: int = 1, error: float = 0.5) -> dict:
    """A flightlog.metrics/1 document with two phases and two axes per flight."""
    flights = []
    for index in range(1, n_flights + 1):
        phases = []
        for k, name in enumerate(("takeoff", "flight")):
            metrics = [
                {"axis": axis, "quantity": "angle", "unit": "deg", "desired": f"ATT.Des{axis.title()}",
                 "actual": f"ATT.{axis.title()}", "scale": 1.0, "n": 100, "coverage": 1.0, "excluded": 0,
                 "mean_abs_error": error * (j + 1), "std_error": 0.1, "percent_of_mean_actual": float("nan"),
                 "bias": 0.0, "rmse": error, "max_abs_error": 2 * error, "p95_abs_error": 1.5 * error}
                for j, axis in enumerate(("roll", "pitch"))
            ]
            phases.append({"name": name, "start_s": 10.0 * k, "end_s": 10.0 * (k + 1), "source": "auto",
                           "reason": "test", "metrics": metrics})
        flights.append({"index": index, "start_s": 0.0, "end_s": 20.0, "phases": phases})
    return {"schema": "flightlog.metrics/1", "flights": flights, "issues": []}


def result(sha: str, *, runs=("recorded",), path: str | None = None, label: str | None = None,
           n_flights: int = 1) -> LogResult:
    task = LogTask(path=path or f"/logs/{sha}.bin", sha256=sha, tool_version=TOOL, runs=tuple(runs), label=label)
    return LogResult(
        task=task, format="dataflash", size_bytes=1234, vehicle="copter", firmware="ArduCopter V4.5.7 (abc)",
        firmware_version="4.5.7", params={"ATC_RAT_RLL_P": 0.135, "FRAME_CLASS": 1.0}, param_hash="p" * 16,
        gains_hash="g" * 16,
        runs=tuple(RunResult(name, metrics_document(n_flights), gains={"ATC_RAT_RLL_P": 0.135}) for name in runs),
    )


# --------------------------------------------------------------------------- HTML


def figure_count(html: str) -> int:
    """How many figures (inline SVG drawn by the report) ``html`` holds."""
    return html.count('<svg class="fig')


def page_scripts(html: str) -> list[str]:
    """Every ``<script ...>`` opening tag of ``html``, as written."""
    import re

    return re.findall(r"<script\b[^>]*>", html, flags=re.IGNORECASE)


def section(html: str, section_id: str) -> str:
    """The HTML of the report section ``section_id`` (up to the next ``<section``)."""
    start = html.index(f'id="{section_id}"')
    end = html.find("<section", start)
    return html[start:end if end > 0 else len(html)]


# --------------------------------------------------------------------------- text logs and tlogs


def write_text_log(path, bin_path) -> Path:
    """The DataFlash log ``bin_path`` rewritten as a text log (``NAME, v1, v2, ...`` lines after
    their FMT lines, rows in time order, without the unit records), as Mission Planner exports one."""
    import flightlog

    log = flightlog.read(bin_path)
    lines = []
    for name, fmt in sorted(log.formats.items(), key=lambda item: item[1].type_id):
        lines.append(f"FMT, {fmt.type_id}, {fmt.length}, {name}, {fmt.format}, {','.join(fmt.columns)}")
    rows = []
    for name, frame in log.messages.items():
        if name in ("FMT", "UNIT", "MULT", "FMTU") or name not in log.formats:  # no units: values are as shown
            continue
        columns = list(log.formats[name].columns)
        times = frame["time_s"].to_numpy()
        for k, values in enumerate(frame[columns].itertuples(index=False, name=None)):
            text = ", ".join(repr(float(v)) if isinstance(v, (float, np.floating)) else str(v) for v in values)
            rows.append((times[k], len(rows), f"{name}, {text}"))
    rows.sort(key=lambda r: (np.nan_to_num(r[0], nan=-1.0), r[1]))
    Path(path).write_text("\r\n".join(lines + [r[2] for r in rows]) + "\r\n")
    return Path(path)


#: GPS week time (ms) the 3.0-style text logs start at
GPS_WEEK_MS = 345_600_000


def gps_timed_301_records(duration_s: float, arm_s: float, disarm_s: float, state, extra=None) -> list[str]:
    """The records of an ArduCopter 3.0.1-style text log timed by GPS only: GPS at 5 Hz (GPS time
    of week, relative and absolute altitude), EV 10 / 11 at ``arm_s`` / ``disarm_s``, and at 10 Hz
    ATT and CTUN from ``state(t) -> (height m, climb cm/s, throttle out 0..1000)`` (ThrIn = ThrOut),
    followed by ``extra(throttle)``'s lines when given (e.g. MOT records)."""
    lines = []
    for k in range(int(round(duration_s / 0.2))):
        t = k * 0.2
        if abs(t - arm_s) < 1e-9:
            lines.append("EV, 10")
        if abs(t - disarm_s) < 1e-9:
            lines.append("EV, 11")
        h = state(t)[0]
        lines.append(f"GPS, 3, {GPS_WEEK_MS + int(round(t * 1000))}, 9, 1.2, 47.1, 8.5, {h:.2f}, {500 + h:.2f}, 0.1, 0.0")
        for sub in (0.0, 0.1):
            h, climb, thr = state(t + sub)
            lines.append("ATT, 0, 0.5, 0, -0.3, 0, 90")
            lines.append(f"CTUN, {thr:.0f}, 0, {h:.2f}, 0, 0, 0, {climb:.0f}, {thr:.0f}, 0")
            if extra is not None:
                lines.extend(extra(thr))
    return lines


def write_synthetic_tlog(path, *, duration_s: float = 40.0, rate_hz: float = 5.0, seed: int = 0) -> Path:
    """A MAVLink 2 telemetry log of one armed flight (pymavlink's encoder), known truth:
    armed from 5 s to ``duration_s + 12`` s since boot, climbing to 5 m after liftoff at 7 s;
    NAV_CONTROLLER_OUTPUT setpoints followed by ATTITUDE within N(0, 0.5 deg) + 0.25 deg, the
    altitude target by GLOBAL_POSITION_INT within N(0, 0.05 m)."""
    import struct

    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    rng = np.random.default_rng(seed)
    ap = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    epoch_s = 1_700_000_000.0
    arm, lift, land, disarm = 5.0, 7.0, duration_s + 10.0, duration_s + 12.0
    out = bytearray()

    def put(t_s: float, message) -> None:
        out.extend(struct.pack(">Q", int(round((epoch_s + t_s) * 1e6))) + message.pack(ap))

    put(0.1, ap.statustext_encode(6, b"ArduCopter V4.5.7 (2a3dc4b7)"))
    for i, (name, value) in enumerate((("ATC_RAT_RLL_P", 0.135), ("ATC_ANG_RLL_P", 4.5), ("FRAME_CLASS", 1.0))):
        put(0.2 + 0.01 * i, ap.param_value_encode(name.encode(), value, 9, 3, i))
    for t in np.arange(0.5, duration_s + 20.0, 1.0 / rate_hz):
        ms = int(round(t * 1000))
        armed = arm <= t < disarm
        put(t, ap.heartbeat_encode(2, 3, 128 | 1 if armed else 1, 5, 4 if armed else 3, 3))
        alt = float(np.interp(t, [0, lift, lift + 8, land - 8, land, duration_s + 20], [0, 0, 5, 5, 0, 0]))
        alt_actual = alt + (rng.normal(0, 0.05) if alt > 0 else 0.0)
        des = {"roll": 5 * np.sin(2 * np.pi * t / 7), "pitch": 5 * np.sin(2 * np.pi * t / 9),
               "yaw": 90 + 5 * np.sin(2 * np.pi * t / 13)}
        act = {a: v + rng.normal(0, 0.5) + 0.25 for a, v in des.items()}
        put(t, ap.attitude_encode(ms, *np.radians([act["roll"], act["pitch"], act["yaw"]]), 0.0, 0.0, 0.0))
        put(t + 0.001, ap.nav_controller_output_encode(des["roll"], des["pitch"], int(round(des["yaw"])),
                                                       int(round(des["yaw"])), 0, alt - alt_actual, 0.0, 0.0))
        put(t + 0.002, ap.global_position_int_encode(ms, 473977000, 85455000, int((500 + alt_actual) * 1000),
                                                     int(alt_actual * 1000), 0, 0, 0, 9000))
        put(t + 0.003, ap.vfr_hud_encode(0.0, 0.0, 90, 40 if armed else 0, alt_actual, 0.0))
    Path(path).write_bytes(bytes(out))
    return Path(path)
