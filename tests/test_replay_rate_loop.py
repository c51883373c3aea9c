"""The as-flown rate loop against ArduPilot 3.3/3.4 structure, with known answers: the yaw-rate
feed-forward per generation, and the logged yaw target's discontinuities (EKF yaw reset, the
3.x overshoot limit) kept out of the feed-forward."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flightlog.replay.ardupilot_gains import as_flown_gains
from flightlog.replay.controllers.as_flown import AsFlown
from flightlog.replay.controllers.base import (
    M_SIZE, MODE_ATTITUDE, O_RATE_P_D, R_MODE, R_PITCH, R_ROLL, R_SIZE, R_THROTTLE, R_YAW, R_YAW_RATE,
)
from flightlog.replay.log_reference import pilot_yaw_rate_deg_s, yaw_target_steps
from flightlog.replay.plant import S_ROLL
from flightlog.replay.vehicle import preset

VEHICLE = preset("generic-quad-x")
PARAMS_3_3 = {"RATE_RLL_P": 0.13, "RATE_RLL_I": 0.0, "RATE_RLL_D": 0.0, "RATE_PIT_P": 0.13, "RATE_YAW_P": 0.2,
              "STB_RLL_P": 9.0, "STB_PIT_P": 9.0, "STB_YAW_P": 4.5, "ATC_RATE_FF_ENAB": 0, "ATC_ACCEL_R_MAX": 0,
              "ATC_ACCEL_P_MAX": 0, "ATC_ACCEL_Y_MAX": 0}
PARAMS_3_4 = {"ATC_RAT_RLL_P": 0.13, "ATC_RAT_YAW_P": 0.2, "ATC_ANG_RLL_P": 9.0, "ATC_ANG_PIT_P": 9.0,
              "ATC_ANG_YAW_P": 4.5, "ATC_RATE_FF_ENAB": 0, "ATC_ACCEL_R_MAX": 0, "ATC_ACCEL_P_MAX": 0,
              "ATC_ACCEL_Y_MAX": 0}


def _rate_targets(params, roll, pitch, yaw_rate):
    """The body rate targets of one step on zero angle errors (vehicle at the target attitude)."""
    ctrl = AsFlown(VEHICLE, as_flown_gains(params))
    meas = np.zeros(M_SIZE)
    meas[S_ROLL:S_ROLL + 3] = (roll, pitch, 0.3)
    ref = np.zeros(R_SIZE)
    ref[R_MODE] = MODE_ATTITUDE
    ref[R_ROLL], ref[R_PITCH], ref[R_YAW], ref[R_THROTTLE] = roll, pitch, 0.3, 0.4
    ref[R_YAW_RATE] = yaw_rate
    out = ctrl.step(0.0025, meas, ref)
    return out.values[O_RATE_P_D:O_RATE_P_D + 3]


def test_3_3_feeds_the_yaw_rate_forward_with_rate_ff_off_and_3_4_does_not():
    phi, theta, r = math.radians(20.0), math.radians(-10.0), math.radians(60.0)
    gains = as_flown_gains(PARAMS_3_3)
    assert gains.generation == "3.3" and gains.yaw_rate_ff_always and not gains.rate_ff_enable
    # the earth-frame yaw rate as body rates at the target attitude (no angle error: nothing else)
    expected = (-math.sin(theta) * r, math.sin(phi) * math.cos(theta) * r, math.cos(theta) * math.cos(phi) * r)
    assert _rate_targets(PARAMS_3_3, phi, theta, r) == pytest.approx(expected, abs=1e-12)
    g34 = as_flown_gains(PARAMS_3_4)
    assert g34.generation == "3.4-3.6" and not g34.yaw_rate_ff_always
    assert _rate_targets(PARAMS_3_4, phi, theta, r) == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)


def test_yaw_target_steps_faster_than_the_pilot_can_command_are_left_out():
    t = np.arange(0.0, 1.0, 0.02)
    ramp = 30.0 * t  # 30 deg/s commanded
    jumped = ramp + np.where(t >= 0.5, -44.0, 0.0)  # an EKF yaw reset of -44 deg at 0.5 s
    clean = yaw_target_steps(t, jumped, 1.5 * 202.5)
    # held across the step: the ramp, less the one sample of commanded motion the step hides
    assert clean == pytest.approx(ramp - np.where(t >= 0.5, 30.0 * 0.02, 0.0), abs=1e-9)
    assert yaw_target_steps(t, ramp, 1.5 * 202.5) == pytest.approx(ramp, abs=1e-12)  # commanded motion kept
    # a 3.x overshoot drag of 8.25 deg within one 20 ms sample (412 deg/s) is a step too
    dragged = ramp + np.where(t >= 0.3, -8.25, 0.0)
    assert yaw_target_steps(t, dragged, 1.5 * 202.5) == pytest.approx(ramp - np.where(t >= 0.3, 0.6, 0.0), abs=1e-9)
    assert pilot_yaw_rate_deg_s({"ACRO_YAW_P": 4.5}) == pytest.approx(202.5)
    assert pilot_yaw_rate_deg_s({"PILOT_Y_RATE": 90.0, "ACRO_YAW_P": 4.5}) == 90.0
    assert pilot_yaw_rate_deg_s({}) == 202.5


def test_warm_start_takes_the_logged_rate_integrators_where_the_log_has_them():
    from types import SimpleNamespace

    from flightlog.replay.controllers.as_flown import _MEM_RATE
    from flightlog.replay.kernels import PID_INTEG, PID_SLOTS
    from flightlog.replay.log_replay import _warm_memory
    from flightlog.replay.recorded import Channel, RecordedSignals
    from flightlog.replay.warm_start import estimated_rate_integrators

    ctrl = AsFlown(VEHICLE, as_flown_gains(PARAMS_3_4))
    t = np.arange(10.0, 12.0, 0.02)
    ones = np.ones((len(t), 3))
    target, rate, out = 0.2 * ones, 0.1 * ones, 0.05 * ones
    recon = SimpleNamespace(time_s=np.array([10.5, 11.0]))

    def integrators(rec):
        mem = _warm_memory(ctrl, recon, None, rec)
        return [mem[_MEM_RATE + axis * PID_SLOTS + PID_INTEG] for axis in range(3)]

    base = dict(rates=Channel(t, rate, "RATE", "rad/s"), rate_targets=Channel(t, target, "RATE", "rad/s"),
                rate_outputs=Channel(t, out, "RATE", "1"))
    # without PID messages: the estimate from the recorded loop (the next test holds it to a known answer)
    expected = estimated_rate_integrators(RecordedSignals(**base), ctrl.gains, 10.5, 11.0)
    assert integrators(RecordedSignals(**base)) == pytest.approx(np.clip(expected, -0.5, 0.5), abs=1e-12)
    # with them: the logged integrators at the window start (PIDR/PIDP/PIDY.I), not the estimate
    logged = np.column_stack([0.01 * (t - 10.0), -0.02 * ones[:, 1], 0.003 * ones[:, 2]])
    rec = RecordedSignals(**base, rate_integrators=Channel(t, logged, "PIDR.I,PIDP.I,PIDY.I", "1"))
    assert integrators(rec) == pytest.approx([0.005, -0.02, 0.003], abs=1e-12)


def test_rate_integrators_are_estimated_with_their_own_evolution():
    """Known answer: a rate PID with integrator, D and feed-forward, sampled at 10 Hz through a
    manoeuvre. The estimate at the window start recovers the integrator's starting value; the
    average of output - P x error - FF x target alone (the estimate before) misses it by the
    integrator's movement over the stretch."""
    from flightlog.replay.recorded import Channel, RecordedSignals
    from flightlog.replay.warm_start import estimated_rate_integrators

    import dataclasses

    from flightlog.replay.warm_start import _input_filtered

    # the analytic PID here has no input filter (the yaw FLTE is checked on its own below)
    g = dataclasses.replace(as_flown_gains(PARAMS_3_4), rat_flte_hz=(0.0, 0.0, 0.0))
    t = np.arange(20.0, 30.0, 0.1)
    i0 = np.array([0.03, -0.04, 0.01])
    phase = np.array([0.0, 1.0, 2.0])
    error = 0.3 * np.sin(2.0 * (t[:, None] - 20.0) + phase) + 0.2       # rad/s, a manoeuvre and a bias
    d_error = 0.6 * np.cos(2.0 * (t[:, None] - 20.0) + phase)
    integral = (-0.15 * np.cos(2.0 * (t[:, None] - 20.0) + phase) + 0.15 * np.cos(phase)) + 0.2 * (t[:, None] - 20.0)
    target = 0.5 * np.cos(1.5 * t)[:, None] * np.ones(3)
    output = (np.asarray(g.rat_p) * error + i0 + np.asarray(g.rat_i) * integral + np.asarray(g.rat_d) * d_error
              + np.asarray(g.rat_ff) * target)
    rec = RecordedSignals(rates=Channel(t, target - error, "RATE", "rad/s"),
                          rate_targets=Channel(t, target, "RATE", "rad/s"), rate_outputs=Channel(t, output, "RATE", "1"))
    start = 21.0
    got = estimated_rate_integrators(rec, g, start, 30.0)
    truth = np.array([i0[a] + g.rat_i[a] * np.interp(start, t, integral[:, a]) for a in range(3)])
    assert got == pytest.approx(truth, abs=2e-4)
    head = (t >= start) & (t <= start + 0.5)
    before = (output[head] - np.asarray(g.rat_p) * error[head] - np.asarray(g.rat_ff) * target[head]).mean(axis=0)
    assert np.max(np.abs(before - truth)) > 10 * 2e-4
    # a stretch with one sample cannot be fitted
    assert estimated_rate_integrators(rec, g, 29.95, 30.0) is None
    # the input filter (FLTE) on irregular samples: a step through 1 - exp(-t / tau) exactly
    ts = np.array([0.0, 0.05, 0.2, 0.21, 0.5, 1.0])
    step = np.ones((len(ts), 3))
    step[0] = 0.0
    filtered = _input_filtered(ts, step, (0.0, 0.0, 2.5))
    assert filtered[:, 0] == pytest.approx(step[:, 0])
    tau = 1.0 / (2 * np.pi * 2.5)
    assert filtered[1:, 2] == pytest.approx(1.0 - np.exp(-(ts[1:] - ts[0]) / tau))


