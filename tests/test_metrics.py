"""Tracking metrics on synthetic signals with analytic answers."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from flightlog.evaluation.metrics import MetricParameters, error_stats, window_metrics
from flightlog.evaluation.signals import CANDIDATES, SignalParameters, extract, wrap_deg
from flightlog.log import Event, FlightLog, ModeChange, SourceInfo


def _log(messages, modes=(), events=(), vehicle="copter"):
    return FlightLog(messages=messages, formats={}, source=SourceInfo("synthetic.bin", "dataflash", 0),
                     modes=tuple(modes), events=tuple(events), vehicle=vehicle)


def _spec(axis, message):
    return next(s for s in CANDIDATES[axis] if s.desired_message == message)


def _att(t, des_roll, roll, des_yaw=None, yaw=None):
    n = t.size
    return pd.DataFrame({"TimeUS": (t * 1e6).astype(np.int64), "DesRoll": des_roll, "Roll": roll,
                         "DesPitch": np.zeros(n), "Pitch": np.zeros(n),
                         "DesYaw": np.zeros(n) if des_yaw is None else des_yaw,
                         "Yaw": np.zeros(n) if yaw is None else yaw, "time_s": t})


NO_SETTLE = SignalParameters(mode_settle_s=0.0, ekf_reset_settle_s=0.0)


def test_constant_offset():
    t = np.arange(0, 100, 0.1)
    actual = np.full(t.size, 10.0)
    stats = error_stats(actual + 0.5, actual, unit="deg")
    assert stats.n == t.size
    assert stats.mean_abs_error == pytest.approx(0.5)
    assert stats.std_error == pytest.approx(0.0, abs=1e-12)
    assert stats.bias == pytest.approx(0.5)
    assert stats.rmse == pytest.approx(0.5)
    assert stats.max_abs_error == pytest.approx(0.5)
    assert stats.p95_abs_error == pytest.approx(0.5)
    assert stats.percent_of_mean_actual == pytest.approx(5.0)


def test_negative_offset_sign_of_bias():
    actual = np.linspace(1, 3, 50)
    stats = error_stats(actual - 0.2, actual, unit="m")
    assert stats.bias == pytest.approx(-0.2)
    assert stats.mean_abs_error == pytest.approx(0.2)
    assert stats.percent_of_mean_actual == pytest.approx(0.2 / 2.0 * 100)


def test_sinusoidal_error():
    # Whole periods: mean|A sin| = 2A/pi, std = A/sqrt(2), rmse = A/sqrt(2), max = A.
    amp = 2.0
    t = np.arange(0, 10, 0.001)  # 10 periods of 1 Hz, 1 kHz
    err = amp * np.sin(2 * np.pi * t)
    actual = np.full(t.size, 20.0)
    stats = error_stats(actual + err, actual, unit="m")
    assert stats.mean_abs_error == pytest.approx(2 * amp / np.pi, rel=1e-4)
    assert stats.std_error == pytest.approx(amp / np.sqrt(2), rel=1e-4)
    assert stats.rmse == pytest.approx(amp / np.sqrt(2), rel=1e-4)
    assert stats.bias == pytest.approx(0.0, abs=1e-9)
    assert stats.max_abs_error == pytest.approx(amp, rel=1e-6)
    # |sin| exceeds sin(0.475*pi... ) : the 95th percentile of |sin| is sin(0.95*pi/2).
    assert stats.p95_abs_error == pytest.approx(amp * np.sin(0.95 * np.pi / 2), rel=1e-3)
    assert stats.percent_of_mean_actual == pytest.approx(2 * amp / np.pi / 20 * 100, rel=1e-4)


def test_std_is_population_std():
    e = np.array([1.0, -1.0, 3.0, -3.0])
    stats = error_stats(e, np.zeros(4) + 5, unit="m")
    assert stats.std_error == pytest.approx(math.sqrt(5.0))  # ddof 0: mean of squares of deviations


def test_percent_undefined_near_zero_actual():
    stats = error_stats(np.full(10, 0.3), np.full(10, 0.01), unit="deg")
    assert math.isnan(stats.percent_of_mean_actual)
    custom = error_stats(np.full(10, 0.3), np.full(10, 0.01), unit="deg",
                         params=MetricParameters(min_mean_abs_actual={"deg": 0.001}))
    assert custom.percent_of_mean_actual == pytest.approx((0.29 / 0.01) * 100)


def test_wrap_deg_range():
    values = np.array([-540.0, -181.0, -180.0, -179.0, 0.0, 179.0, 180.0, 181.0, 359.0, 360.0, 540.0])
    wrapped = wrap_deg(values)
    assert np.all(wrapped > -180.0) and np.all(wrapped <= 180.0)
    assert wrapped.tolist() == [180.0, 179.0, 180.0, -179.0, 0.0, 179.0, 180.0, -179.0, -1.0, 0.0, 180.0]


def test_yaw_crossing_zero():
    # Desired 359 deg, actual 1 deg: the error is -2 deg, not 358.
    t = np.arange(0, 10, 0.1)
    des = np.where(np.arange(t.size) % 2 == 0, 359.0, 1.0)
    act = np.where(np.arange(t.size) % 2 == 0, 1.0, 359.0)
    log = _log({"ATT": _att(t, np.zeros(t.size), np.zeros(t.size), des, act)})
    pair = extract(log, _spec("yaw", "ATT"), NO_SETTLE)
    m = window_metrics(pair, 0, 10)
    assert m.stats.mean_abs_error == pytest.approx(2.0)
    assert m.stats.bias == pytest.approx(0.0)
    assert m.stats.std_error == pytest.approx(2.0)
    assert m.stats.max_abs_error == pytest.approx(2.0)
    # percent uses headings in [0, 360): mean |actual| = 180
    assert m.stats.percent_of_mean_actual == pytest.approx(2.0 / 180.0 * 100)


def test_half_open_window_and_coverage():
    t = np.arange(0, 100, 0.1).round(6)
    err = np.where(t < 50, 1.0, 3.0)
    log = _log({"ATT": _att(t, err + 10, np.full(t.size, 10.0))})
    pair = extract(log, _spec("roll", "ATT"), NO_SETTLE)
    first = window_metrics(pair, 0, 50)
    second = window_metrics(pair, 50, 100)
    assert first.n == 500 and second.n == 500  # the sample at exactly 50 s belongs to the second window
    assert first.stats.mean_abs_error == pytest.approx(1.0)
    assert second.stats.mean_abs_error == pytest.approx(3.0)
    assert first.coverage == pytest.approx(1.0)


def test_gap_reduces_coverage_and_is_reported():
    t = np.arange(0, 100, 0.1).round(6)
    keep = (t < 40) | (t >= 60)
    t = t[keep]
    log = _log({"ATT": _att(t, np.full(t.size, 11.0), np.full(t.size, 10.0))})
    pair = extract(log, _spec("roll", "ATT"), NO_SETTLE)
    m = window_metrics(pair, 0, 100)
    assert m.n == 800
    assert m.coverage == pytest.approx(0.8, abs=1e-6)
    assert len(m.gaps) == 1
    assert m.gaps[0].start_s == pytest.approx(39.9) and m.gaps[0].end_s == pytest.approx(60.0)
    assert m.stats.mean_abs_error == pytest.approx(1.0)


def test_phase_with_no_samples():
    t = np.arange(0, 10, 0.1)
    log = _log({"ATT": _att(t, np.ones(t.size), np.zeros(t.size))})
    pair = extract(log, _spec("roll", "ATT"), NO_SETTLE)
    m = window_metrics(pair, 20, 30)
    assert m.n == 0
    assert m.coverage == 0.0
    for v in (m.stats.mean_abs_error, m.stats.std_error, m.stats.percent_of_mean_actual, m.stats.bias,
              m.stats.rmse, m.stats.max_abs_error, m.stats.p95_abs_error):
        assert math.isnan(v)
    d = m.to_dict()
    assert d["n"] == 0 and d["excluded"] == []
    empty = window_metrics(pair, 5, 5)  # zero-length window
    assert empty.n == 0 and math.isnan(empty.coverage)


def test_exclusion_windows_mode_settle_and_mode_without_loop():
    # Position pair: loiter (5) has the XY loop, stabilize (0) does not. Error 1 m in loiter,
    # 50 m in stabilize; the second after each mode change is excluded.
    t = np.arange(0, 60, 0.1).round(6)
    stab = (t >= 20) & (t < 40)
    err = np.where(stab, 50.0, 1.0)
    frame = pd.DataFrame({"TimeUS": (t * 1e6).astype(np.int64), "TPN": 5.0 + err, "PN": np.full(t.size, 5.0),
                          "time_s": t})
    modes = [ModeChange(0.0, 5, "LOITER"), ModeChange(20.0, 0, "STABILIZE"), ModeChange(40.0, 5, "LOITER")]
    log = _log({"PSCN": frame}, modes=modes)
    pair = extract(log, _spec("x", "PSCN"), SignalParameters(mode_settle_s=1.0))
    m = window_metrics(pair, 0, 60)
    assert m.stats.mean_abs_error == pytest.approx(1.0)
    # 20 s stabilize + the settle second after returning to loiter at 40 s
    assert m.n == 600 - 200 - 10
    reasons = {iv.reason for iv in m.excluded}
    assert "mode_settle" in reasons and any("STABILIZE" in r for r in reasons)
    spans = sorted((iv.start_s, iv.end_s) for iv in m.excluded)
    assert (20.0, 40.0) in spans and (40.0, 41.0) in spans
    # The first MODE record is not a change: nothing excluded at t = 0.
    assert all(iv.start_s > 0 for iv in m.excluded)


def test_ekf_reset_excludes_yaw_only():
    t = np.arange(0, 20, 0.1).round(6)
    log = _log({"ATT": _att(t, np.ones(t.size), np.zeros(t.size), np.full(t.size, 10.0), np.full(t.size, 9.0))},
               events=[Event(5.0, 62, "EKF_YAW_RESET")])
    params = SignalParameters(mode_settle_s=1.0, ekf_reset_settle_s=2.0)
    yaw = window_metrics(extract(log, _spec("yaw", "ATT"), params), 0, 20)
    roll = window_metrics(extract(log, _spec("roll", "ATT"), params), 0, 20)
    assert yaw.n == 200 - 20 and roll.n == 200
    assert [(iv.start_s, iv.end_s) for iv in yaw.excluded] == [(5.0, 7.0)]


def test_excluded_clipped_to_window_in_json_shape():
    t = np.arange(0, 30, 0.1).round(6)
    frame = pd.DataFrame({"TimeUS": (t * 1e6).astype(np.int64), "TPN": np.ones(t.size), "PN": np.zeros(t.size),
                          "time_s": t})
    modes = [ModeChange(0.0, 5, "LOITER"), ModeChange(10.0, 0, "STABILIZE"), ModeChange(20.0, 5, "LOITER")]
    pair = extract(_log({"PSCN": frame}, modes=modes), _spec("x", "PSCN"), SignalParameters(mode_settle_s=0.0))
    d = window_metrics(pair, 15, 30).to_dict()
    assert d["excluded"] == [[15.0, 20.0]]
    assert d["n"] == 100


# --------------------------------------------------------------------------- typed API


def _flight_log(vehicle="copter"):
    from flightlog.log import ArmingChange

    t = np.arange(0, 120, 0.1).round(6)
    h = np.interp(t, [0, 15, 25, 85, 105, 120], [0, 0, 10, 10, 0, 0])
    ctun = pd.DataFrame({"TimeUS": (t * 1e6).astype(np.int64), "DAlt": h + 0.25, "Alt": h, "time_s": t})
    att = _att(t, np.full(t.size, 1.5), np.full(t.size, 1.0))
    events = (Event(15.0, 28, "NOT_LANDED"), Event(106.0, 18, "LAND_COMPLETE"))
    arming = (ArmingChange(10.0, True, "ARM"), ArmingChange(110.0, False, "ARM"))
    return FlightLog(messages={"CTUN": ctun, "ATT": att}, formats={}, source=SourceInfo("synthetic.bin", "dataflash", 0),
                     modes=(ModeChange(1.0, 2, "ALT_HOLD"),), events=events, arming=arming, vehicle=vehicle)


def test_evaluate_typed_api_and_frame():
    from flightlog.evaluation import evaluate

    result = evaluate(_flight_log())
    assert len(result.flights) == 1
    fe = result.flights[0]
    assert [p.phase.name for p in fe.phases] == ["takeoff", "flight", "land"]
    flight_alt = fe.phase("flight").axis("alt")
    assert flight_alt.stats.mean_abs_error == pytest.approx(0.25)
    # The paper's convention: one denominator, the mean |actual| over all the flight's phases.
    pair = result.pair("alt")
    lo, hi = fe.phases[0].phase.start_s, fe.phases[-1].phase.end_s
    use = pair.valid & (pair.time_s >= lo) & (pair.time_s < hi)
    flight_mean = float(np.mean(np.abs(pair.actual[use])))
    assert flight_alt.percent_basis == "flight" and flight_alt.percent_denominator == pytest.approx(flight_mean)
    assert flight_alt.stats.percent_of_mean_actual == pytest.approx(0.25 / flight_mean * 100)
    for pe in fe.phases:  # the same denominator in every phase
        assert pe.axis("alt").percent_denominator == pytest.approx(flight_mean)
    assert flight_alt.percent_frame_dependent  # height above the EKF origin
    per_phase = evaluate(_flight_log(), percent_basis="phase").flights[0].phase("flight").axis("alt")
    assert per_phase.percent_basis == "phase" and per_phase.stats.percent_of_mean_actual == pytest.approx(2.5)
    frame = result.to_frame()
    assert len(frame) == 3 * len(result.pairs)
    assert set(frame.columns) >= {"flight", "phase", "axis", "mean_abs_error", "std_error", "percent_of_mean_actual",
                                  "n", "coverage", "excluded_s"}
    series = result.pair("roll").to_frame()
    assert list(series.columns) == ["time_s", "desired", "actual", "error", "valid"]
    assert series["error"].to_numpy() == pytest.approx(0.5)
    assert {r.axis for r in fe.responses} == set(result.pairs)
    # The phases partition the flight's evaluated window and every airborne sample is in exactly
    # one phase (the ground time before liftoff and after touchdown inside the phases is not scored).
    n_total = sum(pe.axis("roll").n for pe in fe.phases)
    first = max(fe.phases[0].phase.start_s, fe.flight.liftoff_s)
    last = min(fe.phases[-1].phase.end_s, fe.flight.touchdown_s)
    assert n_total == int(((series.time_s >= first) & (series.time_s < last)).sum())


def test_ground_time_inside_the_phases_is_not_scored():
    """The takeoff phase opens before liftoff and the land phase closes after touchdown; on the
    ground the vehicle cannot follow a height target that keeps sinking below the ground (LAND
    descends until the land detector trips) nor an attitude target against its legs. Those
    samples are excluded with the reason; the land phase keeps the in-air error (0.25 m)."""
    from flightlog.evaluation import evaluate

    log = _flight_log()
    ctun = log.messages["CTUN"]
    t = ctun["time_s"].to_numpy()
    # after the touchdown (contact at 105 s, where the height reaches the ground; LAND_COMPLETE at
    # 106 s, the land detector's 1 s later) the target drifts below the ground at 2 m/s
    ctun["DAlt"] = np.where(t >= 105.0, -2.0 * (t - 105.0), ctun["DAlt"].to_numpy())
    fe = evaluate(log, responses=False).flights[0]
    assert fe.flight.touchdown_s == pytest.approx(105.0) and fe.phase("land").phase.end_s > 105.5
    land = fe.phase("land").axis("alt")
    assert land.stats.mean_abs_error == pytest.approx(0.25, abs=1e-6) and land.stats.max_abs_error < 0.3
    assert any(r.startswith("on the ground after the touchdown") for r in land.to_dict()["excluded_reasons"])
    takeoff = fe.phase("takeoff").axis("alt")
    assert any(r.startswith("on the ground before the liftoff") for r in takeoff.to_dict()["excluded_reasons"])


def test_evaluate_with_overrides_and_missing_pairs():
    from flightlog.evaluation import evaluate
    from flightlog.errors import MissingMessageError, UsageError

    result = evaluate(_flight_log(), overrides="flight=30:80")
    assert result.phases_overridden and len(result.flights) == 1
    (pe,) = result.flights[0].phases
    assert pe.phase.source == "override" and pe.axis("roll").n == 500
    with pytest.raises(UsageError):
        evaluate(_flight_log(), overrides="flight=80:30")
    with pytest.raises(UsageError, match=r"outside the log's time span \(0.00-119.90 s since boot\)"):
        evaluate(_flight_log(), overrides="takeoff=200:300")
    with pytest.raises(UsageError, match="selects no valid sample"):  # inside the log, between two samples
        evaluate(_flight_log(), overrides="takeoff=0.01:0.05,flight=30:80")
    bare = FlightLog(messages={"GPS": pd.DataFrame({"Alt": [1.0], "time_s": [0.0]})}, formats={},
                     source=SourceInfo("bare.bin", "dataflash", 0))
    with pytest.raises(MissingMessageError, match="ATT.DesRoll vs ATT.Roll") as info:
        evaluate(bare)
    assert info.value.available == ["GPS"]
    assert isinstance(info.value, KeyError)


def test_stats_identities_property():
    from hypothesis import given, settings
    from hypothesis import strategies as st

    @settings(max_examples=60, deadline=None)
    @given(st.lists(st.floats(-1e3, 1e3, allow_nan=False), min_size=1, max_size=50),
           st.floats(-50, 50, allow_nan=False))
    def check(errors, offset):
        e = np.asarray(errors)
        actual = np.full(e.size, 100.0 + offset)
        s = error_stats(actual + e, actual, unit="m")
        if e.size >= 2:
            assert s.rmse ** 2 == pytest.approx(s.std_error ** 2 + s.bias ** 2, rel=1e-9, abs=1e-9)
        else:  # one sample has no spread to report
            assert math.isnan(s.std_error) and s.rmse == pytest.approx(abs(s.bias))
        assert s.mean_abs_error <= s.rmse + 1e-9 and s.rmse <= s.max_abs_error + 1e-9
        assert s.p95_abs_error <= s.max_abs_error + 1e-12
        a = wrap_deg(e)
        assert np.all((a > -180) & (a <= 180))
        np.testing.assert_allclose(np.cos(np.radians(a)), np.cos(np.radians(e)), atol=1e-9)

    check()


def test_no_percentage_when_the_axis_does_not_move_beyond_its_error():
    """A hover's roll: target and actual wander +-0.3 deg around level, the error is as large as the
    motion. mean |e| / mean |actual| is then > 100 % and measures noise: withheld, with the reason;
    the error itself is still given. An axis that moves (a +-10 deg manoeuvre) keeps its %."""
    rng = np.random.default_rng(4)
    t = np.arange(0, 60, 0.1)
    hover_des, hover = rng.normal(0, 0.3, t.size), rng.normal(0, 0.3, t.size)
    log = _log({"ATT": _att(t, hover_des, hover)})
    m = window_metrics(extract(log, _spec("roll", "ATT"), NO_SETTLE), 0, 60)
    assert m.stats.mean_abs_error == pytest.approx(np.mean(np.abs(hover_des - hover)))
    assert math.isnan(m.stats.percent_of_mean_actual)
    assert "did not move beyond its own tracking error" in m.percent_withheld
    assert m.to_dict()["percent_of_mean_actual"] != m.to_dict()["percent_of_mean_actual"]  # NaN (None in JSON)
    assert m.to_dict()["percent_withheld"] == m.percent_withheld
    flight_basis = window_metrics(extract(log, _spec("roll", "ATT"), NO_SETTLE), 0, 60,
                                  denominator=float(np.mean(np.abs(hover))))
    assert math.isnan(flight_basis.stats.percent_of_mean_actual) and flight_basis.percent_withheld
    moving_des = 10 * np.sign(np.sin(t / 3))
    log = _log({"ATT": _att(t, moving_des, moving_des + rng.normal(0, 0.3, t.size))})
    m = window_metrics(extract(log, _spec("roll", "ATT"), NO_SETTLE), 0, 60)
    assert 1.0 < m.stats.percent_of_mean_actual < 5.0 and m.percent_withheld == ""


def test_one_sample_has_no_standard_deviation():
    """A phase that keeps one valid sample (the rest excluded) has a mean |error| of that sample,
    but no spread: std ddof 0 of one value is 0 by construction, which would read as a perfectly
    steady error. It is NaN; from two samples on it is computed."""
    one = error_stats(np.array([2.0]), np.array([1.0]), unit="m")
    assert one.n == 1 and one.mean_abs_error == pytest.approx(1.0) and math.isnan(one.std_error)
    two = error_stats(np.array([2.0, 3.0]), np.array([1.0, 1.0]), unit="m")
    assert two.std_error == pytest.approx(0.5)


def test_tables_say_why_a_cell_has_no_sample():
    """STABILIZE has no altitude loop: CTUN.DAlt is not a target there, the height cells are "-"
    and the table says why under it (the main exclusion of each empty cell)."""
    from dataclasses import replace as _replace

    from flightlog.evaluation import evaluate
    from flightlog.evaluation.tables import format_tables

    log = _replace(_flight_log(), modes=(ModeChange(1.0, 0, "STABILIZE"),))
    text = format_tables(evaluate(log, responses=False))
    assert "alt: no sample in takeoff, flight, land: mode STABILIZE has no z loop" in text


def test_tables_say_how_much_of_a_phase_its_samples_cover():
    """ALT_HOLD from 75 s only: the flight phase's height statistics come from its last seconds,
    and the sample count says what fraction of the phase that is and why the rest is missing;
    a phase covered in full gets no such note."""
    from dataclasses import replace as _replace

    from flightlog.evaluation import evaluate
    from flightlog.evaluation.tables import format_tables

    log = _replace(_flight_log(), modes=(ModeChange(1.0, 0, "STABILIZE"), ModeChange(75.0, 2, "ALT_HOLD")))
    result = evaluate(log, responses=False)
    flight = result.flights[0].phase("flight")
    alt = flight.axis("alt")
    length = flight.phase.end_s - flight.phase.start_s
    expected = (flight.phase.end_s - 75.0) / length
    assert alt.coverage == pytest.approx(expected, abs=0.02) and alt.coverage < 0.5
    text = format_tables(result)
    assert f"flight {alt.n} ({alt.coverage * 100:.0f} % of the phase; the rest: mode STABILIZE has no z loop)" in text
    full = format_tables(evaluate(_flight_log(), responses=False))
    assert "% of the phase" not in full


def test_height_table_says_when_the_altitude_estimate_departs_from_the_barometer():
    """CTUN.Alt runs away from the barometer (an altitude-estimate fault): the height error is
    against an estimate the log itself contradicts, and the height table says so."""
    from flightlog.evaluation import evaluate
    from flightlog.evaluation.tables import format_tables

    log = _flight_log()
    ctun = log.messages["CTUN"]
    t = ctun["time_s"].to_numpy()
    ctun["BarAlt"] = ctun["Alt"].to_numpy()
    drift = np.interp(t, [0, 40, 60, 120], [0, 0, -20, -20])  # the estimate sinks 20 m below the baro
    ctun["Alt"] = ctun["Alt"].to_numpy() + drift
    ctun["DAlt"] = ctun["Alt"].to_numpy() + 0.25
    text = format_tables(evaluate(log, responses=False))
    assert "alt: CTUN.Alt departs from the barometer CTUN.BarAlt by up to" in text
    assert "the error is against that estimate, which the controller tracked, not against a measured height" in text


def test_a_window_with_too_few_valid_samples_gives_no_statistic():
    """A phase that keeps a single valid sample (peterbarker__1 flight 5 land x: one sample in
    13 s) reports the error at one instant, not the phase's tracking; a few samples
    (`joeydouglas` land alt: 3 samples over 1 % of the phase) a moment of it: every statistic is
    withheld with the reason, n still counts them. Five samples give numbers."""
    t = np.arange(0, 60, 0.1)
    des = 5.0 * np.sin(t)
    log = _log({"ATT": _att(t, des, des + 0.5)})
    pair = extract(log, _spec("roll", "ATT"), NO_SETTLE)
    one = window_metrics(pair, 10.0, 10.05)
    assert one.stats.n == 1 and math.isnan(one.stats.mean_abs_error) and "one valid sample" in one.withheld
    four = window_metrics(pair, 10.0, 10.35)
    assert four.stats.n == 4 and math.isnan(four.stats.std_error) and "4 valid samples in 0.3 s" in four.withheld
    five = window_metrics(pair, 10.0, 10.45)
    assert five.stats.n == 5 and five.stats.mean_abs_error == pytest.approx(0.5) and five.withheld == ""
