"""Traits of public logs the project had never seen (ArduPilot's LogAnalyzer examples), each on a
small synthetic log that carries it: a traditional helicopter must be named as one and not be
replayed as a multirotor."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import flightlog
from flightlog.ardupilot import heli_evidence as param_evidence
from flightlog.ardupilot import log_heli_evidence
from flightlog.evaluation.phases import segment_log
from flightlog.formats.dataflash_writer import write_dataflash
from helpers import gps_timed_301_records, quad_frames

REPO = Path(__file__).resolve().parents[1]


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "flightlog", *args], capture_output=True, text=True,
                          cwd=REPO, timeout=300)


def _with_params(frames: dict[str, pd.DataFrame], extra: dict[str, float]) -> dict[str, pd.DataFrame]:
    parm = frames["PARM"]
    rows = pd.DataFrame({"TimeUS": np.full(len(extra), parm["TimeUS"].iloc[0], dtype=parm["TimeUS"].dtype),
                         "Name": list(extra), "Value": np.asarray(list(extra.values()), dtype=np.float32),
                         "Default": np.asarray(list(extra.values()), dtype=np.float32)})
    return {**frames, "PARM": pd.concat([parm, rows], ignore_index=True)}


@pytest.fixture(scope="module")
def heli_log(tmp_path_factory) -> Path:
    """The synthetic quad story with a 3.0-era helicopter's swashplate and collective parameters."""
    path = tmp_path_factory.mktemp("heli") / "heli.bin"
    write_dataflash(path, _with_params(quad_frames(), {"H_SWASH_TYPE": 0.0, "H_COL_MIN": 1364.0,
                                                       "H_COL_MAX": 1678.0}))
    return path