def test_pid_integrators_are_read_per_normalised_output_unit():
    from types import SimpleNamespace

    import pandas as pd

    from flightlog.replay.recorded import _pid_integrators

    t = np.array([1.0, 1.1, 1.2])
    messages = {f"PID{a}": pd.DataFrame({"time_s": t + shift, "I": np.array([450.0, 900.0, 1350.0]) * k})
                for a, shift, k in (("R", 0.0, 1.0), ("P", 0.05, -1.0), ("Y", 0.0, 2.0))}
    ch = _pid_integrators(SimpleNamespace(messages=messages), 4500.0)
    assert ch.time_s == pytest.approx(t)
    assert ch.values[:, 0] == pytest.approx([0.1, 0.2, 0.3])
    assert ch.values[:, 1] == pytest.approx([-0.1, -0.15, -0.25])  # PIDP interpolated onto PIDR's times
    assert ch.values[:, 2] == pytest.approx([0.2, 0.4, 0.6])
    del messages["PIDY"]
    assert _pid_integrators(SimpleNamespace(messages=messages), 1.0) is None


def test_controller_check_on_arducopter_rates_skips_the_kernels_gyro_filter():
    """ArduPilot's RATE body rates are the gyro after INS_GYRO_FILTER (what its rate loop reads):
    the controller check must not filter them again; the simulator's logs carry the plant's rates."""
    import dataclasses
    from types import SimpleNamespace

    import pandas as pd

    from flightlog.replay.diagnosis import controller_on_recorded_state
    from flightlog.replay.frames import AEKF_SIM, logs_plant_rates
    from flightlog.replay.recorded import Channel, RecordedSignals
    from flightlog.replay.simulate import Reference

    assert logs_plant_rates(SimpleNamespace(messages={"ATT": pd.DataFrame({"AEKF": [AEKF_SIM] * 3})}))
    assert not logs_plant_rates(SimpleNamespace(messages={"ATT": pd.DataFrame({"AEKF": [3, 3, 3]})}))
    assert not logs_plant_rates(SimpleNamespace(messages={"ATT": pd.DataFrame({"Roll": [0.0]})}))

    gains = as_flown_gains({**PARAMS_3_4, "ATC_RAT_RLL_I": 0.0, "ATC_RAT_RLL_D": 0.004, "ATC_RAT_RLL_FILT": 20.0,
                            "INS_GYRO_FILTER": 20.0})
    ctrl = AsFlown(VEHICLE, gains)
    t = np.arange(0.0, 2.0, 0.0025)
    values = np.zeros((len(t), R_SIZE))
    values[:, R_MODE] = MODE_ATTITUDE
    values[:, R_THROTTLE] = 0.4
    ref = Reference(t, values, np.ones(len(t), dtype=bool))
    tl = t  # logged at the loop rate: no sampling error
    w, amp = 2 * np.pi * 7.0, 0.3
    zeros = np.zeros(len(tl))
    wobble = np.column_stack([amp * np.sin(w * tl), zeros, zeros])  # the logged (filtered) gyro
    # what the 3.4 rate PID computed from it: P on the error, D on its derivative through the
    # first-order FILT low-pass at 20 Hz (gain and phase at 7 Hz), no I, no target
    lag = math.atan(7.0 / 20.0)
    d_term = -gains.rat_d[0] * amp * w * math.cos(lag) * np.cos(w * tl - lag)
    out = np.column_stack([-gains.rat_p[0] * wobble[:, 0] + d_term, zeros, zeros])
    rec = RecordedSignals(attitude=Channel(tl, np.zeros((len(tl), 3)), "ATT", "rad"),
                          rates=Channel(tl, wobble, "RATE", "rad/s"),
                          rate_targets=Channel(tl, np.zeros((len(tl), 3)), "RATE", "rad/s"),
                          rate_outputs=Channel(tl, out, "RATE", "1"))
    unfiltered = AsFlown(VEHICLE, dataclasses.replace(gains, gyro_filter_hz=0.0))
    skip = controller_on_recorded_state(ctrl, [ref], rec, gyro_filtered=True)["output"]["roll"]
    same = controller_on_recorded_state(unfiltered, [ref], rec)["output"]["roll"]
    double = controller_on_recorded_state(ctrl, [ref], rec)["output"]["roll"]
    assert skip.rmse == pytest.approx(same.rmse, rel=1e-12)
    assert skip.ratio < 0.1  # the firmware's output, up to sampling and the discrete filter
    assert double.ratio > 3.0 * skip.ratio  # the second filter's lag at 7 Hz is error


