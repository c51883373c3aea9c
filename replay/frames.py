"""Simulation results as ArduPilot-shaped log frames and a :class:`~flightlog.log.FlightLog`.

Message names, columns and units follow ArduCopter 4.x (the layouts of
``flightlog.formats.standard_formats``), so every metric, figure and the DataFlash writer work
on simulated flights unchanged:

* ATT ``DesRoll, Roll, DesPitch, Pitch, DesYaw, Yaw`` in deg (yaw 0-360), ``AEKF`` = 10 (SIM).
* RATE ``RDes, R, PDes, P, YDes, Y`` in deg/s (body rates: the plant's, before the controller's
  gyro filter -- ArduPilot logs the filtered gyro its rate loop reads; :func:`logs_plant_rates`), ``ROut/POut/YOut`` the
  normalised outputs, ``ADes/A`` vertical acceleration target/measured in cm/s^2 up, ``AOut``
  throttle.
* PSCN / PSCE / PSCD ``DP*, TP*, P*`` m, ``DV*, TV*, V*`` m/s, ``DA*, TA*, A*`` m/s^2, NED
  (``AN/AE`` = acceleration implied by the lean angles, ``AD`` = measured, as ArduPilot logs).
* CTUN ``ThI, ABst, ThO, ThH``; ``DAlt, Alt, BAlt, DSAlt, SAlt, TAlt`` m up; ``DCRt, CRt`` cm/s.
* RCOU ``C1..C14`` PWM us (motors 1..n).
* ``TimeUS`` (uint64 us since boot) and ``time_s`` on every frame.

:func:`mission_frames` adds the records a real log carries around a flight: PARM, MSG
(firmware and frame lines), VER, MODE, ARM, EV (10 ARMED, 28 NOT_LANDED, 18 LAND_COMPLETE,
11 DISARMED).
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np
import pandas as pd

from flightlog.ardupilot import ARM_METHODS, BUILD_VEHICLES
from flightlog.log import FlightLog, ParsedLog, SourceInfo
from flightlog.replay.controllers.base import (
    O_AD_T, O_AN_T, O_OUT_PITCH, O_OUT_ROLL, O_OUT_YAW, O_PITCH_D, O_RATE_P_D,
    O_RATE_R_D, O_ROLL_D, O_THROTTLE, O_VD_T, O_VN_T, O_YAW_D, R_AN, R_PN, R_VN,
)
from flightlog.replay.kernels import lowpass2_step
from flightlog.replay.plant import S_PN, S_ROLL, S_ROLL_RATE, S_VN
from flightlog.replay.simulate import SENSED_SIZE, Reference, SimulationResult
from flightlog.replay.vehicle import AP_FRAME_IDS, GRAVITY_MPS2

def _number_of(table: Mapping[int, str], name: str) -> int:
    """The first number ``table`` (an ArduPilot enum in flightlog.ardupilot) names ``name``."""
    return next(number for number, label in table.items() if label == name)


FIRMWARE_VERSION = (4, 5, 7)
BUILD_COPTER = _number_of(BUILD_VEHICLES, "copter")  # VER.BU
AEKF_SIM = 10  # ATT.AEKF: the active AHRS is the simulator


def logs_plant_rates(log) -> bool:
    """Whether the log's RATE body rates are a plant's rates before any gyro filter: a log this
    simulator wrote (every ATT.AEKF is :data:`AEKF_SIM`). ArduPilot's RATE.R/P/Y are
    ``ahrs.get_gyro()``, the gyro after INS_GYRO_FILTER that its rate loop reads."""
    att = log.messages.get("ATT")
    if att is None or "AEKF" not in att.columns or not len(att):
        return False
    return bool(np.all(att["AEKF"].to_numpy() == AEKF_SIM))
ARM_METHOD_MAVLINK = _number_of(ARM_METHODS, "MAVLINK")
DISARM_METHOD_LANDED = _number_of(ARM_METHODS, "LANDED")
PWM_MIN_US, PWM_MAX_US = 1000, 2000
MOT_SPIN_MAX = 0.95

#: boot-time records (PARM) are stamped here. No record may carry TimeUS < 256: pymavlink reads an
#: FMTU record's TimeUS as its FmtType, and the writer stamps FMTU with the earliest time in the log.
PARM_TIME_S = 0.05
FIRST_RECORD_S = 0.001

#: frame name -> ArduPilot's "Frame:" banner text
#: our frame name -> ArduPilot's "Frame: CLASS/TYPE" banner
FRAME_BANNERS = {"quad-x": "QUAD/X", "quad-plus": "QUAD/PLUS", "quad-h": "QUAD/H", "hexa-x": "HEXA/X",
                 "hexa-plus": "HEXA/PLUS", "octa-x": "OCTA/X", "octa-plus": "OCTA/PLUS", "octaquad-x": "OCTAQUAD/X",
                 "octaquad-plus": "OCTAQUAD/PLUS"}

MESSAGE_ORDER = ("PARM", "MSG", "VER", "MODE", "ARM", "EV", "ATT", "RATE", "PSCN", "PSCE", "PSCD",
                 "CTUN", "RCOU")


@dataclass(frozen=True)
class EventRecord:
    """An EV record to write: seconds since boot and the ArduPilot event id."""

    time_s: float
    id: int


def _time_columns(time_s: np.ndarray) -> dict[str, np.ndarray]:
    time_us = np.rint(np.asarray(time_s, dtype=np.float64) * 1e6).astype(np.uint64)
    return {"TimeUS": time_us, "time_s": time_us.astype(np.float64) / 1e6}


def _wrap360(deg: np.ndarray) -> np.ndarray:
    out = np.mod(deg, 360.0)
    out[out >= 360.0] = 0.0
    return out


def _frame(time_s: np.ndarray, columns: dict[str, np.ndarray], float_cols: Sequence[str] = ()) -> pd.DataFrame:
    data = _time_columns(time_s)
    for name, values in columns.items():
        data[name] = np.asarray(values, dtype=np.float32) if name in float_cols else values
    frame = pd.DataFrame(data)
    return frame[["TimeUS", *columns.keys(), "time_s"]]


def body_rates_array(x: np.ndarray) -> np.ndarray:
    """Body rates (p, q, r) in rad/s for states (n, S_SIZE): the paper's eq. 3, vectorised."""
    phi, theta = x[:, S_ROLL], x[:, S_ROLL + 1]
    dphi, dth, dpsi = x[:, S_ROLL_RATE], x[:, S_ROLL_RATE + 1], x[:, S_ROLL_RATE + 2]
    return np.column_stack([dphi - np.sin(theta) * dpsi,
                            np.cos(phi) * dth + np.cos(theta) * np.sin(phi) * dpsi,
                            -np.sin(phi) * dth + np.cos(theta) * np.cos(phi) * dpsi])


