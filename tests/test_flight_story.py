"""A flight's story (issue 10): ending, flags, crash windows, ground tests, aborted landings,
slow climbs, placeholders, logging gaps, a text log without time stamps — each on a synthetic
log whose truth is known by construction."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pandas as pd
import pytest

import flightlog
from flightlog.arming import armed_intervals
from flightlog.errors import UnitsWarning
from flightlog.evaluation import evaluate
from flightlog.evaluation.height import HeightParameters, height_track, nan_smooth
from flightlog.evaluation.phases import segment, segment_log
from flightlog.evaluation.response import axis_response
from flightlog.evaluation.signals import SignalParameters, extract, pair_flags, resolve
from flightlog.log import ArmingChange, Event, FlightLog, MessageFormat, ModeChange, SourceInfo
from flightlog.timegaps import isolated_stamps

from helpers import gps_timed_301_records

DT = 0.1
EV_NAMES = {10: "ARMED", 11: "DISARMED", 18: "LAND_COMPLETE", 28: "NOT_LANDED"}


def _frame(t, **cols) -> pd.DataFrame:
    d = {"TimeUS": (np.asarray(t) * 1e6).astype(np.int64)}
    d.update({k: np.broadcast_to(np.asarray(v, dtype=np.float64), np.shape(t)).copy() for k, v in cols.items()})
    d["time_s"] = np.asarray(t, dtype=np.float64)
    return pd.DataFrame(d)


def story_log(t_end: float, height, throttle, *, arm=(5.0, None), modes=(), events=(), extra=None,
              roll=None, desired_alt=None, params=None, vehicle="copter") -> FlightLog:
    """A copter log with CTUN (height, throttle), ATT (roll), arming and modes.

    ``height`` / ``throttle`` / ``roll`` / ``desired_alt`` are callables of time (s)."""
    t = np.arange(0.0, t_end, DT).round(6)
    h = height(t)
    ctun = _frame(t, ThO=throttle(t), Alt=h, DAlt=desired_alt(t) if desired_alt else h, BAlt=h)
    r = roll(t) if roll else np.zeros(t.size)
    att = _frame(t, DesRoll=np.clip(r, -30, 30), Roll=r, DesPitch=0.0, Pitch=0.0, DesYaw=90.0, Yaw=90.0)
    messages = {"CTUN": ctun, "ATT": att, **(extra or {})}
    on, off = arm
    arming = [ArmingChange(on, True, "ARM")] + ([ArmingChange(off, False, "ARM")] if off is not None else [])
    return FlightLog(messages=messages, formats={}, source=SourceInfo("story.bin", "dataflash", 0),
                     params={"MOT_THST_HOVER": 0.4, "ANGLE_MAX": 4500.0, **(params or {})},
                     modes=tuple(ModeChange(mt, num, name) for mt, num, name in modes),
                     events=tuple(Event(et, i, EV_NAMES.get(i, str(i))) for et, i in events),
                     arming=tuple(arming), vehicle=vehicle)


def ramp(*knots):
    ts, vs = zip(*knots)
    return lambda t: np.interp(t, ts, vs)


def lifting(on: float, off: float, hover: float = 0.4):
    return lambda t: np.where((t >= on) & (t < off), hover, 0.02)


def phases_of(flight):
    return {p.name: (p.start_s, p.end_s) for p in flight.phases}


# --------------------------------------------------------------------------- normal flight


def test_landed_flight_story():
    log = story_log(130, ramp((0, 0), (15, 0), (25, 10), (85, 10), (105, 0), (130, 0)), lifting(14.5, 106.0),
                    arm=(10.0, 110.0))
    (flight,) = segment(log)
    assert flight.ending == "landed" and flight.crash_window is None
    assert flight.liftoff_s == pytest.approx(15.0, abs=0.3)
    assert flight.touchdown_s == pytest.approx(105.0, abs=1.0)  # the 2 s smoothing rounds the stop
    ph = phases_of(flight)
    assert ph["takeoff"][1] == pytest.approx(25.0, abs=1.5) and ph["land"][0] == pytest.approx(85.0, abs=1.5)


# --------------------------------------------------------------------------- aborted landing


def test_aborted_land_opens_no_land_phase():
    """LAND at 102 s, left for ALT_HOLD at 115 s, LOITER, RTL climbs to 15 m, final descent from
    238 s to touchdown at 268 s: land is the final descent, not 102-276 s."""
    height = ramp((0, 0), (15, 0), (25, 10), (102, 10), (112, 6), (115, 6), (150, 6), (160, 15), (238, 15),
                  (268, 0), (290, 0))
    modes = [(1.0, 2, "ALT_HOLD"), (102.0, 9, "LAND"), (115.0, 2, "ALT_HOLD"), (130.0, 5, "LOITER"),
             (150.0, 6, "RTL")]
    log = story_log(290, height, lifting(14.5, 268.5), arm=(10.0, 276.0), modes=modes)
    (flight,) = segment(log)
    land = flight.phase("land")
    assert land.start_s == pytest.approx(238.0, abs=2.0), land
    assert flight.ending == "landed" and flight.touchdown_s == pytest.approx(268.0, abs=0.6)
    aborted = [f for f in flight.flags if f.kind == "aborted_land"]
    assert len(aborted) == 1 and (aborted[0].start_s, aborted[0].end_s) == (102.0, 115.0)
    assert "LAND entered at 102.0 s and left for ALT_HOLD" in aborted[0].message


def test_land_mode_held_to_touchdown_starts_land():
    height = ramp((0, 0), (15, 0), (25, 10), (85, 10), (105, 0), (130, 0))
    log = story_log(130, height, lifting(14.5, 106.0), arm=(10.0, 110.0), modes=[(1.0, 5, "LOITER"), (70.0, 9, "LAND")])
    land = segment(log)[0].phase("land")
    assert land.start_s == pytest.approx(70.0) and "held until touchdown" in land.start_reason


# --------------------------------------------------------------------------- crash


def test_flip_is_a_crash_window_in_no_phase():
    """Flip at 60 s (roll to 178 deg and lying inverted), ERR 12/1 CRASH_CHECK at 64 s, disarm."""
    height = ramp((0, 0), (15, 0), (25, 10), (60, 10), (62, 0), (70, 0))
    roll = ramp((0, 0), (59.5, 0), (60.5, 178), (70, 178))
    err = pd.DataFrame({"Subsys": np.array([12], np.uint8), "ECode": np.array([1], np.uint8), "time_s": [64.0]})
    log = story_log(70, height, lifting(14.5, 64.0), arm=(10.0, 64.0), roll=roll, extra={"ERR": err})
    (flight,) = segment(log)
    assert flight.ending == "crash"
    cw = flight.crash_window
    assert cw.start_s == pytest.approx(59.7, abs=0.5) and cw.end_s == 64.0
    assert [p.name for p in flight.phases] == ["takeoff", "flight"]
    assert flight.phases[-1].end_s == pytest.approx(cw.start_s)
    assert any(f.kind == "crash" for f in flight.flags)
    assert any(f.kind == "err" and "CRASH_CHECK: CRASH_CHECK_CRASH" in f.message for f in flight.flags)
    # the crash window is excluded from every pair, with its reason
    ev = evaluate(log)
    pair = ev.pair("roll")
    inside = (pair.time_s >= cw.start_s) & (pair.time_s < cw.end_s)
    assert inside.any() and not pair.valid[inside].any()
    assert any(iv.reason.startswith("crash:") for iv in pair.excluded)
    assert ev.flights[0].phase("flight").axis("roll").stats.max_abs_error < 31  # the flip is not scored
    assert ev.to_dict()["flights"][0]["ending"] == "crash"


def _diverging_att(t_end: float, onset_s: float, seed: int = 0) -> pd.DataFrame:
    """ATT tracking a +-5 deg roll manoeuvre within 0.3 deg (noise) until ``onset_s``, then the roll
    departing from its target as 40 (t - onset)^2 deg (1 deg 0.16 s later, 30 deg after 0.87 s)
    and lying inverted from there (178 deg)."""
    t = np.arange(0.0, t_end, DT).round(6)
    target = 5.0 * np.sin(2 * np.pi * t / 8.0)
    rng = np.random.default_rng(seed)
    roll = target + rng.normal(0.0, 0.3, t.size) + np.where(t > onset_s, 40.0 * (t - onset_s) ** 2, 0.0)
    return _frame(t, DesRoll=target, Roll=np.minimum(roll, 178.0), DesPitch=0.0, Pitch=0.0, DesYaw=90.0, Yaw=90.0)


def test_crash_window_starts_where_the_error_left_normal_tracking():
    """The error passes 30 deg (crash_check's level) 0.87 s after the divergence began; the crash
    window (and so the scoring and the replay) starts where it rose out of the flight's normal
    tracking, at the divergence."""
    height = ramp((0, 0), (15, 0), (25, 10), (62, 10), (63, 0), (70, 0))
    err = pd.DataFrame({"Subsys": np.array([12], np.uint8), "ECode": np.array([1], np.uint8), "time_s": [64.0]})
    log = story_log(70, height, lifting(14.5, 64.0), arm=(10.0, 64.0),
                    extra={"ERR": err, "ATT": _diverging_att(70, 60.0)})
    (flight,) = segment(log)
    assert flight.ending == "crash"
    assert 60.0 <= flight.crash_window.start_s <= 60.3  # the 30-deg crossing is at 60.87 s
    assert flight.phases[-1].name == "flight" and flight.phases[-1].end_s == pytest.approx(flight.crash_window.start_s)
    roll = evaluate(log).flights[0].phase("flight").axis("roll").stats
    assert roll.max_abs_error < 2.0  # the divergence is not scored as tracking


def test_loss_of_control_during_the_climb_leaves_only_a_takeoff():
    """Control is lost at 22 s while still climbing at 1 m/s: there is no flight phase."""
    height = ramp((0, 0), (15, 0), (22, 7), (23, 5), (24, 0), (30, 0))
    err = pd.DataFrame({"Subsys": np.array([12], np.uint8), "ECode": np.array([1], np.uint8), "time_s": [25.0]})
    log = story_log(30, height, lifting(14.5, 25.0), arm=(10.0, 25.0),
                    extra={"ERR": err, "ATT": _diverging_att(30, 22.0)})
    (flight,) = segment(log)
    assert flight.ending == "crash" and 22.0 <= flight.crash_window.start_s <= 22.3
    (takeoff,) = flight.phases
    assert takeoff.name == "takeoff" and takeoff.end_s == pytest.approx(flight.crash_window.start_s)
    assert "before the climb levelled off" in takeoff.end_reason


def _diverging_att_31(t_end: float, onset_s: float, nav_from_s: float, seed: int = 0) -> dict[str, pd.DataFrame]:
    """The divergence of :func:`_diverging_att` in a 3.0/3.1 log: ATT has the pilot's stick
    (RollIn/PitchIn), the target in manual modes; from ``nav_from_s`` (a navigation mode) the stick
    is centred and the loop follows NTUN.DRol/DPit."""
    d = _diverging_att(t_end, onset_s, seed)
    t = d["time_s"].to_numpy()
    nav = t >= nav_from_s
    att = _frame(t, RollIn=np.where(nav, 0.0, d["DesRoll"]), Roll=d["Roll"], PitchIn=0.0, Pitch=0.0,
                 YawIn=0.0, Yaw=90.0, NavYaw=90.0)
    ntun = _frame(t, DRol=d["DesRoll"], DPit=0.0)
    return {"ATT": att, "NTUN": ntun}


def test_crash_onset_on_a_31_log_follows_the_navigation_target():
    """3.1 (ATT.RollIn/PitchIn, no DesRoll): RTL entered on a failsafe at 59.5 s, the roll departs
    from NTUN.DRol at 60 s, half a second into the mode; the crash window starts at the divergence,
    not where the roll passes the lean limit (61.4 s). Before RTL the stick is the target."""
    height = ramp((0, 0), (15, 0), (25, 10), (62, 10), (63, 0), (70, 0))
    err = pd.DataFrame({"Subsys": np.array([12], np.uint8), "ECode": np.array([1], np.uint8), "time_s": [64.0]})
    log = story_log(70, height, lifting(14.5, 64.0), arm=(10.0, 64.0),
                    modes=[(1.0, 0, "STABILIZE"), (59.5, 6, "RTL")],
                    extra={"ERR": err, **_diverging_att_31(70, 60.0, 59.5)})
    assert "DesRoll" not in log.table("ATT").columns
    (flight,) = segment(log)
    assert flight.ending == "crash"
    assert 60.0 <= flight.crash_window.start_s <= 60.3
    # without NTUN the RTL target is not logged: no error to trace, the lean-limit crossing stands
    no_nav = story_log(70, height, lifting(14.5, 64.0), arm=(10.0, 64.0),
                       modes=[(1.0, 0, "STABILIZE"), (59.5, 6, "RTL")],
                       extra={"ERR": err, "ATT": _diverging_att_31(70, 60.0, 59.5)["ATT"]})
    (flight,) = segment(no_nav)
    assert flight.crash_window.start_s == pytest.approx(61.4, abs=0.15)


def _imu(t_end: float, impact_s: float, falling=lambda t: np.zeros(np.shape(t), dtype=bool)) -> pd.DataFrame:
    """IMU at 1 g (0 g while ``falling``), 7 g more at ``impact_s``."""
    t = np.arange(0.0, t_end, DT / 2).round(6)
    g = np.where(falling(t), 0.0, 1.0) + np.where(np.abs(t - impact_s) < 0.03, 7.0, 0.0)
    return _frame(t, AccX=0.0, AccY=0.0, AccZ=-9.80665 * g)


def _free_fall(start_s: float, h0_m: float, v0_mps: float = 0.0):
    """Height falling from ``h0_m`` at ``start_s``, descending at ``v0_mps`` then in free fall, to
    the ground; and the time it hits."""
    hit_s = start_s + (-v0_mps + math.sqrt(v0_mps ** 2 + 2 * 9.80665 * h0_m)) / 9.80665
    return (lambda t: np.maximum(h0_m - v0_mps * (t - start_s) - 4.903 * (t - start_s) ** 2, 0.0)), hit_s


def test_fall_without_attitude_error_starts_where_the_descent_left_normal_flight():
    """Level hover at 20 m, thrust lost at 60 s (no attitude error, no ERR): the free fall hits at
    62.0 s. The crash window starts where the descent passed the fastest one the vehicle commands
    (no parameters: 2.5 m/s, + 1 m/s), not at the impact; no CTUN.CRt, so on the height track's
    climb rate, whose 2 s centred smoothing puts it 0.3 s into the fall."""
    fall, hit_s = _free_fall(60.0, 20.0)
    height = lambda t: np.where(t < 60.0, ramp((0, 0), (15, 0), (25, 20), (60, 20))(t), fall(t))  # noqa: E731
    log = story_log(70, height, lifting(14.5, 64.0), arm=(10.0, None),
                    extra={"IMU": _imu(70, hit_s, lambda t: (t >= 60.0) & (t < hit_s))})
    (flight,) = segment(log)
    assert flight.ending == "crash" and "impact" in flight.ending_reason
    assert 60.0 <= flight.crash_window.start_s <= 60.5  # the impact is at 62.0 s
    assert flight.phases[-1].name == "flight" and flight.phases[-1].end_s == pytest.approx(flight.crash_window.start_s)


def test_a_commanded_fast_descent_is_not_the_fall():
    """AUTO: a descent commanded at 4 m/s (CTUN.DCRt, faster than the default limit) from 30 m at
    50 s; thrust lost at 55 s at 10 m: the fall starts where the descent (CTUN.CRt) left the
    commanded one by 1 m/s (55.1 s), not at the start of the commanded descent (50 s) nor at the
    impact (56.1 s)."""
    fall, hit_s = _free_fall(55.0, 10.0, 4.0)
    height = lambda t: np.where(t < 55.0, ramp((0, 0), (15, 0), (25, 30), (50, 30), (55, 10))(t), fall(t))  # noqa: E731
    t = np.arange(0.0, 70, DT).round(6)
    target_climb = np.where((t >= 50.0) & (t < hit_s), -400.0, 0.0)
    ctun = _frame(t, ThO=lifting(14.5, 60.0)(t), Alt=height(t), DAlt=height(t), BAlt=height(t),
                  DCRt=target_climb, CRt=np.gradient(height(t), DT) * 100.0)
    log = story_log(70, height, lifting(14.5, 60.0), arm=(10.0, None), modes=[(1.0, 3, "AUTO")],
                    extra={"CTUN": ctun, "IMU": _imu(70, hit_s, lambda t: (t >= 55.0) & (t < hit_s))})
    (flight,) = segment(log)
    assert flight.ending == "crash"
    assert 55.0 <= flight.crash_window.start_s <= 55.3


def test_descent_limit_from_the_parameters():
    from flightlog.evaluation.crash import descent_limit_mps

    assert descent_limit_mps({"PILOT_SPEED_DN": 0.0, "PILOT_SPEED_UP": 250.0, "WPNAV_SPEED_DN": 150.0,
                              "LAND_SPEED": 50.0}, 2.5) == (2.5, "PILOT_SPEED_UP (PILOT_SPEED_DN = 0)")
    assert descent_limit_mps({"PILOT_VELZ_MAX": 250.0, "WPNAV_SPEED_DN": 300.0}, 2.5) == (3.0, "WPNAV_SPEED_DN")
    assert descent_limit_mps({"LAND_SPEED_HIGH": 0.0}, 2.5) == (2.5, "default")


def test_acro_flip_that_recovers_is_no_crash():
    height = ramp((0, 0), (15, 0), (25, 10), (85, 10), (105, 0), (130, 0))
    roll = ramp((0, 0), (50, 0), (50.5, 180), (51, 360), (51.01, 0), (130, 0))
    log = story_log(130, height, lifting(14.5, 106.0), arm=(10.0, 110.0), roll=lambda t: ((roll(t) + 180) % 360) - 180,
                    modes=[(1.0, 2, "ALT_HOLD"), (45.0, 1, "ACRO"), (55.0, 2, "ALT_HOLD")])
    (flight,) = segment(log)
    assert flight.ending == "landed" and flight.crash_window is None


def test_disarmed_in_the_air():
    height = ramp((0, 0), (15, 0), (25, 10), (60, 10))
    log = story_log(60.05, height, lifting(14.5, 70.0), arm=(10.0, 60.0))
    (flight,) = segment(log)
    assert flight.ending == "disarmed_in_air" and "still in the air" in flight.ending_reason


def test_log_ends_in_the_air():
    height = ramp((0, 0), (15, 0), (25, 10), (60, 10))
    log = story_log(60, height, lifting(14.5, 70.0), arm=(10.0, None))
    (flight,) = segment(log)
    assert flight.ending == "log_end" and math.isnan(flight.touchdown_s)
    assert [p.name for p in flight.phases] == ["takeoff", "flight"] and flight.phase("land") is None  # no landing
    assert flight.phases[-1].end_s == pytest.approx(flight.end_s)


def test_a_climb_straight_into_the_descent_has_no_flight_phase():
    """Up to 10 m and straight down again: takeoff ends at the top, land starts there, and there
    is no zero-length flight phase between them."""
    height = ramp((0, 0), (15, 0), (25, 10), (35, 0), (50, 0))
    log = story_log(50, height, lifting(14.5, 36.0), arm=(10.0, 45.0))
    (flight,) = segment(log)
    names = [p.name for p in flight.phases]
    assert "flight" not in names and names[0] == "takeoff" and names[-1] == "land"
    assert all(p.end_s > p.start_s for p in flight.phases)


# --------------------------------------------------------------------------- ground tests


def test_height_change_without_lift_is_sensor_drift():
    """Armed, motors at idle (ThO <= 0.07), baro/EKF height swinging -6..+3 m: no flight."""
    height = ramp((0, 0), (20, -6), (40, 3), (60, -2), (80, 0))
    log = story_log(80, height, lambda t: 0.05 + 0.02 * np.sin(t), arm=(5.0, 75.0))
    seg = segment_log(log)
    assert seg.flights == ()
    (gt,) = [f for f in seg.flags if f.kind == "ground_test"]
    assert (gt.start_s, gt.end_s) == (5.0, 75.0) and "sensor drift" in gt.message


def test_lift_without_a_rise_is_a_ground_test():
    log = story_log(60, lambda t: 0.02 * np.sin(t), lifting(20.0, 30.0), arm=(5.0, 55.0))
    seg = segment_log(log)
    assert seg.flights == ()
    assert any(f.kind == "ground_test" and "rose only" in f.message and "above the ground level" in f.message for f in seg.flags)


# --------------------------------------------------------------------------- slow climb


def test_slow_climb_ends_where_it_levels_off():
    """Liftoff at 15 s to 1 m, then a slow climb at 0.1 m/s to 5 m (55 s), hover: the fixed 0.3 m/s
    threshold would have ended the takeoff at once."""
    height = ramp((0, 0), (15, 0), (17, 1), (57, 5), (120, 5), (135, 0), (150, 0))
    log = story_log(150, height, lifting(14.5, 135.5), arm=(10.0, 140.0))
    (flight,) = segment(log)
    assert flight.phase("takeoff").end_s == pytest.approx(57.0, abs=2.0)
    assert flight.phase("land").start_s == pytest.approx(120.0, abs=2.0)


def test_slow_descent_is_found():
    height = ramp((0, 0), (15, 0), (25, 10), (60, 10), (160, 0), (170, 0))  # 0.1 m/s
    log = story_log(170, height, lifting(14.5, 160.5), arm=(10.0, 165.0))
    assert segment(log)[0].phase("land").start_s == pytest.approx(60.0, abs=2.0)


def test_hops_in_one_armed_interval_are_one_flight():
    height = ramp((0, 0), (15, 0), (25, 10), (85, 10), (105, 0), (150, 0), (160, 10), (200, 10), (220, 0), (240, 0))
    throttle = lambda t: np.where(((t >= 14.5) & (t < 105.5)) | ((t >= 149.5) & (t < 220.5)), 0.4, 0.02)  # noqa: E731
    log = story_log(240, height, throttle, arm=(10.0, 230.0))
    (flight,) = segment(log)
    (ground,) = flight.ground_windows
    assert ground.start_s == pytest.approx(106.0, abs=1.0) and ground.end_s == pytest.approx(149.0, abs=1.0)
    assert any(f.kind == "touch_and_go" for f in flight.flags)
    assert flight.phase("land").start_s == pytest.approx(200.0, abs=2.0)
    pair = evaluate(log).pair("roll")
    inside = (pair.time_s >= ground.start_s) & (pair.time_s < ground.end_s)
    assert not pair.valid[inside].any()


# --------------------------------------------------------------------------- placeholders


def test_rtl_final_descent_placeholder_is_excluded():
    """3.1 RTL final descent: CTUN.DAlt logged as exactly 0 while descending from 15 m."""
    height = ramp((0, 0), (15, 0), (30, 15), (100, 15), (130, 0), (140, 0))
    des = lambda t: np.where(t < 102, height(t) + 0.2, 0.0)  # noqa: E731  (the placeholder from 102 s)
    log = story_log(140, height, lifting(14.5, 130.5), arm=(10.0, 135.0), desired_alt=des,
                    modes=[(1.0, 2, "ALT_HOLD"), (90.0, 6, "RTL")])
    ev = evaluate(log)
    land = ev.flights[0].phase("land").axis("alt")
    assert land.stats.n >= 5  # the real target's first seconds of the descent
    assert land.stats.mean_abs_error == pytest.approx(0.2, abs=1e-6)  # only the real target is scored
    assert any(iv.reason.startswith("placeholder: CTUN.DAlt logged as exactly 0") for iv in land.excluded)
    assert any(f.kind == "placeholder_setpoint" for f in ev.flights[0].flags)


def test_31_attitude_target_in_navigation_modes():
    """3.1 ATT.RollIn is the pilot's stick; in RTL the loop follows NTUN.DRol."""
    t = np.arange(0, 40, DT).round(6)
    att = _frame(t, RollIn=np.where(t < 20, 3.0, 0.0), Roll=np.where(t < 20, 2.0, 9.0), PitchIn=0.0, Pitch=0.0,
                 YawIn=0.0, Yaw=10.0, NavYaw=10.0)
    ntun = _frame(t[t >= 20], DRol=10.0, DPit=0.0)
    modes = (ModeChange(0.0, 0, "STABILIZE"), ModeChange(20.0, 6, "RTL"))
    log = FlightLog(messages={"ATT": att, "NTUN": ntun}, formats={}, source=SourceInfo("a.log", "text", 0),
                    modes=modes, vehicle="copter")
    pair = extract(log, resolve(log, "roll"), SignalParameters(mode_settle_s=0.0))
    np.testing.assert_allclose(pair.error[t < 20], 1.0)  # stick 3 vs roll 2
    np.testing.assert_allclose(pair.error[t >= 20], 1.0)  # NTUN.DRol 10 vs roll 9, not the stick's 0
    no_nav = FlightLog(messages={"ATT": att}, formats={}, source=log.source, modes=modes, vehicle="copter")
    pair = extract(no_nav, resolve(no_nav, "roll"), SignalParameters(mode_settle_s=0.0))
    assert not pair.valid[t >= 20].any() and pair.valid[t < 20].all()
    assert any("pilot's stick" in iv.reason for iv in pair.excluded)


# --------------------------------------------------------------------------- logging gaps, written


def _gap_frames():
    """A 3.2-style log: untimed EV and MODE; flight 1 (arm 5 s, disarm not logged), logging stops
    at 60 s, resumes at arming at 82 s, flight 2."""
    t1 = np.arange(0.0, 60.0, DT).round(6)
    t2 = np.arange(82.0, 140.0, DT).round(6)
    t = np.concatenate([t1, t2])
    h = np.interp(t, [0, 10, 20, 45, 55, 60, 82, 90, 100, 125, 133, 140], [0, 0, 8, 8, 0, 0, 0, 0, 8, 8, 0, 0])
    thr = np.where(((t >= 9.5) & (t < 55.5)) | ((t >= 89.5) & (t < 133.5)), 400, 0).astype(np.int16)
    f32 = lambda v: np.asarray(v, dtype=np.float32)  # noqa: E731
    ms = (t * 1000).astype(np.int64)
    ctun = pd.DataFrame({"TimeMS": ms.astype(np.uint32), "ThrOut": thr, "DAlt": f32(h), "Alt": f32(h),
                         "time_s": t})
    att = pd.DataFrame({"TimeMS": ms.astype(np.uint32), "DesRoll": f32(np.zeros(t.size)),
                        "Roll": f32(np.zeros(t.size)), "time_s": t})
    # untimed records: the ARMED of flight 2 is written when logging resumes, just after the gap
    ev = pd.DataFrame({"Id": np.array([10, 10], np.uint8), "time_s": np.array([5.0, 82.0 - 0.001])})
    mode = pd.DataFrame({"Mode": np.array([0, 0], np.uint8), "ThrCrs": np.array([0, 0], np.int16),
                         "time_s": np.array([1.0, 82.0 - 0.0005])})
    msg = pd.DataFrame({"TimeMS": np.array([0], np.uint32), "Message": ["ArduCopter V3.2.1 (36b405fb)"],
                        "time_s": np.array([0.0])})
    formats = {"CTUN": MessageFormat("CTUN", 4, "Ihff", ("TimeMS", "ThrOut", "DAlt", "Alt")),
               "ATT": MessageFormat("ATT", 1, "Icc", ("TimeMS", "DesRoll", "Roll")),
               "EV": MessageFormat("EV", 10, "B", ("Id",)),
               "MODE": MessageFormat("MODE", 11, "Mh", ("Mode", "ThrCrs")),
               "MSG": MessageFormat("MSG", 12, "IZ", ("TimeMS", "Message"))}
    return {"CTUN": ctun, "ATT": att, "EV": ev, "MODE": mode, "MSG": msg}, formats


def test_logging_gap_is_an_issue_and_arming_takes_the_resumption_time(tmp_path):
    from flightlog.formats.dataflash_writer import write_dataflash

    frames, formats = _gap_frames()
    path = tmp_path / "gap.bin"
    write_dataflash(path, frames, formats)
    log = flightlog.read(path)
    gaps = [i for i in log.issues if i.kind == "logging_gap"]
    assert len(gaps) == 1 and "no record for 22.1 s (59.90-82.00 s" in gaps[0].message
    assert "take its time, 82.00 s" in gaps[0].message
    assert [round(e.time_s, 2) for e in log.events] == [5.0, 82.0]
    assert [round(m.time_s, 2) for m in log.modes] == [1.0]  # the same mode, logged again at arming
    # the re-arm implies the unlogged disarm where logging stopped, not 22 s later
    assert [(round(i.start_s, 2), round(i.end_s, 2)) for i in armed_intervals(log)] == [(5.0, 59.9), (82.0, 139.9)]
    flights = segment(log)
    assert [round(f.start_s, 1) for f in flights] == [5.0, 82.0]
    assert flights[1].liftoff_s == pytest.approx(90.0, abs=0.5)
    track = height_track(log)
    inside = (track.time_s > 60.0) & (track.time_s < 82.0)
    assert not np.isfinite(track.height_m[inside]).any()  # nothing interpolated across the gap
    assert any(f.kind == "logging_gap" for f in segment_log(log).flags)


# --------------------------------------------------------------------------- text log without time


def write_301_text_log(path):
    """An ArduCopter 3.0.1-style text log: the firmware banner before the first FMT, no TimeMS in
    any record; GPS at 5 Hz carries GPS time of week (ms). Armed at 20 s of GPS time, liftoff at
    30 s, climb to 42 m by 60 s, hover, descend 150-185 s, touchdown 185 s, disarm 190 s."""
    lines = ["ArduCopter V3.0.1", "Free RAM: 1500", "APM 2",
             "FMT, 128, 89, FMT, BBnNZ, Type,Length,Name,Format,Columns",
             "FMT, 130, 39, GPS, BIBcLLeeEe, Status,Time,NSats,HDop,Lat,Lng,RelAlt,Alt,Spd,GCrs",
             "FMT, 1, 17, ATT, ccccCC, RollIn,Roll,PitchIn,Pitch,YawIn,Yaw",
             "FMT, 4, 21, CTUN, hcefchhhh, ThrIn,SonAlt,BarAlt,WPAlt,NavThr,AngBst,CRate,ThrOut,DCRate",
             "FMT, 10, 4, EV, B, Id",
             "FMT, 11, 5, MODE, Mh, Mode,ThrCrs"]
    height = ramp((0, 0), (30, 0), (60, 42), (150, 42), (185, 0), (200, 0))
    lines.append("MODE, STABILIZE, 0")
    lines += gps_timed_301_records(200.0, 20.0, 190.0,
                                   lambda t: (height(t), 0.0, 450.0 if 30.0 <= t < 185.0 else 0.0))
    path.write_text("\r\n".join(lines) + "\r\n")
    return path


def test_text_log_without_timestamps_gets_gps_time_and_firmware(tmp_path):
    log = flightlog.read(write_301_text_log(tmp_path / "log301.log"))
    assert log.firmware is not None and log.firmware.version == "3.0.1" and log.vehicle == "copter"
    assert any(i.kind == "time" and "seconds since the first GPS record" in i.message for i in log.issues)
    t = log.messages["CTUN"]["time_s"].to_numpy()
    assert np.isfinite(t).all() and t[0] == 0.0 and t[-1] == pytest.approx(199.8, abs=0.01)
    assert [(e.id, round(e.time_s, 1)) for e in log.events] == [(10, 19.8), (11, 189.8)]
    (flight,) = segment(log)
    assert flight.ending == "landed"
    assert flight.liftoff_s == pytest.approx(30.0, abs=0.6) and flight.touchdown_s == pytest.approx(185.0, abs=1.0)
    assert flight.phase("takeoff").end_s == pytest.approx(60.0, abs=2.0)


# --------------------------------------------------------------------------- robustness


def test_corrupted_time_stamp_makes_no_huge_grid():
    """One CTUN TimeUS of 2**43 us: an isolated stamp, not a 10**8-point grid (MemoryError before)."""
    log = story_log(130, ramp((0, 0), (15, 0), (25, 10), (85, 10), (105, 0), (130, 0)), lifting(14.5, 106.0),
                    arm=(10.0, 110.0))
    ctun = log.messages["CTUN"].copy()
    ctun.loc[500, "time_s"] = 2.0 ** 43 / 1e6
    bad = FlightLog(messages={**log.messages, "CTUN": ctun}, formats={}, source=log.source, params=log.params,
                    arming=log.arming, vehicle="copter")
    assert isolated_stamps(ctun["time_s"].to_numpy()).sum() == 1
    track = height_track(bad)
    assert track.time_s.size < 2000 and track.time_s.max() < 200
    (flight,) = segment(bad)
    assert flight.ending == "landed"
    ev = evaluate(bad)
    assert ev.flights and ev.pair("alt").valid.sum() > 0


@pytest.mark.parametrize("n", [0, 1, 2, 5, 30])
def test_smoothing_any_length(n):
    values = np.arange(float(n))
    out = nan_smooth(values, 20)
    assert out.shape == values.shape
    if n:
        assert np.isfinite(out).all() and out.mean() == pytest.approx(values.mean(), abs=n)


def test_short_and_single_sample_signals():
    t = np.array([10.0])
    log = FlightLog(messages={"CTUN": _frame(t, ThO=0.4, Alt=1.0, DAlt=1.0)}, formats={},
                    source=SourceInfo("one.bin", "dataflash", 0), arming=(ArmingChange(9.0, True, "ARM"),),
                    vehicle="copter")
    assert height_track(log, HeightParameters()) is None
    assert segment_log(log).flights == ()
    ev = evaluate(log)
    assert ev.flights == () and ev.pair("alt").time_s.size == 1


# --------------------------------------------------------------------------- units, rates, gates


def test_rate_units_per_generation_and_unknown_units_warn():
    from flightlog.ardupilot import Firmware

    t = np.arange(0, 5, DT)
    rate = _frame(t, RDes=1000.0, R=900.0, PDes=0.0, P=0.0, YDes=0.0, Y=0.0)
    fw33 = Firmware("APM:Copter V3.3-dev (ae3192b8)", "copter", "3.3", 3, 3)
    fw34 = Firmware("APM:Copter V3.4-rc2 (f46a31d0)", "copter", "3.4", 3, 4)
    src = SourceInfo("r.bin", "dataflash", 0)
    log33 = FlightLog(messages={"RATE": rate}, formats={}, source=src, firmware=fw33, vehicle="copter")
    log34 = FlightLog(messages={"RATE": rate}, formats={}, source=src, firmware=fw34, vehicle="copter")
    assert log33.si("RATE", "R")[0] == pytest.approx(9.0)  # centidegrees/s in 3.3
    assert log34.si("RATE", "R")[0] == pytest.approx(900.0)
    assert resolve(log33, "roll_rate").scale == pytest.approx(0.01)
    assert resolve(log34, "roll_rate").scale == 1.0
    unknown = FlightLog(messages={"RATE": rate}, formats={}, source=src, vehicle="copter")
    with pytest.warns(UnitsWarning, match=r"RATE.R unknown \(no FMTU/MULT in the log, firmware unknown\)"):
        unknown.si("RATE", "R")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        log34.si("RATE", "R")


def test_low_rate_pairs_are_flagged():
    t = np.arange(0, 60, 1 / 1.3)
    ta = {"time_boot_ms": t * 1000, "sysid": 1, "compid": 1}
    att = pd.DataFrame({**ta, "roll": 0.0, "pitch": 0.0, "yaw": 0.0, "time_s": t})
    nav = pd.DataFrame({**ta, "nav_roll": 1.0, "nav_pitch": 0.0, "nav_bearing": 0.0, "time_s": t})
    log = FlightLog(messages={"ATTITUDE": att, "NAV_CONTROLLER_OUTPUT": nav}, formats={},
                    source=SourceInfo("t.tlog", "tlog", 0), vehicle="copter")
    pair = extract(log, resolve(log, "roll"))
    flags = [f for f in pair_flags({"roll": pair}) if f.kind == "low_rate"]
    assert len(flags) == 1 and "at 1.3 Hz" in flags[0].message


def test_noise_gets_no_bandwidth():
    rng = np.random.default_rng(3)
    t = np.arange(0, 120, 0.1)
    des = rng.normal(0, 1, t.size)
    act = rng.normal(0, 1, t.size)  # unrelated to the target: coherence ~0
    log = FlightLog(messages={"ATT": _frame(t, DesRoll=des, Roll=act, DesPitch=0.0, Pitch=0.0, DesYaw=0.0, Yaw=0.0)},
                    formats={}, source=SourceInfo("n.bin", "dataflash", 0), vehicle="copter")
    pair = extract(log, resolve(log, "roll"), SignalParameters(mode_settle_s=0))
    r = axis_response(pair, 0, 120)
    assert r.bandwidth_hz is None and r.to_dict()["bandwidth_hz"] is None
    assert "not enough excitation (coherence" in r.note or "gain stays above" in r.note


def test_a_position_held_at_zero_is_a_real_target_a_velocity_of_zero_through_climbs_is_not():
    """Target exactly 0 throughout: a position the vehicle holds around 0 (a pipe's centre line) is
    a target it tracks; the same target while the vehicle sits 3 m away, or a climb-rate target of
    0 through climbs and descents, is a placeholder."""
    from types import SimpleNamespace

    from flightlog.evaluation.signals import DEFAULT_SIGNAL_PARAMETERS, _placeholders

    rng = np.random.default_rng(3)
    t = np.arange(0.0, 200.0, 0.1)
    active = np.ones(t.size, dtype=bool)
    zero = np.zeros(t.size)
    y = SimpleNamespace(unit="m", loop="xy", desired="PSCE.TPE", actual="PSCE.PE")
    climb = SimpleNamespace(unit="m/s", loop="z", desired="CTUN.DCRt", actual="CTUN.CRt")
    held = rng.normal(0.0, 0.3, t.size)  # std 0.3 m, median |y| 0.2 m
    assert _placeholders(y, t, zero, held, active, DEFAULT_SIGNAL_PARAMETERS) == []
    away = _placeholders(y, t, zero, held + 3.0, active, DEFAULT_SIGNAL_PARAMETERS)
    assert len(away) == 1 and "exactly 0 throughout" in away[0].reason
    rate = 0.8 * np.sin(2 * np.pi * t / 60.0)  # climbs and descents around 0
    (iv,) = _placeholders(climb, t, zero, rate, active, DEFAULT_SIGNAL_PARAMETERS)
    assert "CTUN.DCRt is exactly 0 throughout" in iv.reason


def _telemetry_log(rate_hz: float) -> FlightLog:
    """A tlog's attitude at ``rate_hz``: roll 2 deg against a nav_roll target of 3 deg for 60 s."""
    t = np.arange(0, 60, 1 / rate_hz)
    ta = {"time_boot_ms": t * 1000, "sysid": 1, "compid": 1}
    att = pd.DataFrame({**ta, "roll": np.radians(2.0), "pitch": 0.0, "yaw": 0.0, "time_s": t})
    nav = pd.DataFrame({**ta, "nav_roll": 3.0, "nav_pitch": 0.0, "nav_bearing": 0.0, "time_s": t})
    return FlightLog(messages={"ATTITUDE": att, "NAV_CONTROLLER_OUTPUT": nav}, formats={},
                     source=SourceInfo("t.tlog", "tlog", 0), vehicle="copter")


def test_a_low_rate_pair_gets_no_number_only_the_reason():
    """1.3 Hz telemetry attitude: the low_rate flag says the samples cannot resolve the loop, so
    the tables and the JSON give no statistic for it (n still counts the samples), with the
    reason; the same pair at 10 Hz is scored."""
    from flightlog.evaluation.tables import format_tables

    slow = evaluate(_telemetry_log(1.3), overrides="takeoff=1:10,flight=10:50,land=50:59", responses=False)
    m = slow.flights[0].phase("flight").axis("roll")
    assert m.n > 40 and math.isnan(m.stats.mean_abs_error) and math.isnan(m.stats.std_error)
    assert "at 1.3 Hz: too slow to resolve the attitude loop" in m.withheld
    d = m.to_dict()
    assert d["withheld"] == m.withheld and d["mean_abs_error"] != d["mean_abs_error"]
    text = format_tables(slow)
    assert "roll: no number in takeoff, flight, land: NAV_CONTROLLER_OUTPUT.nav_roll vs ATTITUDE.roll at 1.3 Hz" in text
    fast = evaluate(_telemetry_log(10.0), overrides="takeoff=1:10,flight=10:50,land=50:59", responses=False)
    m = fast.flights[0].phase("flight").axis("roll")
    assert m.stats.mean_abs_error == pytest.approx(1.0) and m.withheld == ""


def test_the_report_says_why_a_low_rate_cell_is_empty():
    """The report's Tables I-III give the same reason as the terminal tables for a cell with
    samples but no number (a 1.3 Hz telemetry attitude pair)."""
    from flightlog.app.report.context import paper_tables

    ev = evaluate(_telemetry_log(1.3), overrides="takeoff=1:10,flight=10:50,land=50:59", responses=False)
    table3 = next(t for t in paper_tables(ev.flights[0], log_format="tlog") if t["key"] == "table3")
    assert all(r["mean_abs_error"] is None for r in table3["rows"])
    assert "roll: no number: NAV_CONTROLLER_OUTPUT.nav_roll vs ATTITUDE.roll at 1.3 Hz" in table3["note"]


def test_climb_rate_that_contradicts_the_altitude_is_flagged_and_not_scored():
    """A flight that holds 10 m perfectly (CTUN.DCRt = the true climb rate), whose logged climb rate
    CTUN.CRt reads 1.5 m/s too low for 5 s at the hover (50-55 s) while CTUN.Alt stays flat (the
    2014-10-09 fault): an ``ekf`` flag names both fields and the size, and the climb tracking
    error, which is truly 0, is not scored on the bias."""
    height = ramp((0, 0), (15, 0), (25, 10), (85, 10), (105, 0), (130, 0))
    t = np.arange(0.0, 130, DT).round(6)
    true_climb = np.interp(t, [0, 15, 15.001, 25, 25.001, 85, 85.001, 105, 105.001, 130],
                           [0, 0, 1.0, 1.0, 0, 0, -0.5, -0.5, 0, 0])
    logged = true_climb - np.where((t >= 50.0) & (t < 55.0), 1.5, 0.0)
    h = height(t)
    ctun = _frame(t, ThO=lifting(14.5, 106.0)(t), Alt=h, DAlt=h, BAlt=h, DCRt=100 * true_climb, CRt=100 * logged)
    log = story_log(130, height, lifting(14.5, 106.0), arm=(10.0, 110.0), extra={"CTUN": ctun})
    ev = evaluate(log)
    (flight,) = ev.flights
    (flag,) = [f for f in flight.flags if f.kind == "ekf" and "CTUN.CRt" in f.message]
    assert "CTUN.Alt" in flag.message and "1.5 m/s" in flag.message
    assert flag.start_s <= 50.0 and flag.end_s >= 55.0 - 1e-9
    climb = ev.pair("climb")
    biased = (climb.time_s >= 50.0) & (climb.time_s < 55.0)
    assert not climb.valid[biased].any()
    assert any(iv.reason.startswith("kinematic") for iv in climb.excluded)
    stats = flight.phase("flight").axis("climb").stats
    assert stats.max_abs_error < 0.1  # the truth: no climb error at all