def test_throttle_cut_relaxes_the_rate_loop_and_asks_for_no_torque():
    """3.x STABILIZE with the pilot's throttle at zero (a flip): ArduPilot sets the rate targets
    to the gyro, resets the rate integrators and stops stabilizing."""
    from flightlog.replay.controllers.as_flown import _MEM_RATE
    from flightlog.replay.controllers.base import O_OUT_ROLL, O_TAU_X, THROTTLE_CUT
    from flightlog.replay.kernels import PID_INTEG, PID_SLOTS
    from flightlog.replay.plant import S_ROLL_RATE

    ctrl = AsFlown(VEHICLE, as_flown_gains({**PARAMS_3_3, "INS_GYRO_FILTER": 20.0}))
    ctrl.reset()
    ctrl._mem[:] = ctrl.integrator_memory([0.1, -0.1, 0.05])
    meas = np.zeros(M_SIZE)
    meas[S_ROLL:S_ROLL + 3] = (0.4, -0.2, 0.0)
    meas[S_ROLL_RATE:S_ROLL_RATE + 3] = (3.0, -1.0, 0.5)  # Euler rates of a tumbling vehicle
    ref = np.zeros(R_SIZE)
    ref[R_MODE] = MODE_ATTITUDE
    ref[R_THROTTLE] = THROTTLE_CUT
    out = ctrl.step(0.0025, meas, ref).values
    assert out[O_OUT_ROLL:O_OUT_ROLL + 3] == pytest.approx((0.0, 0.0, 0.0), abs=0.0)
    assert out[O_TAU_X:O_TAU_X + 3] == pytest.approx((0.0, 0.0, 0.0), abs=0.0)
    phi, theta = 0.4, -0.2
    body = (3.0 - math.sin(theta) * 0.5, math.cos(phi) * -1.0 + math.sin(phi) * math.cos(theta) * 0.5,
            -math.sin(phi) * -1.0 + math.cos(theta) * math.cos(phi) * 0.5)
    assert out[O_RATE_P_D:O_RATE_P_D + 3] == pytest.approx(body, rel=1e-9)  # the (settled) gyro
    assert [ctrl._mem[_MEM_RATE + a * PID_SLOTS + PID_INTEG] for a in range(3)] == [0.0, 0.0, 0.0]