def _reference_rows(reference: Reference | None, result: SimulationResult) -> np.ndarray | None:
    if reference is None:
        return None
    t = result.time_s
    idx = np.clip(np.rint((t - reference.time_s[0]) / reference.dt_s).astype(np.int64), 0, len(reference.time_s) - 1)
    return reference.values[idx]


def state_frames(result: SimulationResult, reference: Reference | None = None, *,
                 position: bool = True, rate_hz: float | None = None,
                 hover_throttle: float | None = None, spin_min: float | None = None) -> dict[str, pd.DataFrame]:
    """ATT, RATE, CTUN, RCOU (and PSCN/PSCE/PSCD when ``position``) from a simulation.

    Parameters
    ----------
    result : SimulationResult
    reference : Reference, optional
        Gives the desired position/velocity/acceleration columns (DP*, TP*, DV*, DA*, DAlt);
        without it the controller's own targets fill them.
    position : bool
        Write PSCN/PSCE/PSCD.
    rate_hz : float, optional
        Thin the records to this rate (default: every record).
    hover_throttle, spin_min : float, optional
        CTUN.ThH and the PWM mapping (default: the vehicle's hover thrust fraction, and its
        minimum rotor speed as a fraction of the maximum).
    """
    vehicle = result.vehicle
    keep = np.arange(len(result.time_s))
    if rate_hz:
        step = max(1, int(round(1.0 / (rate_hz * result.dt_s * result.record_every))))
        keep = keep[::step]
    rec_t = result.time_s[keep]
    # the log shows what the autopilot measured (the estimate, with a sensor model), as real logs do
    x = result.state[keep].copy()
    x[:, :SENSED_SIZE] = result.sensed_state[keep]
    out = result.output[keep]
    acc = result.accel_ned_mps2[keep]
    ref_rows = _reference_rows(reference, result)
    ref = ref_rows[keep] if ref_rows is not None else None
    frames: dict[str, pd.DataFrame] = {}

    roll = np.degrees(x[:, S_ROLL])
    pitch = np.degrees(x[:, S_ROLL + 1])
    yaw = _wrap360(np.degrees(x[:, S_ROLL + 2]))
    frames["ATT"] = _frame(rec_t, {
        "DesRoll": np.degrees(out[:, O_ROLL_D]), "Roll": roll,
        "DesPitch": np.degrees(out[:, O_PITCH_D]), "Pitch": pitch,
        "DesYaw": _wrap360(np.degrees(out[:, O_YAW_D])), "Yaw": yaw,
        "AEKF": np.full(len(rec_t), AEKF_SIM, dtype=np.uint8)},
        float_cols=("DesRoll", "Roll", "DesPitch", "Pitch", "DesYaw", "Yaw"))

    rates_deg = np.degrees(body_rates_array(x))
    des_rates = np.degrees(out[:, O_RATE_P_D:O_RATE_R_D + 1])
    throttle = out[:, O_THROTTLE]
    frames["RATE"] = _frame(rec_t, {
        "RDes": des_rates[:, 0], "R": rates_deg[:, 0], "ROut": out[:, O_OUT_ROLL],
        "PDes": des_rates[:, 1], "P": rates_deg[:, 1], "POut": out[:, O_OUT_PITCH],
        "YDes": des_rates[:, 2], "Y": rates_deg[:, 2], "YOut": out[:, O_OUT_YAW],
        "ADes": -out[:, O_AD_T] * 100.0, "A": -acc[:, 2] * 100.0, "AOut": throttle, "AOutSlew": throttle},
        float_cols=("RDes", "R", "ROut", "PDes", "P", "POut", "YDes", "Y", "YOut", "ADes", "A", "AOut", "AOutSlew"))

    pos = x[:, S_PN:S_PN + 3]
    vel = x[:, S_VN:S_VN + 3]
    if ref is not None:
        des_pos = ref[:, R_PN:R_PN + 3]
        des_vel = ref[:, R_VN:R_VN + 3]
        des_acc = ref[:, R_AN:R_AN + 3]
    else:
        des_pos = pos.copy()
        des_vel = out[:, O_VN_T:O_VD_T + 1]
        des_acc = out[:, O_AN_T:O_AD_T + 1]
    if position:
        tgt_vel = out[:, O_VN_T:O_VD_T + 1]
        tgt_acc = out[:, O_AN_T:O_AD_T + 1]
        # AN/AE: the acceleration the current lean angles imply (as ArduPilot logs them)
        psi = x[:, S_ROLL + 2]
        a_fwd = -np.tan(x[:, S_ROLL + 1]) * GRAVITY_MPS2
        a_right = np.tan(x[:, S_ROLL]) * GRAVITY_MPS2 / np.cos(x[:, S_ROLL + 1])
        lean = np.column_stack([a_fwd * np.cos(psi) - a_right * np.sin(psi),
                                a_fwd * np.sin(psi) + a_right * np.cos(psi), acc[:, 2]])
        for axis, name in enumerate(("N", "E", "D")):
            frames[f"PSC{name}"] = _frame(rec_t, {
                f"DP{name}": des_pos[:, axis], f"TP{name}": des_pos[:, axis], f"P{name}": pos[:, axis],
                f"DV{name}": des_vel[:, axis], f"TV{name}": tgt_vel[:, axis], f"V{name}": vel[:, axis],
                f"DA{name}": des_acc[:, axis], f"TA{name}": tgt_acc[:, axis], f"A{name}": lean[:, axis]},
                float_cols=tuple(f"{p}{name}" for p in ("DP", "TP", "P", "DV", "TV", "V", "DA", "TA", "A")))

    tilt = np.cos(x[:, S_ROLL]) * np.cos(x[:, S_ROLL + 1])
    boost = np.where(tilt > 0.5, 1.0 / np.maximum(tilt, 0.5), 2.0)
    alt = -pos[:, 2]
    des_alt = -des_pos[:, 2]
    thr_hover = vehicle.hover_throttle if hover_throttle is None else hover_throttle
    frames["CTUN"] = _frame(rec_t, {
        "ThI": throttle / boost, "ABst": boost, "ThO": throttle, "ThH": np.full(len(rec_t), thr_hover),
        "DAlt": des_alt, "Alt": alt, "BAlt": alt, "DSAlt": des_alt, "SAlt": alt, "TAlt": np.zeros(len(rec_t)),
        "DCRt": np.clip(np.rint(-des_vel[:, 2] * 100.0), -32768, 32767).astype(np.int16),
        "CRt": np.clip(np.rint(-vel[:, 2] * 100.0), -32768, 32767).astype(np.int16)},
        float_cols=("ThI", "ABst", "ThO", "ThH", "DAlt", "Alt", "DSAlt", "SAlt", "TAlt"))

    spin = vehicle.rotor_speed_min_rad_s / vehicle.rotor_speed_max_rad_s if spin_min is None else spin_min
    w = result.rotor_cmd_rad_s[keep]
    frac = np.clip((w / vehicle.rotor_speed_max_rad_s) ** 2, 0.0, 1.0)
    armed = result.armed[keep]
    pwm = PWM_MIN_US + (PWM_MAX_US - PWM_MIN_US) * (spin + (MOT_SPIN_MAX - spin) * frac)
    pwm = np.where(armed[:, None], pwm, PWM_MIN_US)
    rcou = {f"C{i + 1}": np.zeros(len(rec_t), dtype=np.uint16) for i in range(14)}
    for i in range(vehicle.n_motors):
        rcou[f"C{i + 1}"] = np.rint(pwm[:, i]).astype(np.uint16)
    frames["RCOU"] = _frame(rec_t, rcou)
    return frames


