"""Motors (mapping, thrust curve, saturation, imbalance, hover), battery (energy, sag, internal
resistance) and the parameter table, on written logs with known truth and on the real logs."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

import flightlog
from analysis_logs import read_quiet, EXPO, PWM_MAX, PWM_MIN, SPIN_MAX, SPIN_MIN, TOP_PWM, flight_frames, thrust_to_pwm, write
from conftest import REAL_LOGS, real_log_params
from flightlog.errors import FlightLogError
from flightlog.evaluation.logseries import flight_window
from flightlog.evaluation.motors import motor_function, motor_outputs, motors, thrust_from_pwm
from flightlog.evaluation.parameters import change_kind, parameter_table
from flightlog.evaluation.phases import segment
from flightlog.evaluation.power import fit_resistance, power
from flightlog.formats.dataflash_writer import write_dataflash
from flightlog.log import FlightLog, MessageFormat, SourceInfo


def read_flight(tmp_path, name="m", **kw):
    log = flightlog.read(write(tmp_path / f"{name}.bin", flight_frames(**kw)))
    (flight,) = segment(log)
    return log, flight, flight_window(flight)


# ----------------------------------------------------------------------------- motors


def test_servo_functions_to_motor_numbers():
    assert motor_function(33) == 1 and motor_function(40) == 8 and motor_function(82) == 9 and motor_function(85) == 12
    assert motor_function(1) is None and motor_function(41) is None and motor_function(None) is None
    log = FlightLog({}, {}, SourceInfo("x.bin", "dataflash", 0),
                    params={"SERVO1_FUNCTION": 36, "SERVO2_FUNCTION": 33, "SERVO3_FUNCTION": 34, "SERVO4_FUNCTION": 35})
    assert motor_outputs(log) == ({1: 2, 2: 3, 3: 4, 4: 1}, "SERVOn_FUNCTION")


def test_older_logs_map_motors_by_frame():
    from flightlog.log import TextMessage

    hexa = FlightLog({}, {}, SourceInfo("x.bin", "dataflash", 0), texts=(TextMessage(0.0, "Frame: HEXA"),))
    assert motor_outputs(hexa) == ({m: m for m in range(1, 7)}, "frame HEXA (firmware banner): motors 1-6 on outputs 1-6")
    unknown = FlightLog({}, {}, SourceInfo("x.bin", "dataflash", 0))
    assert motor_outputs(unknown)[1].startswith("frame unknown: assumed a quad")


def test_thrust_curve_inverse_round_trips_ardupilots_forward_curve():
    thrust = np.linspace(0, 1, 41)
    back = thrust_from_pwm(thrust_to_pwm(thrust), PWM_MIN, PWM_MAX, SPIN_MIN, SPIN_MAX, EXPO)
    assert back == pytest.approx(thrust, abs=1e-12)


def test_motor_statistics_on_a_known_flight(tmp_path):
    """Motor 1 flies at 1.06 x the hover thrust, motors 2-4 at 0.98 x; motor 1 saturated for 3 s."""
    log, flight, w = read_flight(tmp_path, saturate=(30.0, 33.0))
    m = motors(log, *w.measured)
    assert m.available and m.mapping == "SERVOn_FUNCTION" and m.linearised
    assert [s.motor for s in m.motors] == [1, 2, 3, 4]
    assert m.top_pwm_us == pytest.approx(TOP_PWM)
    assert m.motors[0].at_max_s == pytest.approx(3.0, abs=0.11) and m.any_at_max_s == pytest.approx(3.0, abs=0.11)
    assert all(s.at_max_s == 0 for s in m.motors[1:])
    # thrust fractions recovered from PWM: 0.98 x hover (~0.4); motor 1 also carries the burst at 1.0
    assert m.motors[1].mean_thrust == pytest.approx(0.98 * 0.4, abs=0.01)
    assert m.motors[1].relative_pct < 0 < m.motors[0].relative_pct
    assert m.imbalance_pct == pytest.approx((m.motors[0].mean_thrust - 0.98 * 0.4) / np.mean(
        [s.mean_thrust for s in m.motors]) * 100, rel=0.05)
    assert m.hover.median_throttle == pytest.approx(0.4, abs=0.02)
    assert m.hover.thrust_to_weight == pytest.approx(1 / m.hover.median_throttle)
    assert m.thrust_limit_s == 0.0
    assert m.to_frame().shape == (m.time_s.size, 5)


def test_thrust_limit_is_motb_thlimit_below_one(tmp_path):
    frames = flight_frames()
    t = frames["MOTB"]["TimeUS"].to_numpy() / 1e6
    frames["MOTB"]["ThLimit"] = np.where((t > 40) & (t < 42), 0.8, 1.0).astype(np.float32)
    log = flightlog.read(write(tmp_path / "thl.bin", frames))
    (flight,) = segment(log)
    assert motors(log, *flight_window(flight).measured).thrust_limit_s == pytest.approx(2.0, abs=0.11)


def test_not_a_multirotor():
    log = FlightLog({}, {}, SourceInfo("x.bin", "dataflash", 0), vehicle="rover")
    m = motors(log, 0, 10)
    assert not m.available and "rover" in m.note


@pytest.mark.real_logs
@pytest.mark.parametrize("name", ["suweipeng__chibios_log.bin", "beastayyg__log_0039_mechanical_failure.bin",
                                  "erlerobot__pxf_copter_Erle-Brain3.BIN", "beastayyg__sample.bin"])
def test_real_motor_thrust_agrees_with_the_logged_throttle(real_logs_dir, name):
    """Inverting the thrust curve on RCOU gives back the mixer's throttle: the motors' mean thrust
    over a flight is within 0.05 of the median CTUN.ThO (3.4+ logs, where ThO is a thrust fraction)."""
    log = read_quiet(REAL_LOGS / name)
    for flight in segment(log):
        m = motors(log, *flight_window(flight).measured)
        assert m.linearised and m.available
        mean_thrust = np.mean([s.mean_thrust for s in m.motors])
        ctun = log.messages["CTUN"]
        lo, hi = flight_window(flight).measured
        inside = (ctun["time_s"] >= lo) & (ctun["time_s"] <= hi)
        assert mean_thrust == pytest.approx(float(np.mean(ctun.loc[inside, "ThO"])), abs=0.05)


# ----------------------------------------------------------------------------- power


def test_resistance_fit_recovers_a_known_pack():
    """V = 16.8 - 0.025 I - 0.9 Q with AR(1) noise: R within its stated uncertainty in most seeds,
    and the error bar is not tiny (autocorrelation is accounted for)."""
    hits = 0
    for seed in range(20):
        rng = np.random.default_rng(seed)
        t = np.arange(0, 300, 0.1)
        i = 20 + 8 * np.sin(t / 7) + rng.normal(0, 1, t.size)
        q = np.cumsum(i * 0.1) / 3600
        e = np.zeros(t.size)
        for k in range(1, t.size):
            e[k] = 0.8 * e[k - 1] + rng.normal(0, 0.02)
        r = fit_resistance(t, 16.8 - 0.025 * i - 0.9 * q + e, i)
        assert r.ohm is not None and r.n_effective < r.n
        hits += abs(r.ohm - 0.025) <= 2 * r.stderr_ohm
        assert r.v0_v == pytest.approx(16.8, abs=0.05)
    assert hits >= 16  # ~95 % nominal coverage of +-2 standard errors


def test_resistance_needs_current_that_varies():
    t = np.arange(0, 100, 0.1)
    r = fit_resistance(t, np.full(t.size, 16.0), np.full(t.size, 10.0))
    assert r.ohm is None and "barely varied" in r.note


def test_battery_of_a_known_flight(tmp_path):
    """Hover current = sag / R = 1.0 / 0.03 A; consumed charge and energy as logged."""
    log, flight, w = read_flight(tmp_path)
    lo, hi = w.measured
    pw = power(log, w.armed_start_s, w.armed_end_s, liftoff_s=lo, touchdown_s=hi)
    (b,) = pw.batteries
    assert b.source == "BAT" and b.has_current
    assert b.resting_v == pytest.approx(16.6 - 0.03 * 0.5, abs=0.02)
    assert b.current_mean_a == pytest.approx(1.0 / 0.03, rel=0.03)
    bat = log.messages["BAT"]
    inside = (bat["time_s"] >= w.armed_start_s) & (bat["time_s"] <= w.armed_end_s)
    tot = bat.loc[inside, "CurrTot"].to_numpy()
    assert b.consumed_mah == pytest.approx(tot[-1] - tot[0], rel=1e-6)
    assert b.resistance.ohm == pytest.approx(0.03, abs=3 * b.resistance.stderr_ohm + 1e-3)
    assert b.resistance.firmware_ohm == pytest.approx(0.03, rel=1e-3)
    assert b.sag_v == pytest.approx(b.resting_v - b.sustained_min_v)
    assert b.to_frame().shape[0] == b.n


def test_old_curr_integers_are_centivolts_and_centiamps(tmp_path):
    """3.2-3.3 CURR stores Volt and Curr as int16 (format h) in 1/100 V and 1/100 A."""
    t = np.arange(0, 60, 0.1)
    curr = pd.DataFrame({"TimeMS": (t * 1000).astype(np.uint32), "ThrOut": np.zeros(t.size, np.int16),
                         "ThrInt": np.zeros(t.size, np.uint32), "Volt": np.full(t.size, 1490, np.int16),
                         "Curr": np.full(t.size, 2000, np.int16), "Vcc": np.full(t.size, 5100, np.int16),
                         "CurrTot": np.linspace(0, 333.3, t.size).astype(np.float32)})
    fmt = {"CURR": MessageFormat("CURR", 9, "IhIhhhf", ("TimeMS", "ThrOut", "ThrInt", "Volt", "Curr", "Vcc",
                                                         "CurrTot"))}
    path = tmp_path / "curr.bin"
    write_dataflash(path, {"CURR": curr}, fmt)
    log = flightlog.read(path)
    (b,) = power(log, 0, 60).batteries
    assert b.voltage_start_v == pytest.approx(14.90) and b.current_mean_a == pytest.approx(20.0)
    assert b.consumed_mah == pytest.approx(333.3, rel=1e-4)
    assert b.energy_source == "integral of voltage x current"
    assert b.energy_wh == pytest.approx(14.9 * 20.0 * 59.9 / 3600, rel=1e-3)


def test_no_battery_monitor():
    t = np.arange(0, 10, 0.1)
    curr = pd.DataFrame({"Volt": np.zeros(t.size), "Curr": np.zeros(t.size), "CurrTot": np.zeros(t.size),
                         "time_s": t})
    log = FlightLog({"CURR": curr}, {}, SourceInfo("x.bin", "dataflash", 0))
    (b,) = power(log, 0, 10).batteries
    assert b.sustained_min_v is None and "no battery monitor" in b.note


@pytest.mark.real_logs
def test_real_resistance_against_the_firmwares_own(real_logs_dir):
    """suweipeng (3.6): the fitted internal resistance lies within 3 standard errors of BAT.Res,
    the firmware's own estimate."""
    log = read_quiet(REAL_LOGS / "suweipeng__chibios_log.bin")
    (flight,) = segment(log)
    w = flight_window(flight)
    (b,) = power(log, w.armed_start_s, w.armed_end_s, liftoff_s=w.measured[0], touchdown_s=w.measured[1]).batteries
    r = b.resistance
    assert abs(r.ohm - r.firmware_ohm) <= 3 * r.stderr_ohm
    assert 0.02 < r.ohm < 0.2