def test_throttle_cut_is_the_pilots_zero_throttle_in_stabilize_on_3x_logs():
    from types import SimpleNamespace

    import pandas as pd

    from flightlog.log import ModeChange
    from flightlog.replay.log_reference import throttle_cut

    ctun = pd.DataFrame({"time_s": np.arange(0.0, 10.0, 0.1)})
    ctun["ThI"] = np.where((ctun["time_s"] >= 2.0) & (ctun["time_s"] < 3.0), 0.0, 0.4)
    ctun.loc[(ctun["time_s"] >= 6.0) & (ctun["time_s"] < 7.0), "ThI"] = 0.0  # zero again, in ALT_HOLD
    modes = (ModeChange(0.0, 0, "STABILIZE"), ModeChange(5.0, 2, "ALT_HOLD"))
    log = SimpleNamespace(messages={"CTUN": ctun}, modes=modes, firmware=SimpleNamespace(major=3, minor=4))
    t = np.arange(1.0, 8.0, 0.0025)
    cut = throttle_cut(log, t)
    assert cut[(t >= 1.96) & (t < 2.94)].all()
    assert not cut[(t < 1.94) | (t > 2.96)].any()  # the nearest sample; ALT_HOLD's zero is not a cut
    log4 = SimpleNamespace(messages={"CTUN": ctun}, modes=modes, firmware=SimpleNamespace(major=4, minor=5))
    assert not throttle_cut(log4, t).any()  # 4.x spools to ground idle instead