def mission_frames(*, params: Mapping[str, float], modes: Sequence, events: Sequence[EventRecord],
                   arm_s: float | None, disarm_s: float | None, texts: Sequence[tuple[float, str]],
                   firmware_string: str, git_hash: int = 0) -> dict[str, pd.DataFrame]:
    """PARM, MSG, VER, MODE, ARM and EV frames (``modes`` items have time_s, number, reason)."""
    frames: dict[str, pd.DataFrame] = {}
    names = sorted(params)
    t_parm = np.full(len(names), PARM_TIME_S)
    frames["PARM"] = _frame(t_parm, {
        "Name": np.array(names, dtype=object),
        "Value": np.array([params[n] for n in names], dtype=np.float32),
        "Default": np.array([params[n] for n in names], dtype=np.float32)})
    frames["MSG"] = _frame(np.array([t for t, _ in texts]), {"Message": np.array([m for _, m in texts], dtype=object)})
    major, minor, patch = FIRMWARE_VERSION
    frames["VER"] = _frame(np.array([texts[0][0] if texts else 0.0]), {
        "BT": np.array([0], dtype=np.uint8), "BST": np.array([0], dtype=np.uint16),
        "Maj": np.array([major], dtype=np.uint8), "Min": np.array([minor], dtype=np.uint8),
        "Pat": np.array([patch], dtype=np.uint8), "FWT": np.array([255], dtype=np.uint8),
        "GH": np.array([git_hash], dtype=np.uint32), "FWS": np.array([firmware_string], dtype=object),
        "APJ": np.array([0], dtype=np.uint16), "BU": np.array([BUILD_COPTER], dtype=np.uint8),
        "FV": np.array([0], dtype=np.uint8)})
    frames["MODE"] = _frame(np.array([m.time_s for m in modes]), {
        "Mode": np.array([m.number for m in modes], dtype=np.int8),
        "ModeNum": np.array([m.number for m in modes], dtype=np.uint8),
        "Rsn": np.array([m.reason for m in modes], dtype=np.uint8)})
    arm_rows = []
    if arm_s is not None:
        arm_rows.append((arm_s, 1, ARM_METHOD_MAVLINK))
    if disarm_s is not None:
        arm_rows.append((disarm_s, 0, DISARM_METHOD_LANDED))
    frames["ARM"] = _frame(np.array([r[0] for r in arm_rows]), {
        "ArmState": np.array([r[1] for r in arm_rows], dtype=np.uint8),
        "ArmChecks": np.full(len(arm_rows), 1, dtype=np.uint32),
        "Forced": np.zeros(len(arm_rows), dtype=np.uint8),
        "Method": np.array([r[2] for r in arm_rows], dtype=np.uint8)})
    ordered = sorted(events, key=lambda e: e.time_s)
    frames["EV"] = _frame(np.array([e.time_s for e in ordered]), {"Id": np.array([e.id for e in ordered], dtype=np.uint8)})
    return frames