# ----------------------------------------------------------------------------- parameters


def test_parameter_table_defaults_changes_and_flights(tmp_path):
    frames = flight_frames(params={"ATC_RAT_RLL_P": 0.135, "STAT_RUNTIME": 100.0, "MOT_HOVER_LEARN": 2.0},
                           defaults={"ATC_RAT_RLL_P": 0.135, "MOT_PWM_MIN": 1000.0, "MOT_THST_HOVER": 0.35},
                           param_changes=[(5.0, "STAT_RUNTIME", 130.0), (40.0, "ATC_RAT_RLL_P", 0.15),
                                          (50.0, "MOT_THST_HOVER", 0.41), (88.0, "ATC_RAT_RLL_P", 0.16)])
    log = flightlog.read(write(tmp_path / "p.bin", frames))
    flights = segment(log)
    table = parameter_table(log, flights)
    assert table.has_defaults and table.source == "PARM"
    row = table.row("ATC_RAT_RLL_P")
    assert (row.first_value, row.value, row.default) == (pytest.approx(0.135), pytest.approx(0.16), pytest.approx(0.135))
    assert row.non_default and row.changes == 2 and row.changed_in_flight
    assert table.row("MOT_PWM_MIN").non_default is False
    assert table.row("MOT_THST_HOVER").non_default is True
    assert table.row("BATT_LOW_VOLT").default is None and table.row("BATT_LOW_VOLT").non_default is None
    kinds = {(c.name, c.flight, c.kind) for c in table.changes}
    assert kinds == {("STAT_RUNTIME", None, "housekeeping"), ("ATC_RAT_RLL_P", 1, "set"),
                     ("MOT_THST_HOVER", 1, "learned"), ("ATC_RAT_RLL_P", None, "set")}
    assert [(c.name, c.old, c.new) for c in table.changed_in_flight] == [
        ("ATC_RAT_RLL_P", pytest.approx(0.135), pytest.approx(0.15)),
        ("MOT_THST_HOVER", pytest.approx(0.4), pytest.approx(0.41))]
    assert table.to_frame().shape[0] == len(log.params)
    assert list(table.changes_frame().columns) == ["time_s", "name", "old", "new", "flight", "kind"]