def test_reconstruction_takes_no_torque_from_outputs_the_motors_did_not_get():
    from flightlog.replay.recorded import Channel, RecordedSignals
    from flightlog.replay.reconstruct import reconstruct

    t = np.arange(0.0, 3.0, 0.02)
    zeros = np.zeros((len(t), 3))
    outputs = np.column_stack([np.full(len(t), 0.2), np.full(len(t), -0.1), np.zeros(len(t))])

    def rec(out):
        return RecordedSignals(attitude=Channel(t, zeros, "ATT", "rad"), rates=Channel(t, zeros, "RATE", "rad/s"),
                               rate_outputs=Channel(t, out, "RATE", "1"),
                               throttle=Channel(t, np.full((len(t), 1), 0.4), "CTUN.ThO", "1"))

    args = ((0.5, 2.5), VEHICLE, (200.0, 200.0, 20.0), 0.4)
    cut = (t, (t >= 1.0) & (t < 2.0))
    logged = reconstruct(rec(outputs), *args, translational=False, unstabilized=cut)
    none = reconstruct(rec(zeros), *args, translational=False)
    full = reconstruct(rec(outputs), *args, translational=False)
    inside = (logged.time_s > 1.2) & (logged.time_s < 1.8)  # away from the rotors' lag at the edges
    # the torque of the logged outputs (> 10 rad/s^2 here) is gone but for the rotors' decay
    assert logged.angular_accel_rad_s2[inside] == pytest.approx(none.angular_accel_rad_s2[inside], abs=0.05)
    outside = logged.time_s < 0.9
    assert logged.angular_accel_rad_s2[outside] == pytest.approx(full.angular_accel_rad_s2[outside], abs=1e-9)
    assert abs(full.angular_accel_rad_s2[inside, 0].mean()) > 10.0  # the outputs' torque, cancelled