def vehicle_params_as_parm(result: SimulationResult, cascade_params: Mapping[str, float]) -> dict[str, float]:
    """ArduPilot parameters describing the simulated vehicle (frame, motors, loop rate) plus gains."""
    vehicle = result.vehicle
    fclass, ftype = AP_FRAME_IDS[vehicle.frame]
    params = dict(cascade_params)
    params.update({
        "FRAME_CLASS": float(fclass), "FRAME_TYPE": float(ftype),
        "MOT_SPIN_MIN": vehicle.rotor_speed_min_rad_s / vehicle.rotor_speed_max_rad_s,
        "MOT_SPIN_MAX": MOT_SPIN_MAX, "MOT_SPIN_ARM": 0.5 * vehicle.rotor_speed_min_rad_s / vehicle.rotor_speed_max_rad_s,
        "MOT_THST_EXPO": 0.0, "MOT_PWM_MIN": float(PWM_MIN_US), "MOT_PWM_MAX": float(PWM_MAX_US),
        "SCHED_LOOP_RATE": float(round(1.0 / result.dt_s)), "LOG_DISARMED": 1.0,
        "AHRS_EKF_TYPE": 10.0,
    })
    return params


def flight_log(frames: Mapping[str, pd.DataFrame], *, label: str) -> FlightLog:
    """A :class:`FlightLog` over in-memory frames, assembled as a read log would be.

    ``label`` names the run (shown as the source path); its sha256 is that of the label.
    """
    from flightlog.assemble import assemble
    from flightlog.formats.standard_formats import STANDARD_FORMATS

    formats = {name: STANDARD_FORMATS[name] for name in frames if name in STANDARD_FORMATS}
    ordered = {name: frames[name] for name in MESSAGE_ORDER if name in frames}
    ordered.update({name: f for name, f in frames.items() if name not in ordered})
    parsed = ParsedLog(messages=ordered, formats=formats, issues=[], format="dataflash")
    return assemble(parsed, virtual_source(label))


