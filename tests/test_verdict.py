"""The verdict per flight on simulated logs with known truth (written with the DataFlash writer and
read back) and on the real logs."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

import flightlog
from analysis_logs import read_quiet, flight_frames, write
from conftest import real_log_params
from flightlog.errors import FlightLogError, UsageError
from flightlog.evaluation import evaluate
from flightlog.evaluation.analysis import analyse
from flightlog.evaluation.verdict import FAIL, NA, PASS, WARN, VerdictThresholds, flight_verdict


def verdict_of(tmp_path, name="f", thresholds=None, **kw):
    log = flightlog.read(write(tmp_path / f"{name}.bin", flight_frames(**kw)))
    ev = evaluate(log)
    assert len(ev.flights) == 1
    flight = ev.flights[0].flight
    return flight_verdict(log, flight, thresholds=thresholds or VerdictThresholds()), flight


def statuses(v):
    return {c.name: c.status for c in v.checks}


def test_a_clean_flight_passes_every_check(tmp_path):
    v, flight = verdict_of(tmp_path)
    assert flight.ending == "landed"
    assert v.status == PASS and not v.reasons
    s = statuses(v)
    assert all(s[name] == PASS for name in ("ending", "errors", "failsafe", "ekf", "vibration", "clipping",
                                            "saturation", "thrust_limit", "battery", "logging_gap"))
    assert v.check("vibration").value == pytest.approx(10.0 * 1.08, rel=0.05)  # p95 of N(10, 0.6)
    assert v.headline.startswith("PASS: landed")


def test_a_crash_is_fail_and_the_first_line(tmp_path):
    v, flight = verdict_of(tmp_path, crash_s=50.0, vibe_mps2=70.0)  # also a vibration FAIL: the crash comes first
    assert flight.ending == "crash"
    assert v.status == FAIL
    assert v.checks[0].name == "ending" and v.checks[0].status == FAIL
    assert v.checks[0].message.startswith("crash at 50.")
    assert v.check("errors").status == FAIL and "CRASH_CHECK" in v.check("errors").message
    assert v.check("vibration").status == FAIL
    assert v.headline.startswith("FAIL: crash at")
    # the crash window is not measured: the airborne levels end where the crash began
    assert v.errors[0].name == "CRASH_CHECK" and v.errors[0].first_s == pytest.approx(51.0, abs=0.01)


def test_a_logging_gap_inside_the_flight_warns_with_its_length(tmp_path):
    v, _ = verdict_of(tmp_path, gap=(40.0, 44.0))
    c = v.check("logging_gap")
    assert c.status == WARN and c.value == pytest.approx(4.1, abs=0.15)
    assert v.status == WARN


@pytest.mark.parametrize("window, status", [((30.0, 33.0), WARN), ((30.0, 39.0), FAIL), ((30.0, 30.2), PASS)])
def test_motor_saturation_time_decides(tmp_path, window, status):
    """Motor 1 held at MOT_PWM_MIN + range * MOT_SPIN_MAX: 3 s of 65 s airborne warns (< 5 %),
    9 s fails (13.8 %), 0.2 s (two samples) passes."""
    v, _ = verdict_of(tmp_path, saturate=window)
    c = v.check("saturation")
    assert c.status == status
    samples = np.arange(0.05, 90.0, 0.1)
    expected_s = 0.1 * np.count_nonzero((samples >= window[0]) & (samples <= window[1]))  # 10 Hz samples
    assert c.value == pytest.approx(expected_s / 65.2 * 100, rel=0.03)


@pytest.mark.parametrize("level, status", [(20.0, PASS), (45.0, WARN), (70.0, FAIL)])
def test_vibration_levels_against_ardupilots_guidance(tmp_path, level, status):
    v, _ = verdict_of(tmp_path, vibe_mps2=level)
    assert v.check("vibration").status == status


def test_clipping_any_increase_warns_and_many_fail(tmp_path):
    assert verdict_of(tmp_path, "a", clip_increase=7)[0].check("clipping").status == WARN
    v, _ = verdict_of(tmp_path, "b", clip_increase=250)
    assert v.check("clipping").status == FAIL and v.check("clipping").value == 250


@pytest.mark.parametrize("volts, status", [(16.6, PASS), (15.6, WARN), (15.0, FAIL)])
def test_battery_against_the_logs_low_and_critical_voltage(tmp_path, volts, status):
    v, _ = verdict_of(tmp_path, battery_v=volts)
    c = v.check("battery")
    assert c.status == status
    assert c.threshold == pytest.approx(14.0 if status == FAIL else 14.4)


def test_battery_without_low_voltage_parameter_is_judged_by_sag(tmp_path):
    params = {"BATT_LOW_VOLT": 0.0, "BATT_CRT_VOLT": 0.0}
    assert verdict_of(tmp_path, "a", params=params)[0].check("battery").status == PASS
    v, _ = verdict_of(tmp_path, "b", params=params, sag_v=4.0)
    c = v.check("battery")
    assert c.status == WARN and c.unit == "%" and c.value > 20


def test_ekf_ratios_above_the_threshold_warn(tmp_path):
    v, _ = verdict_of(tmp_path, ekf_ratio=1.2)
    c = v.check("ekf")
    assert c.status == WARN and c.value == pytest.approx(1.2, abs=0.01) and "EKF failsafe" in c.message
    # a higher threshold of one's own makes the same flight pass
    v2, _ = verdict_of(tmp_path, "b", ekf_ratio=1.2, thresholds=VerdictThresholds(ekf_variance=1.5))
    assert v2.check("ekf").status == PASS


def test_err_records_by_subsystem(tmp_path):
    v, _ = verdict_of(tmp_path, errors=[(30.0, 11, 2), (31.0, 11, 0), (35.0, 3, 4)])
    c = v.check("errors")
    assert c.status == WARN and c.value == 2
    assert [e.name for e in v.errors] == ["COMPASS", "GPS"]
    gps = v.errors[1]
    assert gps.codes == ("GPS_GLITCH", "ERROR_RESOLVED") and gps.count == 2 and gps.resolved


def test_thresholds_are_configurable_and_validated():
    t = VerdictThresholds.from_toml("[verdict]\nvibration_warn_mps2 = 20\nvibration_fail_mps2 = 40\n")
    assert (t.vibration_warn_mps2, t.vibration_fail_mps2) == (20, 40)
    assert VerdictThresholds.from_toml("clip_fail_count = 5").clip_fail_count == 5
    with pytest.raises(UsageError, match="unknown key.*vibe"):
        VerdictThresholds.from_toml("vibe = 3")
    with pytest.raises(UsageError, match="not valid TOML"):
        VerdictThresholds.from_toml("vibration_warn_mps2 = ")
    with pytest.raises(UsageError, match="vibration_fail_mps2 is below"):
        VerdictThresholds(vibration_warn_mps2=50, vibration_fail_mps2=40)
    with pytest.raises(UsageError, match="non-negative"):
        VerdictThresholds(saturation_warn_s=-1)


def test_configured_thresholds_change_the_verdict(tmp_path):
    v, _ = verdict_of(tmp_path, vibe_mps2=25.0, thresholds=VerdictThresholds(vibration_warn_mps2=20.0))
    assert v.check("vibration").status == WARN and v.check("vibration").threshold == 20.0


def test_analysis_document_is_json_ready(tmp_path):
    log = flightlog.read(write(tmp_path / "c.bin", flight_frames(crash_s=50.0)))
    doc = analyse(evaluate(log)).to_dict()
    text = json.dumps(doc, allow_nan=False)
    back = json.loads(text)
    assert back["schema"] == "flightlog.analysis/1"
    assert back["verdict"]["status"] == FAIL
    assert back["verdict"]["flights"][0]["checks"][0]["name"] == "ending"


@pytest.mark.real_logs
@pytest.mark.parametrize("path", real_log_params())
def test_real_logs_verdict(path):
    """Every flight of every real log gets a verdict; crashes FAIL with the ending first; the
    analysis document is JSON without NaN."""
    log = read_quiet(path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            ev = evaluate(log)
        except FlightLogError:
            pytest.skip("no tracking pairs in this log (plane / rover)")
        result = analyse(ev)
    json.dumps(result.to_dict(), allow_nan=False)
    assert len(result.verdict.flights) == len(ev.flights)
    for fe, fv in zip(ev.flights, result.verdict.flights):
        assert fv.status in (PASS, WARN, FAIL, NA)
        if fe.flight.ending == "crash":
            assert fv.status == FAIL and fv.checks[0].name == "ending"
        for c in fv.checks:
            assert c.message, c
    if not ev.flights:
        assert result.verdict.status == NA and result.verdict.note.startswith("no flight")
