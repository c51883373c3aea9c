"""Make ``sample_logs/sample_copter.bin``: a short synthetic ArduCopter flight written by our writer.

Regenerate (deterministic: the same bytes every time)::

    cd /work/main && python scripts/make_sample_log.py            # -> sample_logs/sample_copter.bin
    python scripts/make_sample_log.py --output /tmp/x.bin          # anywhere else

The flight (about 120 s, seconds since boot): parameters and banners at boot, LOITER at
start; arm at 10 s (ARM + EV 10), AUTO at 11 s, take-off at 12 s (EV 28 NOT_LANDED), climb to
8 m by 20 s, hover, fly 10 m north and 5 m east (40-70 s), hover, LAND at 90 s, touchdown at
about 105 s (EV 18), disarm at 107 s (ARM + EV 11), log ends at 118 s.

The "actual" states follow the targets through a first-order lag with small seeded,
low-pass-filtered noise, so tracking errors are small but non-zero. Layouts are the
ArduCopter 4.6 ones of :mod:`flightlog.formats.standard_formats` (float ATT). A later replay
module will replace this file with simulated flights.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.signal import lfilter

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from flightlog.formats.dataflash_writer import write_dataflash  # noqa: E402

SEED = 20241213
GRAVITY_MSS = 9.80665
DEFAULT_OUTPUT = REPO / "sample_logs" / "sample_copter.bin"

T_END_S = 118.0
T_ARM_S, T_AUTO_S, T_TAKEOFF_S = 10.0, 11.0, 12.0
T_LAND_MODE_S, T_TOUCHDOWN_S, T_DISARM_S = 90.0, 105.0, 107.0
HOVER_ALT_M = 8.0
MOVE_NORTH_M, MOVE_EAST_M = 10.0, 5.0
YAW_DEG = 90.0
HOVER_THROTTLE = 0.35

FIRMWARE = "ArduCopter V4.5.7 (2a3dc4b7)"


def _smoothstep(t: np.ndarray, t0: float, t1: float) -> np.ndarray:
    """0 before t0, 1 after t1, a minimum-jerk (quintic) ramp in between."""
    x = np.clip((t - t0) / (t1 - t0), 0.0, 1.0)
    return x * x * x * (10.0 - 15.0 * x + 6.0 * x * x)


def reference(t_s: np.ndarray) -> dict[str, np.ndarray]:
    """Target position (m, north/east/up) of the synthetic mission at times ``t_s``."""
    climb = _smoothstep(t_s, T_TAKEOFF_S, 20.0)
    descend = _smoothstep(t_s, T_LAND_MODE_S, 104.0)
    up = HOVER_ALT_M * (climb - descend)
    north = MOVE_NORTH_M * _smoothstep(t_s, 40.0, 70.0)
    east = MOVE_EAST_M * _smoothstep(t_s, 45.0, 70.0)
    return {"north": north, "east": east, "up": up}


def _lag(signal: np.ndarray, dt_s: float, tau_s: float) -> np.ndarray:
    """First-order lag with time constant ``tau_s``, starting at the signal's first value."""
    a = dt_s / (tau_s + dt_s)
    out, _ = lfilter([a], [1.0, a - 1.0], signal, zi=[signal[0] * (1.0 - a)])
    return out


def _noise(rng: np.random.Generator, n: int, scale: float, smooth: float = 0.9) -> np.ndarray:
    """Low-pass-filtered Gaussian noise with standard deviation about ``scale``."""
    white = rng.standard_normal(n) * scale * np.sqrt(1.0 - smooth * smooth)
    out, _ = lfilter([1.0], [1.0, -smooth], white, zi=[0.0])
    return out


def _times_us(rate_hz: float, start_s: float = 1.0, end_s: float = T_END_S, offset_us: int = 0) -> np.ndarray:
    step_us = int(round(1e6 / rate_hz))
    return np.arange(int(start_s * 1e6) + offset_us, int(end_s * 1e6), step_us, dtype=np.uint64)


def _frame(time_us: np.ndarray, columns: dict[str, np.ndarray]) -> pd.DataFrame:
    frame = pd.DataFrame({"TimeUS": time_us, **columns})
    frame["time_s"] = time_us.astype(np.float64) / 1e6
    return frame