def virtual_source(label: str) -> SourceInfo:
    """A SourceInfo for frames that live in memory (``label`` shown as the path).

    Its ``sha256`` is that of the label: there is no file to hash, and SourceInfo computes the
    checksum lazily from its path, so the cached value is set here.
    """
    source = SourceInfo(path=label, format="simulated", size_bytes=0)
    source.__dict__["sha256"] = hashlib.sha256(label.encode("utf-8")).hexdigest()
    return source


def finite_or_none(value: float) -> float | None:
    return value if value is not None and math.isfinite(value) else None


#: the AHRS an ArduPilot-style log names in ATT.AEKF (3: EKF3), so the replay treats it as a real log
AEKF_EKF3 = 3
#: the messages a simulated log records at the logging rate (thinned by :func:`ardupilot_style_frames`)
STATE_MESSAGES = ("ATT", "RATE", "CTUN", "RCOU", "PSCN", "PSCE", "PSCD")


def ardupilot_style_frames(frames: dict[str, pd.DataFrame], log_rate_hz: float) -> dict[str, pd.DataFrame]:
    """A simulated log recorded at every simulation step, logged as ArduPilot logs: RATE's body
    rates are the gyro after INS_GYRO_FILTER's two-pole low-pass (the signal the rate loop read,
    :func:`~flightlog.replay.kernels.lowpass2_step` at the log's INS_GYRO_FILTER, at the recording's
    rate), the state messages thinned to ``log_rate_hz``, and ATT.AEKF an EKF's (so the replay
    cannot tell the log from a real one). Known truth for the replay of real logs."""
    out = dict(frames)
    parm = out["PARM"]
    cutoff = float(parm.loc[parm["Name"] == "INS_GYRO_FILTER", "Value"].iloc[0])
    rate = out["RATE"].copy()
    dt = float(np.median(np.diff(rate["TimeUS"].to_numpy()))) * 1e-6
    for col in ("R", "P", "Y"):
        mem = np.zeros(2)
        rate[col] = [lowpass2_step(mem, 0, float(v), cutoff, dt, k == 0) for k, v in enumerate(rate[col].to_numpy())]
    out["RATE"] = rate
    step = max(1, int(round(1.0 / (log_rate_hz * dt))))
    for name in STATE_MESSAGES:
        if name in out:
            out[name] = out[name].iloc[::step].reset_index(drop=True)
    out["ATT"] = out["ATT"].assign(AEKF=np.uint8(AEKF_EKF3))
    return out