# ----------------------------------------------------------------------------- 3.3 angle controller structure

def _step_targets(params, meas_euler, ref_euler, gyro_body=(0.0, 0.0, 0.0), ref_rates=(0.0, 0.0, 0.0),
                  mode=MODE_ATTITUDE):
    """One step's (desired roll, pitch; body rate targets) with the gyro at ``gyro_body`` (rad/s,
    the vehicle level so the Euler rates are the body rates)."""
    from flightlog.replay.controllers.base import O_ROLL_D, R_ROLL_RATE
    from flightlog.replay.plant import S_ROLL_RATE

    ctrl = AsFlown(VEHICLE, as_flown_gains({**params, "INS_GYRO_FILTER": 0.0}))
    meas = np.zeros(M_SIZE)
    meas[S_ROLL:S_ROLL + 3] = meas_euler
    meas[S_ROLL_RATE:S_ROLL_RATE + 3] = gyro_body
    ref = np.zeros(R_SIZE)
    ref[R_MODE] = mode
    ref[R_ROLL], ref[R_PITCH], ref[R_YAW], ref[R_THROTTLE] = (*ref_euler, 0.4)
    ref[R_ROLL_RATE:R_ROLL_RATE + 3] = ref_rates
    out = ctrl.step(0.0025, meas, ref).values
    return out[O_ROLL_D:O_ROLL_D + 2], out[O_RATE_P_D:O_RATE_P_D + 3]


def test_3_3_roll_and_pitch_errors_rotate_with_the_gyro_yaw_rate():
    """3.3 ``update_rate_bf_targets``: rate target x += error_y * gyro_z, y -= error_x * gyro_z
    (level vehicle: body errors are the Euler errors); not set for 3.4-3.6 and 4.x (measured and
    not kept there, docs/replay_real_logs.md)."""
    er, ep, r = math.radians(2.0), math.radians(-3.0), math.radians(90.0)
    _, rates = _step_targets(PARAMS_3_3, (0.0, 0.0, 0.3), (er, ep, 0.3), gyro_body=(0.0, 0.0, r))
    assert rates[:2] == pytest.approx((9.0 * er + ep * r, 9.0 * ep - er * r), rel=1e-9)
    assert not as_flown_gains(PARAMS_3_4).error_precession
    _, rates34 = _step_targets(PARAMS_3_4, (0.0, 0.0, 0.3), (er, ep, 0.3), gyro_body=(0.0, 0.0, r))
    assert rates34[:2] == pytest.approx((9.0 * er, 9.0 * ep), rel=1e-9)
    params4 = {"ATC_RAT_RLL_FLTT": 20.0, "ATC_ANG_RLL_P": 9.0, "ATC_ANG_PIT_P": 9.0, "ATC_RATE_FF_ENAB": 0,
               "ATC_ACCEL_R_MAX": 0, "ATC_ACCEL_P_MAX": 0, "ATC_ACCEL_Y_MAX": 0}
    assert not as_flown_gains(params4).error_precession
    _, rates4 = _step_targets(params4, (0.0, 0.0, 0.3), (er, ep, 0.3), gyro_body=(0.0, 0.0, r))
    assert rates4[:2] == pytest.approx((9.0 * er, 9.0 * ep), rel=1e-9)