def _kinematics(t_s: np.ndarray, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """Target and actual position, velocity, acceleration (NED, m, m/s, m/s²) at ``t_s``."""
    dt = float(t_s[1] - t_s[0])
    ref = reference(t_s)
    out: dict[str, np.ndarray] = {}
    for axis, key, sign in (("N", "north", 1.0), ("E", "east", 1.0), ("D", "up", -1.0)):
        target = sign * ref[key]
        target_vel = np.gradient(target, dt)
        target_acc = np.gradient(target_vel, dt)
        actual = _lag(target, dt, 0.25) + _noise(rng, t_s.size, 0.03, 0.995)
        actual_vel = _lag(target_vel, dt, 0.25) + _noise(rng, t_s.size, 0.02, 0.98)
        actual_acc = _lag(target_acc, dt, 0.25) + _noise(rng, t_s.size, 0.05, 0.9)
        out[f"TP{axis}"], out[f"P{axis}"] = target, actual
        out[f"TV{axis}"], out[f"V{axis}"] = target_vel, actual_vel
        out[f"TA{axis}"], out[f"A{axis}"] = target_acc, actual_acc
    return out


def _airborne(t_s: np.ndarray) -> np.ndarray:
    return (t_s >= T_TAKEOFF_S) & (t_s < T_TOUCHDOWN_S)


def _armed(t_s: np.ndarray) -> np.ndarray:
    return (t_s >= T_ARM_S) & (t_s < T_DISARM_S)


def attitude_frames(rng: np.random.Generator) -> dict[str, pd.DataFrame]:
    """ATT and RATE at 50 Hz: lean angles that produce the target accelerations."""
    time_us = _times_us(50.0, offset_us=1_234)
    t_s = time_us.astype(np.float64) / 1e6
    dt = 0.02
    kin = _kinematics(t_s, rng)
    # NED accelerations -> pitch forward (nose down) for +north, roll right for +east (yaw 90 deg:
    # the nose points east, so east acceleration is "forward").
    yaw = np.radians(YAW_DEG)
    forward = kin["TAN"] * np.cos(yaw) + kin["TAE"] * np.sin(yaw)
    right = -kin["TAN"] * np.sin(yaw) + kin["TAE"] * np.cos(yaw)
    des_pitch = -np.degrees(np.arctan2(forward, GRAVITY_MSS))
    des_roll = np.degrees(np.arctan2(right, GRAVITY_MSS))
    des_yaw = np.full(t_s.size, YAW_DEG)
    air = _airborne(t_s)
    roll = _lag(des_roll, dt, 0.08) + _noise(rng, t_s.size, 0.3, 0.98) * air
    pitch = _lag(des_pitch, dt, 0.08) + _noise(rng, t_s.size, 0.3, 0.98) * air
    yaw_deg = des_yaw + _noise(rng, t_s.size, 0.6, 0.99) * air
    att = _frame(time_us, {
        "DesRoll": des_roll.astype(np.float32), "Roll": roll.astype(np.float32),
        "DesPitch": des_pitch.astype(np.float32), "Pitch": pitch.astype(np.float32),
        "DesYaw": des_yaw.astype(np.float32), "Yaw": np.mod(yaw_deg, 360.0).astype(np.float32),
        "AEKF": np.full(t_s.size, 3, dtype=np.uint8),
    })
    rate_cols: dict[str, np.ndarray] = {}
    for axis, des, act in (("R", des_roll, roll), ("P", des_pitch, pitch), ("Y", des_yaw, yaw_deg)):
        des_rate = np.gradient(des, dt)
        rate_cols[f"{axis}Des"] = des_rate.astype(np.float32)
        rate_cols[axis] = (_lag(np.gradient(act, dt), dt, 0.05)).astype(np.float32)
        rate_cols[f"{axis}Out"] = np.clip(0.02 * (des_rate - rate_cols[axis]), -1, 1).astype(np.float32)
    up_acc_cmss = -kin["TAD"] * 100.0
    rate_cols["ADes"] = up_acc_cmss.astype(np.float32)
    rate_cols["A"] = (-kin["AD"] * 100.0).astype(np.float32)
    throttle = np.where(_armed(t_s), HOVER_THROTTLE * (1.0 + up_acc_cmss / 100.0 / GRAVITY_MSS), 0.0)
    rate_cols["AOut"] = np.clip(throttle, 0.0, 1.0).astype(np.float32)
    rate_cols["AOutSlew"] = np.zeros(t_s.size, dtype=np.float32)
    order = ["RDes", "R", "ROut", "PDes", "P", "POut", "YDes", "Y", "YOut", "ADes", "A", "AOut", "AOutSlew"]
    rate = _frame(time_us + np.uint64(150), {k: rate_cols[k] for k in order})
    return {"ATT": att, "RATE": rate}


def position_frames(rng: np.random.Generator) -> dict[str, pd.DataFrame]:
    """PSCN/PSCE/PSCD (only while the position controller runs), CTUN, RCOU and BAT at 10 Hz."""
    time_us = _times_us(10.0, offset_us=5_678)
    t_s = time_us.astype(np.float64) / 1e6
    kin = _kinematics(t_s, rng)
    frames: dict[str, pd.DataFrame] = {}
    active = _armed(t_s)
    for axis in "NED":
        cols = {
            f"DP{axis}": kin[f"TP{axis}"], f"TP{axis}": kin[f"TP{axis}"], f"P{axis}": kin[f"P{axis}"],
            f"DV{axis}": kin[f"TV{axis}"], f"TV{axis}": kin[f"TV{axis}"] + 0.3 * (kin[f"TP{axis}"] - kin[f"P{axis}"]),
            f"V{axis}": kin[f"V{axis}"], f"DA{axis}": kin[f"TA{axis}"], f"TA{axis}": kin[f"TA{axis}"],
            f"A{axis}": kin[f"A{axis}"],
        }
        frames[f"PSC{axis}"] = _frame(time_us[active] + np.uint64(200 * "NED".index(axis)),
                                      {k: v[active].astype(np.float32) for k, v in cols.items()})
    up, target_up = -kin["PD"], -kin["TPD"]
    climb, target_climb = -kin["VD"], -kin["TVD"]
    armed = _armed(t_s)
    throttle_out = np.where(armed, HOVER_THROTTLE * (1.0 - kin["TAD"] / GRAVITY_MSS), 0.0)
    baro = up + _noise(rng, t_s.size, 0.1, 0.95)
    frames["CTUN"] = _frame(time_us + np.uint64(600), {
        "ThI": np.where(armed, 0.5, 0.0).astype(np.float32),
        "ABst": np.zeros(t_s.size, dtype=np.float32),
        "ThO": throttle_out.astype(np.float32),
        "ThH": np.full(t_s.size, HOVER_THROTTLE, dtype=np.float32),
        "DAlt": np.where(armed, target_up, 0.0).astype(np.float32),
        "Alt": up.astype(np.float32),
        "BAlt": np.round(baro, 2),
        "DSAlt": np.full(t_s.size, np.nan, dtype=np.float32),
        "SAlt": np.maximum(up, 0.0).astype(np.float32),
        "TAlt": np.full(t_s.size, np.nan, dtype=np.float32),
        "DCRt": np.round(np.where(armed, target_climb, 0.0) * 100.0).astype(np.int16),
        "CRt": np.round(climb * 100.0).astype(np.int16),
    })
    pwm = np.where(armed, 1100.0 + 800.0 * throttle_out, 1000.0)
    motors = {f"C{k}": np.round(pwm + _noise(rng, t_s.size, 15.0) * armed).astype(np.uint16) for k in range(1, 5)}
    others = {f"C{k}": np.full(t_s.size, 1500 if k <= 8 else 0, dtype=np.uint16) for k in range(5, 15)}
    frames["RCOU"] = _frame(time_us + np.uint64(700), {**motors, **others})
    current_a = np.where(armed, 2.0 + 30.0 * throttle_out, 0.4)
    used_mah = np.cumsum(current_a * 0.1 / 3.6)
    volt = 16.6 - used_mah / 1000.0 * 0.8 - current_a * 0.012
    frames["BAT"] = _frame(time_us + np.uint64(800), {
        "Inst": np.zeros(t_s.size, dtype=np.uint8),
        "Volt": volt.astype(np.float32),
        "VoltR": (volt + current_a * 0.012).astype(np.float32),
        "Curr": current_a.astype(np.float32),
        "CurrTot": used_mah.astype(np.float32),
        "EnrgTot": np.cumsum(current_a * volt * 0.1 / 3600.0).astype(np.float32),
        "Temp": np.full(t_s.size, 25.0),
        "Res": np.full(t_s.size, 0.02, dtype=np.float32),
        "RemPct": np.clip(np.round(100.0 - used_mah / 50.0), 0, 100).astype(np.uint8),
        "H": np.ones(t_s.size, dtype=np.uint8),
        "SH": np.zeros(t_s.size, dtype=np.uint8),
    })
    return frames


def parameters() -> dict[str, float]:
    """A few hundred ArduCopter parameters with typical values (FRAME_CLASS 1 quad, TYPE 1 X)."""
    p: dict[str, float] = {"FORMAT_VERSION": 120, "SYSID_THISMAV": 1, "SYSID_MYGCS": 255,
                           "FRAME_CLASS": 1, "FRAME_TYPE": 1, "SCHED_LOOP_RATE": 400,
                           "LOG_BITMASK": 176126, "LOG_DISARMED": 0, "ANGLE_MAX": 3000}
    for axis in ("RLL", "PIT"):
        p.update({f"ATC_ANG_{axis}_P": 4.5, f"ATC_RAT_{axis}_P": 0.135, f"ATC_RAT_{axis}_I": 0.135,
                  f"ATC_RAT_{axis}_D": 0.0036, f"ATC_RAT_{axis}_FF": 0.0, f"ATC_RAT_{axis}_IMAX": 0.5,
                  f"ATC_RAT_{axis}_FLTT": 20.0, f"ATC_RAT_{axis}_FLTE": 0.0, f"ATC_RAT_{axis}_FLTD": 20.0,
                  f"ATC_RAT_{axis}_SMAX": 0.0, f"ATC_RAT_{axis}_PDMX": 0.0, f"ATC_RAT_{axis}_D_FF": 0.0,
                  f"ATC_RAT_{axis}_NTF": 0, f"ATC_RAT_{axis}_NEF": 0})
    p.update({"ATC_ANG_YAW_P": 4.5, "ATC_RAT_YAW_P": 0.18, "ATC_RAT_YAW_I": 0.018, "ATC_RAT_YAW_D": 0.0,
              "ATC_RAT_YAW_FF": 0.0, "ATC_RAT_YAW_IMAX": 0.5, "ATC_RAT_YAW_FLTT": 20.0,
              "ATC_RAT_YAW_FLTE": 2.5, "ATC_RAT_YAW_FLTD": 0.0, "ATC_RAT_YAW_SMAX": 0.0,
              "ATC_ACCEL_R_MAX": 110000.0, "ATC_ACCEL_P_MAX": 110000.0, "ATC_ACCEL_Y_MAX": 27000.0,
              "ATC_ANGLE_BOOST": 1, "ATC_ANG_LIM_TC": 1.0, "ATC_INPUT_TC": 0.15, "ATC_RATE_FF_ENAB": 1,
              "ATC_RATE_R_MAX": 0.0, "ATC_RATE_P_MAX": 0.0, "ATC_RATE_Y_MAX": 0.0, "ATC_SLEW_YAW": 6000.0,
              "ATC_THR_MIX_MAN": 0.1, "ATC_THR_MIX_MIN": 0.1, "ATC_THR_MIX_MAX": 0.5, "ATC_THR_G_BOOST": 0.0})
    p.update({"PSC_POSXY_P": 1.0, "PSC_VELXY_P": 2.0, "PSC_VELXY_I": 1.0, "PSC_VELXY_D": 0.5,
              "PSC_VELXY_IMAX": 1000.0, "PSC_VELXY_FLTE": 5.0, "PSC_VELXY_FLTD": 5.0, "PSC_VELXY_FF": 0.0,
              "PSC_POSZ_P": 1.0, "PSC_VELZ_P": 5.0, "PSC_VELZ_I": 0.0, "PSC_VELZ_D": 0.0,
              "PSC_VELZ_IMAX": 1000.0, "PSC_VELZ_FLTE": 5.0, "PSC_VELZ_FF": 0.0, "PSC_ACCZ_P": 0.5,
              "PSC_ACCZ_I": 1.0, "PSC_ACCZ_D": 0.0, "PSC_ACCZ_IMAX": 800.0, "PSC_ACCZ_FF": 0.0,
              "PSC_ACCZ_FLTT": 0.0, "PSC_ACCZ_FLTE": 20.0, "PSC_ACCZ_FLTD": 0.0, "PSC_ACCZ_SMAX": 0.0,
              "PSC_ANGLE_MAX": 0.0, "PSC_JERK_XY": 5.0, "PSC_JERK_Z": 5.0, "PSC_TC_Z": 2.0})
    p.update({"MOT_THST_HOVER": HOVER_THROTTLE, "MOT_HOVER_LEARN": 2, "MOT_THST_EXPO": 0.65,
              "MOT_SPIN_ARM": 0.1, "MOT_SPIN_MIN": 0.15, "MOT_SPIN_MAX": 0.95, "MOT_BAT_VOLT_MAX": 16.8,
              "MOT_BAT_VOLT_MIN": 13.2, "MOT_BAT_CURR_MAX": 0.0, "MOT_PWM_TYPE": 0, "MOT_PWM_MIN": 1000,
              "MOT_PWM_MAX": 2000, "MOT_YAW_HEADROOM": 200, "MOT_SLEW_UP_TIME": 0.0, "MOT_SLEW_DN_TIME": 0.0,
              "MOT_SAFE_TIME": 1.0, "MOT_BOOST_SCALE": 0.0})
    p.update({"WPNAV_SPEED": 500.0, "WPNAV_SPEED_UP": 250.0, "WPNAV_SPEED_DN": 150.0, "WPNAV_ACCEL": 250.0,
              "WPNAV_ACCEL_Z": 100.0, "WPNAV_RADIUS": 200.0, "WPNAV_JERK": 1.0, "LOIT_SPEED": 1250.0,
              "LOIT_ACC_MAX": 500.0, "LOIT_BRK_ACCEL": 250.0, "LOIT_BRK_DELAY": 1.0, "LOIT_BRK_JERK": 500.0,
              "LOIT_ANG_MAX": 0.0, "PILOT_SPEED_UP": 250.0, "PILOT_SPEED_DN": 0.0, "PILOT_ACCEL_Z": 250.0,
              "PILOT_THR_FILT": 0.0, "LAND_SPEED": 50.0, "LAND_SPEED_HIGH": 0.0, "LAND_ALT_LOW": 1000.0,
              "RTL_ALT": 1500.0, "RTL_SPEED": 0.0, "RTL_LOIT_TIME": 5000.0, "DISARM_DELAY": 2,
              "INS_GYRO_FILTER": 20.0, "INS_ACCEL_FILTER": 10.0, "INS_FAST_SAMPLE": 1,
              "EK3_ENABLE": 1, "EK2_ENABLE": 0, "AHRS_EKF_TYPE": 3, "ARMING_CHECK": 1,
              "BATT_MONITOR": 4, "BATT_CAPACITY": 5000.0, "BATT_LOW_VOLT": 14.0, "BATT_CRT_VOLT": 13.2,
              "BATT_FS_LOW_ACT": 2, "BATT_FS_CRT_ACT": 1, "FS_THR_ENABLE": 1, "FS_THR_VALUE": 975,
              "FS_GCS_ENABLE": 0, "FS_EKF_ACTION": 1, "FS_EKF_THRESH": 0.8, "FS_CRASH_CHECK": 1,
              "FLTMODE_CH": 5})
    for k, mode in enumerate((0, 2, 5, 3, 6, 9), start=1):
        p[f"FLTMODE{k}"] = mode
    for ch in range(1, 17):
        p.update({f"RC{ch}_MIN": 1100, f"RC{ch}_MAX": 1900, f"RC{ch}_TRIM": 1000 if ch == 3 else 1500,
                  f"RC{ch}_DZ": 20 if ch <= 4 else 0, f"RC{ch}_REVERSED": 0,
                  f"RC{ch}_OPTION": 0})
        p.update({f"SERVO{ch}_FUNCTION": 32 + ch if ch <= 4 else 0, f"SERVO{ch}_MIN": 1000,
                  f"SERVO{ch}_MAX": 2000, f"SERVO{ch}_TRIM": 1500, f"SERVO{ch}_REVERSED": 0})
    return dict(sorted(p.items()))


def metadata_frames() -> dict[str, pd.DataFrame]:
    """PARM, MSG, VER, MODE, ARM and EV records of the mission timeline."""
    params = parameters()
    n = len(params)
    parm_us = np.uint64(300_000) + np.arange(n, dtype=np.uint64) * np.uint64(40)
    values = np.array(list(params.values()), dtype=np.float32)
    frames = {
        "PARM": _frame(parm_us, {"Name": list(params), "Value": values, "Default": values.copy()}),
        "MSG": _frame(np.array([600_000, 600_100, 600_200, 900_000], dtype=np.uint64), {
            "Message": [FIRMWARE, "ChibiOS: 6a85082c", "CubeOrange 003A0028 31305115 33373339",
                        "Frame: QUAD/X"]}),
        "VER": _frame(np.array([600_050], dtype=np.uint64), {
            "BT": np.array([140], dtype=np.uint8), "BST": np.array([0], dtype=np.uint16),
            "Maj": np.array([4], dtype=np.uint8), "Min": np.array([5], dtype=np.uint8),
            "Pat": np.array([7], dtype=np.uint8), "FWT": np.array([255], dtype=np.uint8),
            "GH": np.array([0x2A3DC4B7], dtype=np.uint32), "FWS": [FIRMWARE],
            "APJ": np.array([140], dtype=np.uint16), "BU": np.array([2], dtype=np.uint8),
            "FV": np.array([0], dtype=np.uint8)}),
    }
    mode_us = np.array([950_000, int(T_ARM_S * 1e6) + 500, int(T_AUTO_S * 1e6), int(T_LAND_MODE_S * 1e6)],
                       dtype=np.uint64)
    mode_num = np.array([5, 5, 3, 9], dtype=np.uint8)
    frames["MODE"] = _frame(mode_us, {"Mode": mode_num.astype(np.int8), "ModeNum": mode_num,
                                      "Rsn": np.array([26, 26, 2, 8], dtype=np.uint8)})
    arm_us = np.array([int(T_ARM_S * 1e6), int(T_DISARM_S * 1e6)], dtype=np.uint64)
    frames["ARM"] = _frame(arm_us, {"ArmState": np.array([1, 0], dtype=np.uint8),
                                    "ArmChecks": np.array([1, 0], dtype=np.uint32),
                                    "Forced": np.array([0, 0], dtype=np.uint8),
                                    "Method": np.array([1, 13], dtype=np.uint8)})
    ev_us = np.array([int(T_ARM_S * 1e6) + 20, int(T_TAKEOFF_S * 1e6), int(T_TOUCHDOWN_S * 1e6),
                      int(T_DISARM_S * 1e6) + 20], dtype=np.uint64)
    frames["EV"] = _frame(ev_us, {"Id": np.array([10, 28, 18, 11], dtype=np.uint8)})
    return frames


def build_frames(seed: int = SEED) -> dict[str, pd.DataFrame]:
    """Every frame of the sample log (deterministic for a given ``seed``)."""
    rng = np.random.default_rng(seed)
    frames = metadata_frames()
    frames.update(attitude_frames(rng))
    frames.update(position_frames(rng))
    return frames


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output", type=Path, default=DEFAULT_OUTPUT, help="where to write the .bin")
    parser.add_argument("--seed", type=int, default=SEED, help="noise seed")
    args = parser.parse_args(argv)
    args.output.parent.mkdir(parents=True, exist_ok=True)
    size = write_dataflash(args.output, build_frames(args.seed))
    print(f"wrote {args.output} ({size} bytes)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