def test_change_kinds():
    assert change_kind("STAT_FLTTIME", {}) == "housekeeping"
    assert change_kind("BARO1_GND_PRESS", {}) == "housekeeping"
    assert change_kind("COMPASS_OFS_X", {"COMPASS_LEARN": 1}) == "learned"
    assert change_kind("COMPASS_OFS_X", {"COMPASS_LEARN": 0}) == "set"
    assert change_kind("MOT_THST_HOVER", {"MOT_HOVER_LEARN": 0}) == "set"
    assert change_kind("MOT_THST_HOVER", {"MOT_HOVER_LEARN": 2.0}) == "learned"
    # a damaged PARM row (NaN, inf) is no setting, not a crash (fuzz seed 20, a tlog with NaN values)
    assert change_kind("MOT_THST_HOVER", {"MOT_HOVER_LEARN": float("nan")}) == "set"
    assert change_kind("COMPASS_OFS_X", {"COMPASS_LEARN": float("inf")}) == "set"


def test_integer_settings_tolerate_damaged_values():
    from flightlog.ardupilot import int_setting

    assert int_setting({"INS_LOG_BAT_OPT": 4.0}, "INS_LOG_BAT_OPT") == 4
    assert int_setting({}, "INS_LOG_BAT_OPT") == 0
    assert int_setting({"X": float("nan")}, "X") == 0 and int_setting({"X": "junk"}, "X", 3) == 3


@pytest.mark.real_logs
@pytest.mark.parametrize("path", real_log_params())
def test_real_parameter_tables(path):
    log = read_quiet(path)
    try:
        flights = segment(log)
    except FlightLogError:
        flights = []
    table = parameter_table(log, flights)
    assert len(table.rows) == len(log.params)
    for row in table.non_default:
        assert abs(row.value - row.default) > 1e-6 * max(1.0, abs(row.default))
    if table.has_defaults:
        assert log.firmware is not None and (log.firmware.major, log.firmware.minor) >= (4, 3)
    for c in table.changes:
        assert c.old != c.new or math.isnan(c.old)
