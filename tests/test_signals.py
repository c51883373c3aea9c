"""Discovery of desired/actual pairs across log generations, SI scaling and alignment."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from flightlog.evaluation.signals import (NOT_TRACKING_ERRORS, AXES, SignalParameters, data_sufficiency, discover, pair_flags,
                                          signal_pairs)
from flightlog.log import Event, Firmware, FlightLog, MessageFormat, SourceInfo

NO_SETTLE = SignalParameters(mode_settle_s=0.0, ekf_reset_settle_s=0.0)


def _log(messages, fmt="dataflash", firmware=None, formats=None):
    return FlightLog(messages=messages, formats=formats or {}, source=SourceInfo("synthetic", fmt, 0),
                     vehicle="copter", firmware=firmware)


def _frame(t, **cols):
    d = {"TimeUS": (np.asarray(t) * 1e6).astype(np.int64)}
    d.update({k: np.broadcast_to(np.asarray(v, dtype=np.float64), np.shape(t)).copy() for k, v in cols.items()})
    d["time_s"] = np.asarray(t, dtype=np.float64)
    return pd.DataFrame(d)


T = np.arange(0, 10, 0.1).round(6)


def test_modern_log_pairs_and_scales():
    log = _log({
        "ATT": _frame(T, DesRoll=1, Roll=0.5, DesPitch=2, Pitch=1, DesYaw=10, Yaw=350),
        "RATE": _frame(T, RDes=10, R=9, PDes=0, P=0, YDes=0, Y=0),
        "PSCN": _frame(T, DPN=1, TPN=1, PN=0.9, DVN=0, TVN=0.5, VN=0.4),
        "PSCE": _frame(T, TPE=2, PE=2.1, TVE=0, VE=0),
        "PSCD": _frame(T, TPD=-10, PD=-9.5, TVD=-1, VD=-0.8),
        "CTUN": _frame(T, DAlt=10, Alt=9.5, DCRt=100, CRt=80),
    })
    pairs = signal_pairs(log, params=NO_SETTLE)
    assert set(pairs) == set(AXES)  # every axis found
    assert pairs["x"].spec.desired == "PSCN.TPN" and pairs["x"].spec.scale == 1.0
    z = pairs["z"]
    assert z.spec.desired == "PSCD.TPD" and z.spec.scale == -1.0
    assert z.desired[0] == pytest.approx(10.0) and z.actual[0] == pytest.approx(9.5)  # height up
    assert pairs["vz"].error[0] == pytest.approx(0.2)  # climb 1.0 desired, 0.8 actual
    assert pairs["climb"].desired[0] == pytest.approx(1.0) and pairs["climb"].spec.scale == 0.01
    yaw = pairs["yaw"]
    assert yaw.error[0] == pytest.approx(20.0)  # 10 - 350 wrapped
    assert pairs["roll_rate"].spec.unit == "deg/s"


def test_psc_cm_generation_and_fmtu_override():
    frame = _frame(T, TPX=150, PX=100, TPY=0, PY=0, TVX=0, VX=0, TVY=0, VY=0)
    pairs = signal_pairs(_log({"PSC": frame}), axes=["x", "vx"], params=NO_SETTLE)
    assert pairs["x"].spec.desired == "PSC.TPX" and pairs["x"].spec.scale == 0.01
    assert pairs["x"].error[0] == pytest.approx(0.5)
    # 4.1-dev PSC already in metres: FMTU multiplier "-" (None) on a 4.1 firmware means metres.
    fw = Firmware("ArduCopter V4.1.0-dev", "copter", "4.1.0", 4, 1, 0)
    pairs_m = signal_pairs(_log({"PSC": frame}, firmware=fw), axes=["x"], params=NO_SETTLE)
    assert pairs_m["x"].spec.scale == 1.0
    fmt = MessageFormat("PSC", 200, "Qffffffff", ("TimeUS", "TPX", "PX", "TPY", "PY", "TVX", "VX", "TVY", "VY"),
                        multipliers=(None, 0.01, 0.01, 0.01, 0.01, 0.01, 0.01, 0.01, 0.01))
    pairs_f = signal_pairs(_log({"PSC": frame}, firmware=fw, formats={"PSC": fmt}), axes=["x"], params=NO_SETTLE)
    assert pairs_f["x"].spec.scale == 0.01


def test_ntun_and_31_attitude():
    log = _log({
        "NTUN": _frame(T, DPosX=200, PosX=100, DPosY=0, PosY=50, DVelX=10, VelX=0, DVelY=0, VelY=0),
        "ATT": _frame(T, RollIn=3, Roll=1, PitchIn=0, Pitch=0, YawIn=0, Yaw=100, NavYaw=90),
    })
    pairs = signal_pairs(log, params=NO_SETTLE)
    assert pairs["x"].spec.desired == "NTUN.DPosX" and pairs["x"].error[0] == pytest.approx(1.0)
    assert pairs["y"].error[0] == pytest.approx(-0.5)
    assert pairs["vx"].error[0] == pytest.approx(0.1)
    assert pairs["roll"].spec.desired == "ATT.RollIn" and pairs["roll"].error[0] == pytest.approx(2.0)
    assert pairs["yaw"].spec.desired == "ATT.NavYaw" and pairs["yaw"].error[0] == pytest.approx(-10.0)
    assert "z" not in pairs and "alt" not in pairs


def test_31_ctun_climb_rate_and_psc_z():
    log = _log({"CTUN": _frame(T, BarAlt=5, WPAlt=0, DCRate=50, CRate=20),
                "PSCZ": _frame(T, TPZ=3, PZ=2.5, DVZ=0, TVZ=1, VZ=0.5)})
    pairs = signal_pairs(log, params=NO_SETTLE)
    assert pairs["climb"].spec.desired == "CTUN.DCRate" and pairs["climb"].error[0] == pytest.approx(0.3)
    assert pairs["z"].spec.desired == "PSCZ.TPZ" and pairs["z"].error[0] == pytest.approx(0.5)
    assert pairs["vz"].spec.desired == "PSCZ.TVZ" and pairs["vz"].error[0] == pytest.approx(0.5)


def _tlog_frame(t, **cols):
    d = {k: np.broadcast_to(np.asarray(v, dtype=np.float64), np.shape(t)).copy() for k, v in cols.items()}
    d.update({"time_s": np.asarray(t, dtype=np.float64), "timestamp": 1.6e9 + np.asarray(t),
              "sysid": np.ones(len(t), dtype=np.int64), "compid": np.ones(len(t), dtype=np.int64)})
    return pd.DataFrame(d)


def test_tlog_cross_message_interpolation_and_gaps():
    # ATTITUDE at 10 Hz with roll = 0.1 * t rad, a 2 s hole; NAV_CONTROLLER_OUTPUT at 4 Hz.
    ta = np.arange(0, 20, 0.1).round(6)
    ta = ta[(ta < 8) | (ta >= 10)]
    tn = np.arange(0.05, 19.9, 0.25).round(6)
    attitude = _tlog_frame(ta, roll=0.01 * ta, pitch=0 * ta, yaw=np.radians(170 + 2 * ta),
                           rollspeed=0 * ta, pitchspeed=0 * ta, yawspeed=0 * ta)
    nav = _tlog_frame(tn, nav_roll=np.degrees(0.01 * tn) + 1.0, nav_pitch=0 * tn,
                      nav_bearing=np.round(170 + 2 * tn), alt_error=0.5 + 0 * tn)
    gpi = _tlog_frame(ta, relative_alt=10000 + 0 * ta)
    log = _log({"ATTITUDE": attitude, "NAV_CONTROLLER_OUTPUT": nav, "GLOBAL_POSITION_INT": gpi}, fmt="tlog")
    pairs = signal_pairs(log, params=SignalParameters(mode_settle_s=0, ekf_reset_settle_s=0, max_gap_s=0.5))
    roll = pairs["roll"]
    assert roll.spec.desired == "NAV_CONTROLLER_OUTPUT.nav_roll" and roll.spec.actual == "ATTITUDE.roll"
    assert roll.spec.desired_scale == 1.0 and roll.spec.scale == pytest.approx(180 / math.pi)
    ok = roll.valid
    np.testing.assert_allclose(roll.error[ok], 1.0, atol=1e-9)  # linear interpolation is exact on a ramp
    inside_hole = (roll.time_s > 7.95) & (roll.time_s < 10.0)
    assert not roll.valid[inside_hole].any() and inside_hole.any()
    assert any("gap in ATTITUDE" in iv.reason for iv in roll.excluded)
    yaw = pairs["yaw"]
    # Yaw passes through 180 deg (+-pi in ATTITUDE): interpolation must not jump.
    assert np.all(np.abs(yaw.error[yaw.valid]) <= 0.5 + 1e-9)
    # NAV_CONTROLLER_OUTPUT.alt_error is the distance to the waypoint's altitude, not a tracking
    # error: no altitude pair is made of it (and info says why).
    assert "alt" not in pairs
    assert "NAV_CONTROLLER_OUTPUT.alt_error" in NOT_TRACKING_ERRORS
    alt_row = next(r for r in data_sufficiency(log) if r.axis == "alt")
    assert not alt_row.present and "distance to the current waypoint's altitude" in alt_row.note


def test_tlog_ignores_gcs_packets():
    ta = np.arange(0, 5, 0.1).round(6)
    att = _tlog_frame(ta, roll=0 * ta, pitch=0 * ta, yaw=0 * ta, rollspeed=0 * ta, pitchspeed=0 * ta,
                      yawspeed=0 * ta)
    gcs = att.copy()
    gcs["sysid"] = 255
    gcs["roll"] = 1.0
    both = pd.concat([att, gcs], ignore_index=True)
    nav = _tlog_frame(ta, nav_roll=0 * ta, nav_pitch=0 * ta, nav_bearing=0 * ta, alt_error=0 * ta)
    pairs = signal_pairs(_log({"ATTITUDE": both, "NAV_CONTROLLER_OUTPUT": nav}, fmt="tlog"), axes=["roll"],
                         params=NO_SETTLE)
    assert np.nanmax(np.abs(pairs["roll"].error)) == pytest.approx(0.0)


def test_position_target_type_mask_and_attitude_target_quaternion():
    t = np.arange(0, 5, 0.1).round(6)
    lpn = _tlog_frame(t, x=1 + 0 * t, y=2 + 0 * t, z=-5 + 0 * t, vx=0 * t, vy=0 * t, vz=0 * t)
    tm = np.where(t < 2.5, 0, 4).astype(np.int64)  # z ignored in the second half
    ptl = _tlog_frame(t, x=1.5 + 0 * t, y=2 + 0 * t, z=-6 + 0 * t, vx=0 * t, vy=0 * t, vz=0 * t)
    ptl["type_mask"] = tm
    half = math.radians(30) / 2  # 30 deg roll target
    att_t = _tlog_frame(t, body_roll_rate=0 * t, body_pitch_rate=0 * t, body_yaw_rate=0 * t)
    att_t["q"] = [[math.cos(half), math.sin(half), 0.0, 0.0]] * t.size
    att = _tlog_frame(t, roll=math.radians(29) + 0 * t, pitch=0 * t, yaw=0 * t, rollspeed=0 * t,
                      pitchspeed=0 * t, yawspeed=0 * t)
    log = _log({"LOCAL_POSITION_NED": lpn, "POSITION_TARGET_LOCAL_NED": ptl, "ATTITUDE_TARGET": att_t,
                "ATTITUDE": att}, fmt="tlog")
    pairs = signal_pairs(log, params=NO_SETTLE)
    assert pairs["x"].error[pairs["x"].valid] == pytest.approx(0.5)
    z = pairs["z"]
    assert z.spec.scale == -1.0 and z.desired[0] == pytest.approx(6.0)
    assert z.valid.sum() == (t < 2.5).sum()
    assert pairs["roll"].spec.desired == "ATTITUDE_TARGET.q.roll"
    np.testing.assert_allclose(pairs["roll"].error[pairs["roll"].valid], 1.0, atol=1e-6)


def test_nan_samples_are_invalid():
    roll = np.zeros(T.size)
    roll[10:20] = np.nan
    pairs = signal_pairs(_log({"ATT": _frame(T, DesRoll=1, Roll=roll, DesPitch=0, Pitch=0, DesYaw=0, Yaw=0)}),
                         axes=["roll"], params=NO_SETTLE)
    assert pairs["roll"].valid.sum() == T.size - 10
    assert any(iv.reason == "invalid" for iv in pairs["roll"].excluded)


def test_data_sufficiency_rows():
    log = _log({"ATT": _frame(T, DesRoll=1, Roll=0.5, DesPitch=2, Pitch=1, DesYaw=10, Yaw=350),
                "CTUN": _frame(T[::2], DAlt=10, Alt=9.5, DCRt=0, CRt=0)})
    rows = {r.axis: r for r in data_sufficiency(log)}
    assert set(rows) == set(AXES)
    assert rows["roll"].present and rows["roll"].rate_hz == pytest.approx(10.0) and rows["roll"].n == T.size
    assert rows["alt"].present and rows["alt"].rate_hz == pytest.approx(5.0)
    assert not rows["x"].present and "PSCN.TPN" in rows["x"].desired and "NTUN.DPosX" in rows["x"].desired
    assert rows["x"].n == 0 and math.isnan(rows["x"].rate_hz)
    assert rows["roll"].to_dict()["pair"] == "ATT.DesRoll vs ATT.Roll"


def test_plane_ctun_pairs_and_no_pairs():
    plane = FlightLog(messages={"CTUN": _frame(T, NavRoll=5, Roll=4, NavPitch=1, Pitch=1)}, formats={},
                      source=SourceInfo("p", "dataflash", 0), vehicle="plane")
    found = discover(plane)
    assert set(found) == {"roll", "pitch"}
    assert discover(_log({"GPS": _frame(T, Alt=1)})) == {}


# ----------------------------------------------------------------------------- kinematic consistency

TK = np.arange(0, 30, 0.1).round(6)


def _climb_log(alt, crt_cm_s, events=()):
    """CTUN (Alt m, CRt cm/s) and the same profile as PSCD (NED down, m and m/s)."""
    log = _log({"CTUN": _frame(TK, DAlt=alt, Alt=alt, DCRt=crt_cm_s, CRt=crt_cm_s),
                "PSCD": _frame(TK, TPD=-alt, PD=-alt, TVD=-crt_cm_s / 100.0, VD=-crt_cm_s / 100.0)})
    if events:
        log = FlightLog(messages=log.messages, formats={}, source=log.source, vehicle="copter",
                        events=tuple(Event(t, i, "EKF_ALT_RESET") for t, i in events))
    return log


def _kinematic(pair):
    return [iv for iv in pair.excluded if iv.reason.startswith("kinematic")]


def test_consistent_climb_is_not_flagged():
    # climb 2 -> 12 m and back with a smooth (raised-cosine) profile, rate its exact derivative;
    # the altitude quantised to the centimetre as logged
    alt = 2.0 + 5.0 * (1.0 - np.cos(2 * np.pi * TK / 15.0))
    crt = 100.0 * 5.0 * (2 * np.pi / 15.0) * np.sin(2 * np.pi * TK / 15.0)
    pairs = signal_pairs(_climb_log(np.round(alt, 2), np.round(crt)), axes=["climb", "vz"], params=NO_SETTLE)
    assert abs(crt).max() > 200  # a real climb: 2 m/s
    for axis in ("climb", "vz"):  # PSCD is down: the sign of PD and VD must be taken together
        assert _kinematic(pairs[axis]) == [] and pairs[axis].valid.all()
    assert pair_flags(pairs, NO_SETTLE) == []


def test_climb_rate_biased_under_a_flat_altitude_is_flagged_and_excluded():
    # the 2014-10-09 fault: CTUN.CRt at -1.5 m/s for 5 s (10-15 s) while CTUN.Alt stays at 5 m
    crt = np.where((TK >= 10.0) & (TK < 15.0), -150.0, 0.0)
    pairs = signal_pairs(_climb_log(np.full(TK.size, 5.0), crt), axes=["climb", "vz"], params=NO_SETTLE)
    for axis in ("climb", "vz"):
        pair = pairs[axis]
        (iv,) = _kinematic(pair)
        assert iv.start_s <= 10.0 and iv.end_s >= 15.0 - 1e-9  # every biased sample
        assert iv.start_s >= 10.0 - NO_SETTLE.kinematic_window_s and iv.end_s <= 15.0 + NO_SETTLE.kinematic_window_s
        biased = (TK >= 10.0) & (TK < 15.0)
        assert not pair.valid[biased].any()
        assert pair.valid[(TK < 8.0) | (TK >= 17.0)].all()
    (flag,) = [f for f in pair_flags(pairs, NO_SETTLE) if f.message.startswith("climb")]
    assert flag.kind == "ekf"
    assert "CTUN.CRt" in flag.message and "CTUN.Alt" in flag.message and "1.5 m/s" in flag.message
    assert "not scored" in flag.message
    (vz,) = [f for f in pair_flags(pairs, NO_SETTLE) if f.message.startswith("vz")]
    assert "PSCD.VD" in vz.message and "PSCD.PD" in vz.message and "1.5 m/s" in vz.message


def test_ekf_altitude_resets_are_not_a_contradiction():
    # two EKF altitude resets 1.5 s apart, each stepping CTUN.Alt by 3 m with no climb rate: the
    # altitude jumps by design (EV 60), so no window spanning a reset is judged
    alt = 5.0 + 3.0 * (TK >= 15.0) + 3.0 * (TK >= 16.5)
    crt = np.zeros(TK.size)
    pairs = signal_pairs(_climb_log(alt, crt, events=((15.0, 60), (16.5, 60))), axes=["climb", "vz"],
                         params=NO_SETTLE)
    for axis in ("climb", "vz"):
        assert _kinematic(pairs[axis]) == []
    assert not [f for f in pair_flags(pairs, NO_SETTLE) if f.kind == "ekf"]
    # the same 6 m of altitude change in 1.5 s without a reset event is a contradiction
    unexplained = signal_pairs(_climb_log(alt, crt), axes=["climb"], params=NO_SETTLE)
    assert len(_kinematic(unexplained["climb"])) == 1


def test_a_single_altitude_step_is_shorter_than_the_contradiction_time():
    # one 2 m baro step (no event): only the windows spanning it disagree, for less than the
    # window's length, which is below kinematic_min_s
    alt = 5.0 + 2.0 * (TK >= 15.0)
    pairs = signal_pairs(_climb_log(alt, np.zeros(TK.size)), axes=["climb"], params=NO_SETTLE)
    assert _kinematic(pairs["climb"]) == []
    assert NO_SETTLE.kinematic_min_s > NO_SETTLE.kinematic_window_s