def test_a_logged_attitude_target_beyond_angle_max_is_not_clamped():
    """In ACRO (3.3 ``rate_bf_roll_pitch_yaw``) the logged target leaves ANGLE_MAX; replaying the
    logged target, the controller must not pull it back (its own lean angles, full mode, stay limited)."""
    params = {**PARAMS_3_3, "ANGLE_MAX": 3500.0}
    target, rates = _step_targets(params, (math.radians(40.9), 0.0, 0.3), (math.radians(43.2), 0.0, 0.3))
    assert math.degrees(target[0]) == pytest.approx(43.2)
    assert rates[0] == pytest.approx(9.0 * math.radians(43.2 - 40.9), rel=1e-9)  # not 9 x (35 - 40.9)


def test_3_3_position_modes_neither_shape_nor_feed_the_lean_angles_forward():
    """3.3 LOITER / AUTO call ``angle_ef_roll_pitch_rate_ef_yaw``: the lean angles are the target and
    only the yaw rate is fed forward, with ATC_RATE_FF_ENAB on; 3.4 shapes them."""
    import dataclasses

    from flightlog.replay.controllers.base import MODE_POSITION, O_PITCH_D, R_PN

    params = {**PARAMS_3_3, "ATC_RATE_FF_ENAB": 1, "ATC_ACCEL_R_MAX": 72000, "ATC_ACCEL_P_MAX": 72000}
    gains = as_flown_gains(params)
    assert gains.rate_ff_enable and not gains.position_lean_shaping
    assert as_flown_gains({**PARAMS_3_4, "ATC_RATE_FF_ENAB": 1}).position_lean_shaping
    ctrl = AsFlown(VEHICLE, gains)
    meas = np.zeros(M_SIZE)
    ref = np.zeros(R_SIZE)
    ref[R_MODE] = MODE_POSITION
    ref[R_PN] = 5.0  # 5 m north of the vehicle, heading north: pitch forward
    out = ctrl.step(0.0025, meas, ref).values
    # the position controller's lean angle is the target at once; shaped, it starts from the
    # vehicle's attitude (level) and moves by at most ATC_ACCEL_P_MAX x dt^2 in the first step
    assert out[O_PITCH_D] < math.radians(-1.0)
    shaped = AsFlown(VEHICLE, dataclasses.replace(gains, position_lean_shaping=True)).step(0.0025, meas, ref).values
    assert abs(shaped[O_PITCH_D]) <= math.radians(720.0) * 0.0025 ** 2 * 1.001


def test_lean_feedforward_is_off_in_3_3_position_modes_only():
    from types import SimpleNamespace

    from flightlog.ardupilot import Firmware
    from flightlog.log import ModeChange
    from flightlog.replay.log_reference import lean_feedforward_off

    modes = (ModeChange(0.0, 0, "STABILIZE"), ModeChange(5.0, 5, "LOITER"), ModeChange(8.0, 1, "ACRO"),
             ModeChange(9.0, 16, "POSHOLD"))
    t = np.arange(1.0, 10.0, 0.01)
    log33 = SimpleNamespace(messages={}, modes=modes, vehicle="copter", params=PARAMS_3_3,
                            firmware=Firmware("ArduCopter V3.3", "copter", "3.3", 3, 3))
    off = lean_feedforward_off(log33, t)
    assert off[(t >= 5.0) & (t < 8.0)].all() and off[t >= 9.0].all()
    assert not off[t < 5.0].any() and not off[(t >= 8.0) & (t < 9.0)].any()  # STABILIZE, ACRO keep theirs
    log34 = SimpleNamespace(messages={}, modes=modes, vehicle="copter", params=PARAMS_3_4,
                            firmware=Firmware("ArduCopter V3.4", "copter", "3.4", 3, 4))
    assert not lean_feedforward_off(log34, t).any()  # 3.4 shapes every mode's lean angles