@pytest.fixture(scope="module")
def quad_log(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("quad") / "quad.bin"
    write_dataflash(path, quad_frames())
    return path


def test_heli_evidence_from_params_build_and_heartbeat():
    assert param_evidence({}) is None
    assert param_evidence({"FRAME_CLASS": 1.0, "RATE_RLL_P": 0.1}) is None
    assert param_evidence({"FRAME_CLASS": 6.0}) == "FRAME_CLASS 6 (helicopter)"
    assert param_evidence({"FRAME_CLASS": 13.0}) == "FRAME_CLASS 13 (helicopter quad)"
    assert param_evidence({"H_RSC_MODE": 2.0}) == "helicopter parameters H_RSC_MODE"
    assert param_evidence({}, build=13).startswith("VER.BU 13")
    assert param_evidence({}, mav_type=4).startswith("HEARTBEAT type 4")
    assert param_evidence({}, build=2, mav_type=2) is None


def test_heli_log_is_named_and_its_scope_stated(heli_log, quad_log):
    log = flightlog.read(heli_log)
    assert log_heli_evidence(log) == "helicopter parameters H_SWASH_TYPE, H_COL_MIN, H_COL_MAX"
    notes = segment_log(log).notes
    assert any(n.startswith("traditional helicopter (") and "multirotor results do not apply" in n for n in notes)
    assert log_heli_evidence(flightlog.read(quad_log)) is None
    assert not any("helicopter" in n for n in segment_log(flightlog.read(quad_log)).notes)


def test_cli_info_says_heli_and_replay_refuses_in_one_line(heli_log, quad_log):
    info = _cli("info", str(heli_log))
    assert info.returncode == 0
    vehicle = next(line for line in info.stdout.splitlines() if line.startswith("vehicle"))
    assert "a traditional helicopter (helicopter parameters H_SWASH_TYPE" in vehicle
    assert "do not apply" in vehicle
    assert _cli("info", str(quad_log)).stdout.splitlines()[2].split() == ["vehicle", "copter"]
    replay = _cli("replay", str(heli_log))
    assert replay.returncode == 1
    assert replay.stdout == ""
    err = replay.stderr.strip().splitlines()
    assert len(err) == 1 and "traditional helicopter" in err[0] and "not replayed" in err[0]
    assert "Traceback" not in replay.stderr


# --------------------------------------------------------------------------- a log without any time


def _untimed_301_log(path: Path) -> Path:
    """An ArduCopter 3.0.1-style text log without a GPS fix (underpowered.log): no TimeMS, no GPS
    record, so nothing carries a time; it arms (EV 10), climbs to 5 m and lands, then disarms (EV 11)."""
    lines = ["ArduCopter V3.0.1", "Free RAM: 1500", "APM 2",
             "FMT, 128, 89, FMT, BBnNZ, Type,Length,Name,Format,Columns",
             "FMT, 1, 17, ATT, ccccCC, RollIn,Roll,PitchIn,Pitch,YawIn,Yaw",
             "FMT, 4, 21, CTUN, hcefchhhh, ThrIn,SonAlt,BarAlt,WPAlt,NavThr,AngBst,CRate,ThrOut,DCRate",
             "FMT, 10, 4, EV, B, Id",
             "FMT, 11, 5, MODE, Mh, Mode,ThrCrs",
             "MODE, STABILIZE, 0", "EV, 10"]
    for k in range(600):
        alt = 5.0 * min(1.0, max(0.0, (k - 100) / 100.0, 0.0)) * (1.0 if k < 400 else max(0.0, (500 - k) / 100.0))
        thr = 700 if 100 <= k < 500 else 0
        lines += ["ATT, 0, 0.5, 0, -0.3, 0, 90", f"CTUN, {thr}, 0, {alt:.2f}, 0, 0, 0, 0, {thr}, 0"]
    lines.append("EV, 11")
    path.write_text("\r\n".join(lines) + "\r\n")
    return path


def test_untimed_log_says_why_no_flight_is_found(tmp_path):
    """No record carries a time: arming and flights cannot be placed. The tool says so instead of
    'empty log' (metrics) and 'no arming records' (info), which were both untrue."""
    path = _untimed_301_log(tmp_path / "untimed.log")
    log = flightlog.read(path)
    assert len(log.arming) == 2 and not np.isfinite(log.time_range_s[0])
    (note,) = segment_log(log).notes
    assert note.startswith("no time base") and "1 arm record" in note
    info = _cli("info", str(path))
    assert info.returncode == 0, info.stderr
    assert "none placed: 1 arm record(s), but no record carries a time" in info.stdout
    assert "none (no time base: flights cannot be found)" in info.stdout
    assert "no arming records" not in info.stdout
    metrics = _cli("metrics", str(path))
    assert metrics.returncode == 0, metrics.stderr
    assert "no time base" in metrics.stdout and "empty log" not in metrics.stdout
    replay = _cli("replay", str(path))
    assert replay.returncode != 0 and "Traceback" not in replay.stderr
    assert "no record carries a time" in replay.stderr and "ground test" in replay.stderr
    assert len(replay.stderr.strip().splitlines()) == 1


# --------------------------------------------------------------------------- 3.0 logs without RCOU


def _timed_301_log(path: Path, mot_columns: int = 4, mot_rows: bool = False) -> Path:
    """An ArduCopter 3.0.1-style text log timed by GPS (5 Hz), CTUN/ATT at 10 Hz, with the MOT
    format of a build for ``mot_columns`` motors; MOT records (PWM) only with ``mot_rows`` (a 3.0
    LOG_BITMASK without MOTORS, as underpowered.log and robert_lefebvre_octo_PM.log, logs none).
    Armed at 10 s, liftoff at 20 s to 6 m by 40 s; from 60 s the throttle output is at THR_MAX
    (1000) and the vehicle still sinks at 0.5 m/s (underpowered.log's end); touchdown 72 s, disarm 80 s."""
    mots = ",".join(f"Mot{n}" for n in range(1, mot_columns + 1))
    lines = ["ArduCopter V3.0.1", "Free RAM: 1500", "APM 2",
             "FMT, 128, 89, FMT, BBnNZ, Type,Length,Name,Format,Columns",
             "FMT, 129, 23, PARM, Nf, Name,Value",
             "FMT, 130, 39, GPS, BIBcLLeeEe, Status,Time,NSats,HDop,Lat,Lng,RelAlt,Alt,Spd,GCrs",
             "FMT, 1, 17, ATT, ccccCC, RollIn,Roll,PitchIn,Pitch,YawIn,Yaw",
             "FMT, 4, 21, CTUN, hcefchhhh, ThrIn,SonAlt,BarAlt,WPAlt,NavThr,AngBst,CRate,ThrOut,DCRate",
             f"FMT, 11, {3 + 2 * mot_columns}, MOT, {'h' * mot_columns}, {mots}",
             "FMT, 10, 4, EV, B, Id",
             "FMT, 12, 5, MODE, Mh, Mode,ThrCrs",
             "PARM, THR_MAX, 1000.000000", "PARM, TRIM_THROTTLE, 780.000000", "PARM, RC3_MIN, 1100.000000",
             "PARM, RC3_MAX, 1900.000000", "PARM, FRAME, 1.000000", "MODE, STABILIZE, 0"]
    def state(t: float) -> tuple[float, float, float]:
        """(height m, climb cm/s, throttle out 0..1000)"""
        if t < 20.0:
            return 0.0, 0.0, 0.0 if t < 10.0 else 100.0
        if t < 40.0:
            return 0.3 * (t - 20.0), 30.0, 800.0
        if t < 60.0:
            return 6.0, 0.0, 780.0
        if t < 72.0:
            return 6.0 - 0.5 * (t - 60.0), -50.0, 1000.0
        return 0.0, 0.0, 100.0 if t < 80.0 else 0.0

    def mot(thr: float) -> list[str]:
        pwm = 1100 + int(round(0.8 * thr))
        return ["MOT, " + ", ".join(str(pwm) for _ in range(mot_columns))]

    lines += gps_timed_301_records(90.0, 10.0, 80.0, state, mot if mot_rows else None)
    path.write_text("\r\n".join(lines) + "\r\n")
    return path


def test_throttle_out_at_max_while_sinking_is_saturation_without_motor_outputs(tmp_path):
    """No RCOU and no MOT record (3.0, LOG_BITMASK without MOTORS): CTUN.ThrOut at THR_MAX is the
    saturation, and sinking there is named as the vehicle unable to hold its height."""
    from flightlog.evaluation.flags import saturation_flags

    log = flightlog.read(_timed_301_log(tmp_path / "under.log"))
    (flag,) = saturation_flags(log)
    assert flag.start_s == pytest.approx(60.0, abs=0.3) and flag.end_s == pytest.approx(71.9, abs=0.3)
    assert "CTUN.ThrOut >= THR_MAX 1000" in flag.message and "sinking at 0.50 m/s" in flag.message
    assert "cannot hold its height" in flag.message
    (flight,) = segment_log(log).flights
    assert any(f.kind == "saturation" for f in segment_log(log).flags + flight.flags)


def test_mot_records_are_the_motor_outputs_and_its_format_the_motor_count(tmp_path):
    """3.0-3.2 MOT (Mot1..Mot8 for an octo build; FRAME is only the orientation): the motor count
    comes from the MOT format even without MOT records, and MOT records are the outputs."""
    from flightlog.evaluation.flags import saturation_flags
    from flightlog.evaluation.motors import _frame_motor_count, motor_outputs

    octo = flightlog.read(_timed_301_log(tmp_path / "octo.log", mot_columns=8))
    count, why = _frame_motor_count(octo)
    assert count == 8 and "MOT format" in why
    assert list(motor_outputs(octo)[0]) == list(range(1, 9))
    with_rows = flightlog.read(_timed_301_log(tmp_path / "octo_mot.log", mot_columns=8, mot_rows=True))
    (flag,) = saturation_flags(with_rows)
    assert flag.message.startswith("a motor at maximum output (MOT >= 1900 us")
    assert flag.start_s == pytest.approx(60.0, abs=0.3) and "sinking" in flag.message


def test_records_before_the_first_gps_time_are_counted_in_the_time_note(tmp_path):
    """3.0 text log timed by GPS only (robert_lefebvre_octo_PM.log: 247 records, the arming and
    the first climb, before the GPS fix): those records are stacked at 0 s, and the note says so."""
    lines = ["ArduCopter V3.0.1", "FMT, 128, 89, FMT, BBnNZ, Type,Length,Name,Format,Columns",
             "FMT, 129, 23, PARM, Nf, Name,Value",
             "FMT, 130, 39, GPS, BIBcLLeeEe, Status,Time,NSats,HDop,Lat,Lng,RelAlt,Alt,Spd,GCrs",
             "FMT, 4, 21, CTUN, hcefchhhh, ThrIn,SonAlt,BarAlt,WPAlt,NavThr,AngBst,CRate,ThrOut,DCRate",
             "FMT, 10, 4, EV, B, Id", "PARM, THR_MAX, 1000.000000", "EV, 10"]
    lines += [f"CTUN, 300, 0, {0.1 * k:.2f}, 0, 0, 0, 50, 300, 0" for k in range(20)]
    for k in range(50):
        lines.append(f"GPS, 3, {345_600_000 + 200 * k}, 9, 1.2, 47.1, 8.5, 2.0, 502.0, 0.1, 0.0")
        lines.append("CTUN, 300, 0, 2.00, 0, 0, 0, 0, 300, 0")
    path = tmp_path / "late_fix.log"
    path.write_text("\r\n".join(lines) + "\r\n")
    log = flightlog.read(path)
    (note,) = [i.message for i in log.issues if i.kind == "time"]
    assert "the 21 record(s) logged before the first GPS time" in note and "placed at 0 s" in note
    assert np.count_nonzero(log.messages["CTUN"]["time_s"].to_numpy() == 0.0) == 21


def test_an_octo_build_is_replayed_on_an_octo_plant(tmp_path):
    """robert_lefebvre_octo_PM.log: FRAME=1 (X) and an 8-column MOT format (3.0: the build is the
    frame class, FRAME only its orientation): the log's frame class is an octa, and the identified
    plant is an octa X; a 4-column MOT format stays a quad."""
    from flightlog.evaluation.motors import frame_class_of
    from flightlog.replay.identify import _frame

    octo = flightlog.read(_timed_301_log(tmp_path / "octo.log", mot_columns=8))
    assert frame_class_of(octo) == (3, "MOT format with Mot1-Mot8")
    frame, source, notes = _frame(octo.params, frame_class_of(octo))
    assert (frame, source, notes) == ("octa-x", "MOT format with Mot1-Mot8, FRAME=1", [])
    quad = flightlog.read(_timed_301_log(tmp_path / "quad.log"))
    assert _frame(quad.params, frame_class_of(quad))[0] == "quad-x"


def test_nan_parameters_are_named_by_info_and_the_parameter_table(tmp_path, capsys):
    """nan.log (3.1.1): COMPASS_MOT_X/Y/Z are NaN, which zeroes the compass whenever the throttle is
    up. ``info`` names them on its records line and in its JSON, and the report's parameter table
    note says so; a log without one says nothing."""
    import json

    from flightlog.app.cli import main
    from flightlog.evaluation.parameters import parameter_table

    path = _timed_301_log(tmp_path / "nan.log")
    text = path.read_text().replace("PARM, FRAME, 1.000000", "PARM, FRAME, 1.000000\r\nPARM, COMPASS_MOT_Y, nan\r\n"
                                    "PARM, COMPASS_MOT_X, nan")
    path.write_text(text)
    log = flightlog.read(path)
    assert sorted(k for k, v in log.params.items() if v != v) == ["COMPASS_MOT_X", "COMPASS_MOT_Y"]
    assert main(["info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "parameters, 2 not a number: COMPASS_MOT_X, COMPASS_MOT_Y (the firmware computes with NaN" in out
    assert main(["info", str(path), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["log"]["params_not_finite"] == ["COMPASS_MOT_X", "COMPASS_MOT_Y"]
    assert "parameters 2 not a number: COMPASS_MOT_X, COMPASS_MOT_Y" in parameter_table(log).note
    clean = flightlog.read(_timed_301_log(tmp_path / "clean.log"))
    assert "not a number" not in parameter_table(clean).note


def _still_vehicle_log(path, att_roll_deg):
    """40 s at 50 Hz of a vehicle standing still at 15 deg roll (right side down; IMU: gravity alone, AccY = -g sin 15 deg, small noise),
    whose ATT roll is ``att_roll_deg(t)``."""
    import pandas as pd

    from flightlog.formats.dataflash_writer import write_dataflash

    rng = np.random.default_rng(4)
    t = np.arange(1.0, 41.0, 0.02)
    tilt = np.radians(15.0)
    g = 9.80665
    imu = pd.DataFrame({"TimeUS": (t * 1e6).astype(np.uint64), "I": np.zeros(len(t), dtype=np.uint8),
                        "GyrX": rng.normal(0, 0.01, len(t)), "GyrY": rng.normal(0, 0.01, len(t)),
                        "GyrZ": rng.normal(0, 0.01, len(t)), "AccX": rng.normal(0, 0.3, len(t)),
                        "AccY": g * np.sin(tilt) * -1.0 + rng.normal(0, 0.3, len(t)),
                        "AccZ": -g * np.cos(tilt) + rng.normal(0, 0.3, len(t)),
                        "EG": 0, "EA": 0, "T": 25.0, "GH": 1, "AH": 1, "GHz": 1000, "AHz": 1000})
    ta = t[::5]
    att = pd.DataFrame({"TimeUS": (ta * 1e6).astype(np.uint64), "DesRoll": 0.0, "Roll": att_roll_deg(ta),
                        "DesPitch": 0.0, "Pitch": 0.0, "DesYaw": 0.0, "Yaw": 0.0, "AEKF": np.uint8(3)})
    write_dataflash(path, {"IMU": imu, "ATT": att})
    return flightlog.read(path)


def test_an_attitude_estimate_that_leaves_the_accelerometers_gravity_is_flagged(tmp_path):
    """A vehicle standing still at 15 deg roll: an ATT that agrees raises nothing; an ATT whose roll
    runs to 75 deg from 20 s to 25 s (nan.log's DCM with a zeroed compass) is one ``ekf`` flag over
    that span, and a 1 s excursion is not one."""
    from flightlog.evaluation.flags import attitude_estimate_flags

    agree = _still_vehicle_log(tmp_path / "agree.bin", lambda t: np.full(len(t), 15.0))
    assert attitude_estimate_flags(agree) == []
    diverged = _still_vehicle_log(tmp_path / "diverged.bin", lambda t: np.where((t > 20) & (t < 25), 75.0, 15.0))
    (flag,) = attitude_estimate_flags(diverged)
    assert flag.kind == "ekf" and 19.9 <= flag.start_s <= 20.2 and 24.8 <= flag.end_s <= 25.1
    import re

    found = re.search(r"differs from the accelerometers' gravity direction by up to (\d+) deg for 5\.0 s", flag.message)
    assert found and 58 <= int(found.group(1)) <= 62, flag.message  # 75 - 15 deg, plus the noise
    blip = _still_vehicle_log(tmp_path / "blip.bin", lambda t: np.where((t > 20) & (t < 21), 75.0, 15.0))
    assert attitude_estimate_flags(blip) == []


def test_moving_mean_is_centred_and_exact_at_the_ends():
    from flightlog.evaluation.flags import moving_mean

    x = np.arange(10.0)
    assert np.allclose(moving_mean(x, 3)[1:-1], x[1:-1]) and moving_mean(x, 3)[0] == 0.5 and moving_mean(x, 3)[-1] == 8.5
    assert np.allclose(moving_mean(np.ones(7), 4), 1.0)
